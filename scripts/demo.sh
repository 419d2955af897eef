#!/usr/bin/env bash
# The main job: build, get a model, and run the demo.
#
# sim-plant, controller and monitor run as separate processes over iceoryx2 in real time (2 kHz).
# An insert-needle task starts, an encoder failure is injected mid-insertion, the monitor raises
# an alarm with its explanation, and the task delegator halts the needle. On the first run a small
# model is trained on simulated normal tasks (a few seconds) and kept in target/demo/.
# The monitor's flight recorder writes an incident file (MCAP) around the alarm, and the summary
# plots its smoothed NLL with the threshold, the alarm and the onset.
#
#   scripts/demo.sh           the encoder failure (detection)
#   scripts/demo.sh --sweep   the paper's sweep (prediction): during the approach a drift in the
#                             controller's Cartesian loop makes the tip stray towards the tissue
#                             surface, 3 mm off the planned entry point; the monitor predicts the
#                             graze, the delegator halts, and the plant's ground truth shows how
#                             close the tip came (positive: the graze was prevented)
set -euo pipefail
cd "$(dirname "$0")/.."
sweep=""
if [ "${1:-}" = "--sweep" ]; then sweep=1; fi

cargo build --release --workspace --bins
bin=target/release
prefix="demo$$"
work=target/demo
mkdir -p "$work"
model="$work/hs.dbn"
# The model is retrained when the default configuration (the simulated robot and its tasks)
# changed since it was trained, or when this build cannot read it.
stamp="$work/hs.dbn.config-sha256"
config_sum=$(sha256sum config/sabir.toml | cut -d' ' -f1)
if [ ! -f "$model" ] || ! "$bin/models" inspect "$model" >/dev/null 2>&1 \
  || [ "$(cat "$stamp" 2>/dev/null)" != "$config_sum" ]; then
  echo "== no model for this configuration yet: training a small HS model on 16 simulated normal tasks (calibrated on 20 more)"
  "$bin/models" train --simulate 16 --held-out 20 --model hs --out "$model" --seed 1
  echo "$config_sum" > "$stamp"
fi

# The secret the monitor signs its heartbeat and alarms with; the controller believes only what
# verifies. One per demo run, readable only by this user.
key="$work/demo.key"
rm -f "$key"
"$bin/monitor" keygen --out "$key" >/dev/null

pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
}
trap cleanup EXIT
trap 'exit 130' INT TERM

echo "== starting sim-plant, controller and monitor (realtime, prefix $prefix)"
"$bin/sim-plant" run --prefix "$prefix" --clock realtime 2>"$work/plant.log" &
pids+=($!)
rm -rf "$work/incidents"
"$bin/monitor" run --prefix "$prefix" --model "$model" --incident-dir "$work/incidents" --key-file "$key" 2>"$work/monitor.log" &
pids+=($!)
# Fault injection is off unless the rig allows it: the sweep demo allows it for this run only.
"$bin/controller" run --prefix "$prefix" --key-file "$key" ${sweep:+--fault-allow-sweep} 2>"$work/controller.log" &
pids+=($!)
"$bin/monitor" watch --prefix "$prefix" --max-seconds 14 >"$work/watch.log" 2>&1 &
pids+=($!)
# The bridge: the monitor's status, heartbeat and alarms as OpenMetrics on a port it picks.
"$bin/sabir-bridge" run --prefix "$prefix" --key-file "$key" --metrics-listen 127.0.0.1:0 >"$work/bridge.out" 2>"$work/bridge.log" &
pids+=($!)
for _ in $(seq 50); do
  "$bin/controller" status --prefix "$prefix" --timeout-ms 200 2>/dev/null | grep -q "monitor alive" && break
  sleep 0.1
done
"$bin/controller" status --prefix "$prefix"
echo "== the controller starts halted, holding the pose it measured; the operator acknowledges"
"$bin/controller" ack --prefix "$prefix" --abort

echo "== insert-needle task: entry (95, 1, -1) mm, depth 16 mm"
"$bin/controller" task insert --prefix "$prefix" --entry 95 1 -1 --yaw 0.02 --depth 16 --wait &
task=$!
if [ -n "$sweep" ]; then
  "$bin/sim-plant" contact --prefix "$prefix" --seconds 12 >"$work/contact.log" 2>&1 &
  contact=$!
  for _ in $(seq 200); do
    "$bin/controller" status --prefix "$prefix" --timeout-ms 200 2>/dev/null | grep -q "motion Approach" && break
    sleep 0.02
  done
  echo "== approach reached: injecting the sweep (a drift in the Cartesian loop, aimed to graze the surface as the approach ends)"
  reply=$("$bin/controller" inject-sweep --prefix "$prefix" --drift)
  echo "$reply"
  onset=$(echo "$reply" | sed -n 's/.*scheduled at tick \([0-9]*\).*/\1/p')
else
  sleep 4
  echo "== injecting an encoder failure on motor 4 (tilt) mid-insertion"
  onset=$("$bin/sim-plant" inject --prefix "$prefix" --kind encoder --motor 4 | sed -n 's/.*starts at tick \([0-9]*\).*/\1/p')
  echo "fault onset: tick $onset"
fi
wait "$task" || true
sleep 1
echo "== what the operator saw (monitor watch)"
grep "ALARM" "$work/watch.log" | head -2 | cut -c1-400 || true
status=$("$bin/controller" status --prefix "$prefix")
echo "$status"

alarm=$(sed -n 's/.*Raised Critical \([A-Za-z]*\) at tick \([0-9]*\).*/\2/p' "$work/watch.log" | head -1)
if [ -n "$sweep" ]; then
  wait "$contact" || true
  echo "== summary (sweep)"
  echo "stray starts:      tick ${onset:-?}"
  echo "prediction alarm:  $(grep -m1 'Raised Critical Prediction' "$work/watch.log" | sed 's/.*Prediction at tick \([0-9]*\).*horizon \([0-9]*\) ticks\(, predicted within \([0-9.]*\) s\)\{0,1\}.*/tick \1, horizon \2 ticks, graze predicted within \4 s/' || echo none)"
  halt=$(echo "$status" | sed -n 's/.*halted at tick \([0-9]*\).*/\1/p')
  echo "halt tick:         ${halt:-none}"
  echo "ground truth:      $(cat "$work/contact.log")"
  echo "logs: $work/{plant,controller,monitor,watch,contact}.log"
  exit 0
fi
halt=$(echo "$status" | sed -n 's/.*halted at tick \([0-9]*\).*/\1/p')
echo "== summary"
echo "fault onset tick:  ${onset:-?}"
echo "alarm tick:        ${alarm:-none}"
echo "halt tick:         ${halt:-none}"
if [ -n "$onset" ] && [ -n "$alarm" ] && [ -n "$halt" ]; then
  echo "onset to alarm:    $(( (alarm - onset) / 2 )) ms ($(( alarm - onset )) ticks)"
  echo "alarm to halt:     $(( halt - alarm )) tick(s) (halted at the controller tick the alarm arrived; the next motor command holds)"
fi
echo "logs: $work/{plant,controller,monitor,watch,bridge}.log"
# What a Prometheus scraping the bridge sees now (bash's /dev/tcp: no HTTP client needed).
metrics_at=$(sed -n 's|^serving metrics at http://\([0-9.]*\):\([0-9]*\)/metrics|\1 \2|p' "$work/bridge.out")
if [ -n "$metrics_at" ] && exec 3<>"/dev/tcp/${metrics_at% *}/${metrics_at#* }"; then
  printf 'GET /metrics HTTP/1.0\r\n\r\n' >&3
  echo "== the bridge's metrics (http://${metrics_at% *}:${metrics_at#* }/metrics), a few of them"
  grep -E '^sabir_monitor_(up\{|samples_scored_total|samples_lost_total|heartbeat_authenticated|last_alarm_info)|^sabir_monitor_alarms_raised_total\{[^}]*kind="detection",severity="critical"' <&3 || true
  exec 3<&-
fi
incident=$(ls "$work"/incidents/*.mcap 2>/dev/null | head -1 || true)
echo "incident file:     ${incident:-none written}  (MCAP: /state, /nll, /events, /log; open with Foxglove and docs/foxglove-layout.json, or Python's mcap)"
if [ -n "$incident" ]; then
  plot=$("$bin/models" plot-incident "$incident" --out "$work/nll" ${onset:+--onset-tick "$onset"} | sed 's/.* and //')
  echo "NLL plot:          $plot (and .svg): smoothed NLL, threshold, alarm and onset"
else
  echo "NLL plot:          none (no incident file)"
fi
