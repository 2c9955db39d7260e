#!/usr/bin/env bash
# The live view's cost to the lockstep (BENCHMARKS.md, "Live view"): ticks/s
# of a 10-UAV fleet without a view, and with `--view` and a headless
# Chromium showing the page for the whole run. RUNS pairs, alternated.
#
# Usage: tests/bench-view.sh [PROFILE_DIR]   (default: target/release)
# Needs /usr/bin/chromium. launch exits 1 when a mission fails: still a measurement.
set -uo pipefail
cd "$(dirname "$0")/.."
BIN="${1:-target/release}"
RUNS="${RUNS:-3}"
FLAGS=(fleet --scenario S6 --uavs 10 --seed 7 --p-fail 0.1 --json)
tps() { python3 -c 'import json,sys; r=json.load(sys.stdin); print(r["ticks"], "ticks,", round(r["ticks_per_s"]), "ticks/s")'; }
for i in $(seq "$RUNS"); do
  echo -n "run $i, no view:      "
  "$BIN/launch" "${FLAGS[@]}" --log-dir /tmp/bench-view-none | tps
  err=$(mktemp)
  "$BIN/launch" "${FLAGS[@]}" --log-dir /tmp/bench-view-on --view 2>"$err" >"$err.out" &
  pid=$!
  url=""
  for _ in $(seq 600); do
    url=$(grep -o 'http://127.0.0.1:[0-9]*/' "$err" | head -1)
    [ -n "$url" ] && break
    sleep 0.1
  done
  prof=$(mktemp -d)
  chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$prof" --remote-debugging-port=0 --window-size=1400,900 "$url" \
    >/dev/null 2>&1 &
  chrome=$!
  wait "$pid"
  kill "$chrome" 2>/dev/null; wait "$chrome" 2>/dev/null
  echo -n "run $i, with browser: "
  tps <"$err.out"
  rm -rf "$prof" "$err" "$err.out"
done
