#!/usr/bin/env bash
# Base faults, as processes, on every scenario: S1..S6, sync and nonsync,
# two seeds; each fleet's trace compared byte for byte with `launch sim`'s
# run of the same mission with no fault (BENCHMARKS, "No base left").
# Release build: cargo build --release --bins.
#
# Usage: tests/bench-failover.sh [LAUNCH] [FLEET FLAGS...]
#   default: target/release/launch --kill base@100
# e.g. tests/bench-failover.sh target/release/launch --kill base@50 --restart base@80
#      tests/bench-failover.sh target/release/launch --bases 2 --kill base-0@100
set -euo pipefail
cd "$(dirname "$0")/.."
L="${1:-target/release/launch}"
shift || true
faults=("$@")
[ "${#faults[@]}" -eq 0 ] && faults=(--kill base@100)
out="$(mktemp -d)"
fail=0
for s in S1 S2 S3 S4 S5 S6; do
  for mode in sync nonsync; do
    for seed in 1 2; do
      m=(--scenario "$s" --uavs 5 --mode "$mode" --seed "$seed")
      "$L" sim "${m[@]}" --trace "$out/sim.jsonl" >/dev/null || true
      "$L" fleet "${m[@]}" "${faults[@]}" --json --trace "$out/fleet.jsonl" >"$out/fleet.json" 2>"$out/fleet.err" || true
      line=$(python3 -c '
import json, sys
r = json.load(open(sys.argv[1]))
a = r["allocation"]
print("ticks %d, %d by the drones, failovers %s, kill to next allocator %s ms, divergences %d, moves without orders %d, %.0f ticks/s" % (
    r["ticks"], a["by_drones"], [(f["tick"], f["from"], f["to"]) for f in a["failovers"]],
    r["failover_ms"], a["divergences"], r["moves_without_orders"], r["ticks_per_s"]))' "$out/fleet.json" 2>/dev/null || echo "no report: $(tail -1 "$out/fleet.err")")
      if cmp -s "$out/sim.jsonl" "$out/fleet.jsonl"; then
        echo "$s $mode seed $seed: trace equal; $line"
      else
        echo "$s $mode seed $seed: trace DIFFERS; $line"; fail=1
      fi
    done
  done
done
exit "$fail"
