#!/usr/bin/env bash
# Sets up what the main job needs (the command and the Python module, no
# test dependencies), then runs it on the bundled example: the `velcontact
# demo` command (the paper's five-bar, loop closed from motor encoders,
# checked against the closed form; then the bundled MCAP robot log
# localized beside its ground truth) and the Python quick start. Each
# build shows cargo's progress. On a fresh clone on two cores it takes
# about 4.5 minutes, nearly all of it the two release builds (README).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
echo "== 1/3 building the velcontact command (release)"
cargo build --release --locked -p velcontact-cli
echo "== 2/3 setting up the Python module (scripts/setup.sh --main)"
./scripts/setup.sh --main
echo "== 3/3 the main job: velcontact demo, then the Python quick start"
target/release/velcontact demo
echo
.venv/bin/python examples/quickstart.py
