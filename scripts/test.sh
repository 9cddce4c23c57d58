#!/usr/bin/env bash
# Sets everything up, then runs every test: Rust (unit, integration, CLI,
# doc tests) and Python (against Pinocchio, API, stubs).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
./scripts/setup.sh
cargo test --locked
.venv/bin/python -m pytest -q python/tests
