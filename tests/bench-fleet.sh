#!/usr/bin/env bash
# The fleet benchmark of BENCHMARKS.md ("Fleet (lockstep over Zenoh)"):
# 3, 10 and 50 UAV processes in lockstep, one clean run each (tick rate,
# tick latency, memory per agent) and one run with a UAV killed (kill -9 to
# the world's "lost" and to the base's re-allocation).
#
# Usage: tests/bench-fleet.sh [PROFILE_DIR]   (default: target/release)
#        RADIO_ONLY=1 tests/bench-fleet.sh     (only the radio on/off rows)
# Build first: cargo build --release -p fire-world -p base-station -p uav-agent -p launch
# launch exits 1 when a mission fails: that is still a measurement.
set -uo pipefail
cd "$(dirname "$0")/.."
BIN="${1:-target/release}"
# S6 with engine failures at 0.1: a mission of ~3000 ticks even for 50 UAVs
# (with DESIGN's 0.01, 10 UAVs put S1..S6 out in under 200 ticks: too few
# samples for a p99).
SCEN="${SCEN:-S6}"
PFAIL="${PFAIL:-0.1}"
# The radio's cost (issue 7): 10 UAVs with no radio, with a perfect one (the
# same mission through the radio path: fates drawn, telemetry-driven base,
# windows re-sent) and with a lossy, late one (another mission). RADIO_ONLY=1
# runs only this part.
keys='["ticks","ticks_per_s","tick_latency_p50_us","tick_latency_p99_us","peak_rss_kb_agent","wall_s","success"]'
for radio in "" "--radio-loss 0" "--radio-range 3,7 --radio-loss 0.05 --radio-latency 1,2"; do
  echo "== 10 UAVs, $SCEN, lockstep, radio: ${radio:-none}"
  # shellcheck disable=SC2086
  "$BIN/launch" fleet --scenario "$SCEN" --uavs 10 --seed 7 --p-fail "$PFAIL" --json $radio --log-dir "/tmp/bench-fleet-radio" \
    | python3 -c "import json,sys; r=json.load(sys.stdin); print({k: r[k] for k in $keys})"
done
[ "${RADIO_ONLY:-0}" = 1 ] && exit 0
for n in 3 10 50; do
  echo "== $n UAVs, $SCEN, lockstep, clean"
  "$BIN/launch" fleet --scenario "$SCEN" --uavs "$n" --seed 7 --p-fail "$PFAIL" --json --log-dir "/tmp/bench-fleet-$n" \
    | python3 -c 'import json,sys; r=json.load(sys.stdin); print({k: r[k] for k in ["ticks","ticks_per_s","tick_latency_p50_us","tick_latency_p99_us","peak_rss_kb_agent","wall_s","success"]})'
  echo "== $n UAVs, $SCEN, lockstep, kill -9 of uav 1 at tick 20"
  "$BIN/launch" fleet --scenario "$SCEN" --uavs "$n" --seed 7 --p-fail "$PFAIL" --json --kill uav:1@20 --log-dir "/tmp/bench-fleet-$n-kill" \
    | python3 -c 'import json,sys; r=json.load(sys.stdin); print({k: r[k] for k in ["detect_ms","realloc_ms","uavs_lost","ticks"]})'
done
