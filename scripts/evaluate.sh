#!/usr/bin/env bash
# The paper's evaluation on our simulator, end to end: train HS, HS10 and HWOnly, then
# `models eval` on fresh test runs. Full size by default (docs/results.md was made this way);
# `--quick` trains on 16 runs and evaluates 20 normal runs and 2 per event kind, to check the
# pipeline (CI runs it).
#
#   scripts/evaluate.sh [--quick] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."

quick=""
if [ "${1:-}" = "--quick" ]; then
  quick="--quick"
  shift
fi
out="${1:-target/evaluation${quick:+-quick}}"
mkdir -p "$out"

# The whole workspace's binaries, not sabir-lab alone: one feature set for every dependency, so
# the services' release build (scripts/install.sh) that follows in CI finds them built.
cargo build --release --workspace --bins
bin=target/release/models

# Thresholds: P(a normal run raises any alarm) <= beta, which needs >= 1/beta - 1 held-out runs
# (fewer: the thresholds are extrapolated from the tail of the held-out runs' maxima). The full
# evaluation's beta is 1/2000: the goal is no false alarm on 400 fresh normal runs, which a bound
# of 1/400 would give only about a third of the time (e^-1), 1/2000 about four times in five.
# The full evaluation simulates 20 runs of each event kind (the prediction goals ask for >= 20
# sweeps and >= 20 out-of-workspace targets).
if [ -n "$quick" ]; then runs=16; held=20; beta=0.05; events=2; else runs=400; held=400; beta=0.0005; events=20; fi
for kind in hs hs10 hwonly; do
  echo "== training $kind on $runs simulated normal runs, calibrating on $held more"
  "$bin" train --simulate "$runs" --held-out "$held" --beta "$beta" --model "$kind" --seed 1 \
    --out "$out/$kind.dbn"
done
echo "== evaluating"
"$bin" eval --model "$out/hs.dbn" "$out/hs10.dbn" "$out/hwonly.dbn" --out "$out" --events "$events" $quick
echo "report: $out/report.md"
