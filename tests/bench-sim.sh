#!/usr/bin/env bash
# The simulator's benchmark of BENCHMARKS.md ("Simulation and Table II"),
# side by side with a baseline build: `launch table2 --runs 100`, both
# controller families, ROUNDS rounds, the baseline and this build one after
# the other in each round (the machine is shared: compare within a round).
# It also checks that both give the same CSV, byte for byte.
#
# Usage: tests/bench-sim.sh BASELINE_LAUNCH [NEW_LAUNCH]   (ROUNDS=3)
# A baseline of another commit, built beside this one:
#   git worktree add /tmp/base <commit>
#   (cd /tmp/base && CARGO_TARGET_DIR=$PWD/target cargo build --release -p launch)
#   cp target/release/launch /tmp/launch-base    # before building this one again
set -euo pipefail
cd "$(dirname "$0")/.."
OLD="$1"
NEW="${2:-target/release/launch}"
ROUNDS="${ROUNDS:-3}"
out="$(mktemp -d)"
for family in whole rh; do
  for r in $(seq 1 "$ROUNDS"); do
    for which in old new; do
      bin="$OLD"; [ "$which" = new ] && bin="$NEW"
      /usr/bin/time -f "%e %M" -o "$out/time" \
        "$bin" table2 --runs 100 --controller "$family" --csv "$out/$which-$family.csv" >/dev/null
      read -r wall rss <"$out/time"
      echo "$family round $r $which: ${wall} s wall, ${rss} KB max RSS"
    done
  done
  if cmp -s "$out/old-$family.csv" "$out/new-$family.csv"; then
    echo "$family: the CSVs are byte-identical"
  else
    echo "$family: the CSVs DIFFER"; diff "$out/old-$family.csv" "$out/new-$family.csv" | head; exit 1
  fi
done
# The traces of S1, S4 and S6 in both modes (and one with a lossy radio):
# byte-identical too.
for s in S1 S4 S6; do
  for mode in sync nonsync; do
    for extra in "" "--radio-range 3,7 --radio-latency 1,2"; do
      for which in old new; do
        bin="$OLD"; [ "$which" = new ] && bin="$NEW"
        # shellcheck disable=SC2086
        "$bin" sim --scenario "$s" --uavs 4 --mode "$mode" --seed 7 $extra --trace "$out/$which.jsonl" >/dev/null || true
      done
      if cmp -s "$out/old.jsonl" "$out/new.jsonl"; then
        echo "trace $s $mode ${extra:-no radio}: byte-identical ($(wc -l <"$out/new.jsonl") lines)"
      else
        echo "trace $s $mode ${extra:-no radio}: DIFFERS"; exit 1
      fi
    done
  done
done
