#!/usr/bin/env bash
# The live view's cost to the lockstep (BENCHMARKS.md, "Live view"): ticks/s
# of a 10-UAV fleet without a view, with `--view` and no browser, and with
# `--view` and a headless Chromium showing the page for the whole run. RUNS
# rounds of the three, alternated; the medians and each round's ratios are
# printed at the end.
#
# The browser is started (through chromedriver) before the fleet, pointed
# at the page once launch prints its URL, and the fleet starts once the page
# is open (`--view-wait`): a connected browser is measured, not Chromium's
# start-up (seconds of CPU here) nor its loading of the page (a few hundred
# ms), which would otherwise fall on the first second of a 6 s mission.
#
# Usage: tests/bench-view.sh [PROFILE_DIR]   (default: target/release)
# Needs /usr/bin/chromium and /usr/bin/chromedriver. launch exits 1 when a
# mission fails: still a measurement.
set -uo pipefail
cd "$(dirname "$0")/.."
BIN="${1:-target/release}"
RUNS="${RUNS:-3}"
FLAGS=(fleet --scenario S6 --uavs 10 --seed 7 --p-fail 0.1 --json)
tps() { python3 -c 'import json,sys; r=json.load(sys.stdin); print(r["ticks"], "ticks,", round(r["ticks_per_s"]), "ticks/s")' | tee -a "$rates"; }
rates=$(mktemp)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
chromedriver --port="$port" >/dev/null 2>&1 &
driver=$!
trap 'kill $driver 2>/dev/null; rm -f "$rates"' EXIT
wd="http://127.0.0.1:$port"
for _ in $(seq 100); do curl -s "$wd/status" >/dev/null && break; sleep 0.1; done
caps='{"capabilities":{"alwaysMatch":{"browserName":"chrome","goog:chromeOptions":{"binary":"/usr/bin/chromium","args":["--headless","--no-sandbox","--disable-gpu","--no-first-run","--window-size=1400,900"]}}}}'
for i in $(seq "$RUNS"); do
  echo -n "run $i, no view:      "
  "$BIN/launch" "${FLAGS[@]}" --log-dir /tmp/bench-view-none | tps
  echo -n "run $i, view, no browser: "
  "$BIN/launch" "${FLAGS[@]}" --log-dir /tmp/bench-view-alone --view 2>/dev/null | tps
  session=$(curl -s -X POST -H 'Content-Type: application/json' -d "$caps" "$wd/session" |
    python3 -c 'import json,sys; print(json.load(sys.stdin)["value"]["sessionId"])')
  sleep 2   # Chromium's start-up, before the fleet
  err=$(mktemp)
  "$BIN/launch" "${FLAGS[@]}" --log-dir /tmp/bench-view-on --view --view-wait 2>"$err" >"$err.out" &
  pid=$!
  url=""
  for _ in $(seq 600); do
    url=$(grep -o 'http://127.0.0.1:[0-9]*/' "$err" | head -1)
    [ -n "$url" ] && break
    sleep 0.05
  done
  curl -s -X POST -H 'Content-Type: application/json' -d "{\"url\":\"$url\"}" \
    "$wd/session/$session/url" >/dev/null &
  wait "$pid"
  curl -s -X DELETE "$wd/session/$session" >/dev/null
  echo -n "run $i, with browser: "
  tps <"$err.out"
  rm -f "$err" "$err.out"
done
python3 - "$rates" <<'PY'
import statistics, sys
r = [float(l.split()[2]) for l in open(sys.argv[1]) if l.strip()]
none, alone, shown = r[0::3], r[1::3], r[2::3]
pct = lambda a, b: [100 * (y / x - 1) for x, y in zip(a, b)]
for name, xs in [("no view", none), ("view, no browser", alone), ("view + browser", shown)]:
    print(f"{name}: median {statistics.median(xs):.0f} ticks/s ({min(xs):.0f}-{max(xs):.0f})")
for name, d in [("browser vs view alone", pct(alone, shown)), ("browser vs no view", pct(none, shown))]:
    print(f"{name}: median {statistics.median(d):+.1f} %, rounds " + ", ".join(f"{x:+.1f}" for x in d))
PY
