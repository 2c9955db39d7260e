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
for i in $(seq "$RUNS"); do
  for sec in "" "--insecure"; do
    echo "== 10 UAVs, S6, p-fail 0.1, run $i, ${sec:-mtls+acl}"
    # shellcheck disable=SC2086
    "$BIN/launch" fleet --scenario S6 --uavs 10 --seed 7 --p-fail 0.1 --json $sec --log-dir "/tmp/bench-security-10" | show
  done
done
for i in $(seq "$RUNS"); do
  for sec in "" "--insecure"; do
    echo "== 50 UAVs start-up, run $i, ${sec:-mtls+acl}"
    # shellcheck disable=SC2086
    "$BIN/launch" fleet --scenario S6 --uavs 50 --seed 7 --max-ticks 20 --json $sec --log-dir "/tmp/bench-security-50" | show
  done
done
