#!/usr/bin/env bash
# Fuzzes the readers: each cargo-fuzz target in fuzz/ (mcap_scan, payloads,
# urdf, mesh) for SECONDS seconds (default 60), from the seed corpus in
# fuzz/corpus/<target> (regenerate it with fuzz/make_corpus.py). New inputs
# go to a temporary directory, so the checkout is left as it was; a crash
# leaves its input in fuzz/artifacts/<target>/ and fails the script. Turn
# every crash into a regression test (crates/velcontact-cli/tests/decoders.rs)
# before fixing it.
#
# Needs Rust nightly (libFuzzer's sanitizer flags) and installs cargo-fuzz
# when missing. Without a nightly toolchain it says so and exits 0: the
# property tests of `cargo test` still run the same entry points on stable.
#
#   scripts/fuzz.sh        # 60 s a target: the documented local run
#   scripts/fuzz.sh 20     # what CI runs (on two cores: installing
#                          # cargo-fuzz under a minute, building the
#                          # sanitized targets about 4.5 min, fuzzing 1.5)
#   scripts/fuzz.sh 3600   # an hour a target, before a release
#   scripts/fuzz.sh 20 --no-install   # only where cargo-fuzz is installed
#   scripts/fuzz.sh build  # build the sanitized targets, fuzz nothing (CI
#                          # builds them in the background meanwhile)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
secs=${1:-60}
install=1
[ "${2:-}" = "--no-install" ] && install=0
if ! rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  echo "fuzz: skipped: no nightly toolchain (rustup toolchain install nightly)" >&2
  exit 0
fi
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  if [ "$install" -eq 0 ]; then
    echo "fuzz: skipped: cargo-fuzz is not installed (cargo install cargo-fuzz); the property tests of cargo test ran the same entry points" >&2
    exit 0
  fi
  cargo install cargo-fuzz --locked
fi
if [ "$secs" = build ]; then
  echo "== fuzz: building the sanitized targets"
  cargo +nightly fuzz build --fuzz-dir fuzz
  exit 0
fi
for target in mcap_scan payloads urdf mesh; do
  work=$(mktemp -d)
  log=$(mktemp)
  echo "== fuzz $target for ${secs} s"
  status=0
  cargo +nightly fuzz run --fuzz-dir fuzz "$target" "$work" "fuzz/corpus/$target" -- \
    -max_total_time="$secs" -rss_limit_mb=4096 -timeout=10 -print_final_stats=1 \
    >"$log" 2>&1 || status=$?
  grep -E "^(#[0-9]+ *DONE|stat::number_of_executed_units|==[0-9]+==|SUMMARY|Test unit written)" "$log" || true
  if [ "$status" -ne 0 ]; then
    tail -n 40 "$log" >&2
    rm -rf "$work" "$log"
    echo "fuzz: $target failed (exit $status); its input is in fuzz/artifacts/$target/" >&2
    exit 1
  fi
  rm -rf "$work" "$log"
done
