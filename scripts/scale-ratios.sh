#!/usr/bin/env bash
# The ratios of docs/performance.md ("Swarms at scale") measured with
# interleaved blocks (crates/rotorsync/examples/interleaved.rs), which
# compare configurations under the same conditions of a noisy host:
# per-agent cost at N agents against 3 agents (one thread), and two threads
# against one at N agents (pair N:t2) beside the ceiling of two threads on
# this machine: two independent one-thread copies stepped at the same time
# (C/A), in the same rounds. The benchmark swarm of
# scenarios/bench/swarm_10000.toml resized as scripts/scale-table.sh does,
# with a t_final just long enough for every block.
#
#   scripts/scale-ratios.sh                 # all pairs, 40 rounds
#   ROUNDS=20 PAIRS="3:1000 1000:t2" scripts/scale-ratios.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p rotorsync --example interleaved
bin=target/release/examples/interleaved
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
rounds=${ROUNDS:-40}
pairs=${PAIRS:-3:1000 3:10000 3:100000 1000:t2 10000:t2}
# Steps per block: about 10^5 agent-steps (at least one step).
steps() { python3 -c "print(max(1, 100000 // $1))"; }
swarm() { # N -> the file
  local n=$1 y tf
  y=$(python3 -c "import math; print(round(math.ceil(math.sqrt($n - 1)) + 3.0, 1))")
  # Every block of the run and a margin (dt = 1 ms).
  tf=$(python3 -c "print(round(($(steps "$n") * ($rounds + 2) + 10) * 0.0012, 3))")
  sed -e "s/^count = .*/count = $((n - 1))/" \
      -e "s/center = \[0.0, -103.0,/center = [0.0, -$y,/g" \
      -e "s/^t_final = .*/t_final = $tf/" \
      scenarios/bench/swarm_10000.toml > "$work/swarm_$n.toml"
  echo "$work/swarm_$n.toml"
}
for p in $pairs; do
  a=${p%%:*}; b=${p##*:}
  if [ "$b" = t2 ]; then
    echo "== $a agents: two threads (B) and two independent one-thread copies at once (C) against one thread (A)"
    f=$(swarm "$a"); k=$(steps "$a")
    "$bin" "$f" 1 "$k" "$f" 2 "$k" "$f" 2x1 "$k" "$rounds"
  else
    echo "== one thread: $b agents (B) against $a (A)"
    "$bin" "$(swarm "$a")" 1 "$(steps "$a")" "$(swarm "$b")" 1 "$(steps "$b")" "$rounds"
  fi
done
