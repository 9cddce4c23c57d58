#!/usr/bin/env bash
# Lints the Python code (ruff, with the rules in pyproject.toml) and checks
# its types (mypy against the package's stubs) in python/, repro/,
# benches/python/ and examples/. Needs the environment of scripts/setup.sh.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
dirs=(python repro benches/python examples)
.venv/bin/ruff check "${dirs[@]}" fuzz/make_corpus.py
.venv/bin/mypy python/velcontact python/tests repro benches/python examples
