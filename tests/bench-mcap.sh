#!/usr/bin/env bash
# What a recording (`--mcap`) costs the lockstep (BENCHMARKS.md,
# "Recordings"): ticks/s of a 10-UAV fleet without and with `--mcap`, RUNS
# rounds alternated, each round's ratio, and the file's size per 1000 ticks.
# With `--mcap` the world and the base send their every state in batches
# (ten a second), launch's observer keeps them and writes the file when the
# run ends (the wall time includes it).
#
# Usage: tests/bench-mcap.sh [PROFILE_DIR]   (default: target/release)
set -uo pipefail
cd "$(dirname "$0")/.."
BIN="${1:-target/release}"
RUNS="${RUNS:-5}"
FLAGS=(fleet --scenario S6 --uavs 10 --seed 7 --p-fail 0.1 --json)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
: >"$out/ratios"
rate() { python3 -c 'import json,sys; r=json.load(sys.stdin); print(r["ticks"], r["ticks_per_s"], r["wall_s"], r.get("recorded", {}).get("missed", "-"))'; }
for i in $(seq "$RUNS"); do
  plain=$("$BIN/launch" "${FLAGS[@]}" --log-dir "$out/logs" | rate)
  rec=$("$BIN/launch" "${FLAGS[@]}" --log-dir "$out/logs" --mcap "$out/run.mcap" 2>/dev/null | rate)
  size=$(stat -c %s "$out/run.mcap")
  python3 - "$i" "$plain" "$rec" "$size" <<'PY'
import sys
i, plain, rec, size = sys.argv[1], sys.argv[2].split(), sys.argv[3].split(), int(sys.argv[4])
ticks, a, wa = int(plain[0]), float(plain[1]), float(plain[2])
rticks, b, wb, missed = int(rec[0]), float(rec[1]), float(rec[2]), rec[3]
print(f"run {i}: {a:.0f} ticks/s plain, {b:.0f} with --mcap ({100 * (b / a - 1):+.1f} %); "
      f"wall {wa:.2f} s, {wb:.2f} s; {rticks} ticks, {missed} missed, "
      f"{size / 1024:.0f} kB = {size / 1024 / (rticks + 1) * 1000:.0f} kB per 1000 ticks")
PY
  echo "$plain $rec" >>"$out/ratios"
done
python3 - "$out/ratios" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
a = [float(r[1]) for r in rows]
b = [float(r[5]) for r in rows]
pct = sorted(100 * (y / x - 1) for x, y in zip(a, b))
print(f"median: {statistics.median(a):.0f} ticks/s plain, {statistics.median(b):.0f} with --mcap "
      f"({100 * (statistics.median(b) / statistics.median(a) - 1):+.1f} %); "
      f"per round {pct[0]:+.1f} .. {pct[-1]:+.1f} %, median {statistics.median(pct):+.1f} %")
PY
