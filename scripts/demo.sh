#!/usr/bin/env bash
# Sets everything up, then runs the main job on the bundled example: the
# `velcontact demo` command (the paper's five-bar, loop closed from motor
# encoders, checked against the closed form) and the Python quick start.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
./scripts/setup.sh
cargo run -q --release -p velcontact-cli -- demo
.venv/bin/python examples/quickstart.py
