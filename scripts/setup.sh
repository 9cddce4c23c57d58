#!/usr/bin/env bash
# Sets up what velcontact needs on a fresh machine with Rust and Python
# 3.10+, in a virtual environment in .venv. Idempotent.
#
#   scripts/setup.sh          # everything: the Python package built from
#                             # this checkout (maturin, release profile) and
#                             # its test dependencies (pytest, mypy, pin,
#                             # example-robot-data, MuJoCo, PyBullet, Ray, ...)
#   scripts/setup.sh --main   # only what the main job needs: the package
#                             # and numpy (scripts/demo.sh), with cargo's
#                             # progress shown while it builds
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
mode=${1:-all}
case "$mode" in
  all | --main) ;;
  *) echo "setup: unknown option '$mode': expected --main or nothing" >&2; exit 2 ;;
esac
command -v cargo >/dev/null || { echo "setup: cargo not found: install Rust (https://rustup.rs)" >&2; exit 1; }
py=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: making .venv with $("$py" --version 2>&1)"
  "$py" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "maturin>=1.16,<2"
if [ "$mode" = --main ]; then
  echo "setup: building the Python module (release; a few minutes the first time on two cores)"
  .venv/bin/python -m pip install -q "numpy>=1.24"
  VIRTUAL_ENV="$root/.venv" .venv/bin/maturin develop --release
else
  echo "setup: building the Python module (release) and installing the test dependencies"
  .venv/bin/python -m pip install -q -e ".[test]"
fi
