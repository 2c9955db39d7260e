#!/usr/bin/env bash
# Large fleets on a large map (BENCHMARKS.md, "Fleets of hundreds"): a
# generated 32x32 map, N = 10, 50, 100 and 200 UAV processes in lockstep.
# Each fleet run is compared with `launch sim` for the same seed, trace for
# trace, and its tick rate, tick latency and memory per agent are printed.
#
# Usage: tests/bench-fleet-scale.sh [PROFILE_DIR]   (default: target/release)
#        SIZES="10 50" RUNS=2 tests/bench-fleet-scale.sh
# Build first: cargo build --release
set -uo pipefail
cd "$(dirname "$0")/.."
BIN="${1:-target/release}"
SIZES="${SIZES:-10 50 100 200}"
RUNS="${RUNS:-1}"
SIDE="${SIDE:-32}"
FIRES="${FIRES:-8}"
CONTROLLER="${CONTROLLER:-rh}"
work=$(mktemp -d /tmp/bench-fleet-scale.XXXXXX)
trap 'rm -rf "$work"' EXIT
map="$work/map.toml"
"$BIN/launch" scenarios --generate --size "$SIDE" --fires "$FIRES" --seed 7 --out "$map" || exit 2
for n in $SIZES; do
  for r in $(seq 1 "$RUNS"); do
    echo "== $n UAVs, ${SIDE}x${SIDE}, $FIRES fires, controller $CONTROLLER, run $r"
    "$BIN/launch" sim --scenario "$map" --uavs "$n" --seed "$r" --controller "$CONTROLLER" \
      --trace "$work/sim.jsonl" --json > "$work/sim.json"
    ulimit -n 65536 2>/dev/null
    "$BIN/launch" fleet --scenario "$map" --uavs "$n" --seed "$r" --controller "$CONTROLLER" \
      --trace "$work/fleet.jsonl" --json --bench --log-dir "$work/logs-$n-$r" > "$work/fleet.json"
    if cmp -s "$work/sim.jsonl" "$work/fleet.jsonl"; then same=yes; else same=NO; fi
    python3 - "$work/fleet.json" "$same" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
keys = ["success", "ticks", "ticks_per_s", "tick_latency_p50_us", "tick_latency_p99_us",
        "peak_rss_kb_agent", "wall_s", "uavs_lost", "moves_without_orders"]
print({k: r.get(k) for k in keys} | {"trace_equals_sim": sys.argv[2]})
PY
  done
done
