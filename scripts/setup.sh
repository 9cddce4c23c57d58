#!/usr/bin/env bash
# Sets up everything velcontact needs on a fresh machine with Rust and
# Python 3.10+: a virtual environment in .venv with the Python package built
# from this checkout (maturin, release profile) and its test dependencies
# (pytest, mypy, Pinocchio's `pin`, `example-robot-data`). Idempotent.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
command -v cargo >/dev/null || { echo "setup: cargo not found: install Rust (https://rustup.rs)" >&2; exit 1; }
py=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$py" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "maturin>=1.16,<2"
.venv/bin/python -m pip install -q -e ".[test]"
