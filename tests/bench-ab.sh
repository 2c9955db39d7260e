#!/usr/bin/env bash
# Two builds' fleets side by side (BENCHMARKS.md, "One orders message"):
# the 10-UAV lockstep tick (issue 24's command, 2997 ticks) and a 256-UAV
# fleet, old then new in each round, so that both meet the same moment of
# a shared machine. Each 256-UAV run's trace is compared with `launch sim`.
#
# Usage: tests/bench-ab.sh OLD_DIR NEW_DIR   (ROUNDS=5 ROUNDS_BIG=3)
# Each DIR holds launch, fire-world, base-station and uav-agent of one
# build (release).
set -uo pipefail
cd "$(dirname "$0")/.."
OLD="$1"
NEW="$2"
ROUNDS="${ROUNDS:-5}"
ROUNDS_BIG="${ROUNDS_BIG:-3}"
work=$(mktemp -d /tmp/bench-ab.XXXXXX)
trap 'rm -rf "$work"' EXIT
show() {
  python3 - "$1" "$2" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
keys = ["ticks", "ticks_per_s", "tick_latency_p50_us", "tick_latency_p99_us",
        "startup_s", "moves_without_orders", "uavs_lost"]
print({k: r.get(k) for k in keys} | {"trace_equals_sim": sys.argv[2]})
PY
}
for r in $(seq 1 "$ROUNDS"); do
  for which in old new; do
    bin="$OLD"; [ "$which" = new ] && bin="$NEW"
    echo "== 10 UAVs, round $r, $which"
    "$bin/launch" fleet --scenario S6 --uavs 10 --seed 7 --p-fail 0.1 --json \
      --log-dir "$work/logs" > "$work/fleet.json"
    show "$work/fleet.json" "-"
  done
done
ulimit -n 65536 2>/dev/null
"$NEW/launch" sim --scenario S6 --uavs 256 --seed 3 --max-ticks 40 --trace "$work/sim.jsonl" > /dev/null
for r in $(seq 1 "$ROUNDS_BIG"); do
  for which in old new; do
    bin="$OLD"; [ "$which" = new ] && bin="$NEW"
    echo "== 256 UAVs, round $r, $which"
    "$bin/launch" fleet --scenario S6 --uavs 256 --seed 3 --max-ticks 40 --json \
      --trace "$work/fleet.jsonl" --log-dir "$work/logs" > "$work/fleet.json"
    if cmp -s "$work/sim.jsonl" "$work/fleet.jsonl"; then same=yes; else same=NO; fi
    show "$work/fleet.json" "$same"
  done
done
