#!/usr/bin/env bash
# The security benchmark of BENCHMARKS.md ("Security"): 10 UAV processes in
# lockstep over mTLS + access control against --insecure, the same mission
# (S6, p-fail 0.1, seed 7), runs alternating so that machine noise falls on
# both alike; then the start-up of a 50-UAV fleet (every TLS handshake) both
# ways.
#
# Usage: tests/bench-security.sh [PROFILE_DIR] [RUNS]   (default: target/release 3)
# Build first: cargo build [--release] -p fire-world -p base-station -p uav-agent -p launch
set -uo pipefail
cd "$(dirname "$0")/.."
BIN="${1:-target/release}"
RUNS="${2:-3}"
keys='["security","ticks","ticks_per_s","tick_latency_p50_us","tick_latency_p99_us","startup_s","success"]'
show() { python3 -c "import json,sys; r=json.load(sys.stdin); print({k: r[k] for k in $keys})"; }
# bench TITLE UAVS LOG_DIR FLAGS...: RUNS times each way, alternating.
bench() {
  local title="$1" uavs="$2" log="$3"
  shift 3
  for i in $(seq "$RUNS"); do
    for sec in "" "--insecure"; do
      echo "== $title, run $i, ${sec:-mtls+acl}"
      # shellcheck disable=SC2086
      "$BIN/launch" fleet --scenario S6 --uavs "$uavs" --seed 7 "$@" --json $sec --log-dir "$log" | show
    done
  done
}
bench "10 UAVs, S6, p-fail 0.1" 10 /tmp/bench-security-10 --p-fail 0.1
bench "50 UAVs start-up" 50 /tmp/bench-security-50 --max-ticks 20
