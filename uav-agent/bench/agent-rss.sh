#!/usr/bin/env bash
# Peak resident memory (VmHWM) of every uav-agent process of one
# `launch fleet` run, sampled from /proc every 100 ms until the run ends.
#
#   uav-agent/bench/agent-rss.sh SCENARIO.toml rh 3 [launch flags...]
#
# Uses the binaries of target/release (or $BIN). Prints one line per agent
# and the largest figure.
set -euo pipefail
scenario=$1; controller=$2; uavs=$3; shift 3
bin=${BIN:-$(dirname "$0")/../../target/release}
"$bin/launch" fleet --scenario "$scenario" --controller "$controller" --uavs "$uavs" "$@" \
    >/tmp/agent-rss.$$.out 2>/tmp/agent-rss.$$.err &
launch=$!
declare -A peak
while kill -0 "$launch" 2>/dev/null; do
    for pid in $(pgrep -P "$launch" -x uav-agent || true); do
        hwm=$(awk '/^VmHWM:/ {print $2}' "/proc/$pid/status" 2>/dev/null || echo 0)
        if [[ -n "$hwm" && "$hwm" -gt "${peak[$pid]:-0}" ]]; then peak[$pid]=$hwm; fi
    done
    sleep 0.1
done
wait "$launch" || echo "launch exited $? (see /tmp/agent-rss.$$.err)"
max=0
for pid in "${!peak[@]}"; do
    echo "uav-agent $pid: VmHWM ${peak[$pid]} kB"
    (( peak[$pid] > max )) && max=${peak[$pid]}
done
echo "largest agent VmHWM: $((max / 1024)) MB"
