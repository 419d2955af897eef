#!/usr/bin/env bash
# The main job: build what is needed and run the demo.
#
# What exists today: the simulated plant. This runs it in the realtime clock for a few seconds,
# injects an encoder failure through the fault-injection service, and prints the plant's summary.
# The controller (issue 3) and the monitor (issue 6) are not built yet; when they land this script
# runs all three processes, a biopsy task, a fault, the alarm and the halt.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --release --workspace --bins
bin=target/release
prefix="demo$$"

cleanup() {
  if [ -n "${plant_pid:-}" ] && kill -0 "$plant_pid" 2>/dev/null; then
    kill -TERM "$plant_pid" 2>/dev/null || true
    wait "$plant_pid" 2>/dev/null || true
  fi
}
trap cleanup EXIT INT TERM

echo "== starting sim-plant (realtime, prefix $prefix)"
"$bin/sim-plant" run --prefix "$prefix" --clock realtime &
plant_pid=$!
sleep 1
echo "== injecting an encoder failure on motor 2"
"$bin/sim-plant" inject --prefix "$prefix" --kind encoder --motor 2
sleep 2
echo "== stopping"
kill -TERM "$plant_pid"
wait "$plant_pid" || true
plant_pid=
echo "== done"
