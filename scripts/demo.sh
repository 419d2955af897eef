#!/usr/bin/env bash
# The main job: build what is needed and run the demo.
#
# What exists today: the simulated plant and the controller. This starts both as separate
# processes over iceoryx2 in real time (2 kHz), runs an insert-needle task, injects an encoder
# failure mid-insertion, and shows what the operator sees. The monitor (issue 6) is not built yet,
# so nothing raises an alarm and nothing halts: the controller runs with its dead-man off and
# carries on with a frozen encoder. When the monitor lands, this script starts it too and shows
# the alarm and the halt.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --release --workspace --bins
bin=target/release
prefix="demo$$"
pids=()

cleanup() {
  for pid in "${pids[@]}"; do
    kill -TERM "$pid" 2>/dev/null || true
  done
  for pid in "${pids[@]}"; do
    wait "$pid" 2>/dev/null || true
  done
}
trap cleanup EXIT
trap 'exit 130' INT TERM

echo "== starting sim-plant and controller (realtime, prefix $prefix)"
"$bin/sim-plant" run --prefix "$prefix" --clock realtime &
pids+=($!)
"$bin/controller" run --prefix "$prefix" --no-deadman &
pids+=($!)
for _ in $(seq 50); do
  "$bin/controller" status --prefix "$prefix" --timeout-ms 200 >/dev/null 2>&1 && break
  sleep 0.1
done

echo "== insert-needle task: entry (95, 1, -1) mm, depth 16 mm"
"$bin/controller" task insert --prefix "$prefix" --entry 95 1 -1 --yaw 0.02 --depth 16 --wait &
task=$!
sleep 4
echo "== injecting an encoder failure on motor 4 (tilt) mid-insertion"
"$bin/sim-plant" inject --prefix "$prefix" --kind encoder --motor 4
sleep 1
"$bin/controller" status --prefix "$prefix"
wait "$task" || true
echo "== without a monitor nothing noticed the frozen encoder; the monitor (issue 6) will alarm and halt here"
