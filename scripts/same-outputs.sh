#!/usr/bin/env bash
# Bit-identity check of a refactor: runs every scenario of scenarios/paper/
# and scenarios/examples/ with two builds of `rotorsync` and compares, byte
# for byte, each trace.csv, and each summary.json field by field (less the
# two wall-clock fields, wall_time_s and agent_steps_per_s; fields the new
# build adds are listed, every field of the base must be unchanged). Also compares the GA on
# scenarios/paper/tune.toml (seed 1, 3 generations): best.toml and the
# generations log.
#
#   scripts/same-outputs.sh BASE_REV            # e.g. HEAD~3 or a commit id
#   BASE_BIN=/path/to/rotorsync scripts/same-outputs.sh
#
# BASE_REV is built in a temporary git worktree; the current tree is built
# with `cargo build --release`. Exit 0 if everything is identical.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"; if [ -n "${wt:-}" ]; then git worktree remove --force "$wt" >/dev/null 2>&1 || true; fi' EXIT

if [ -z "${BASE_BIN:-}" ]; then
  rev=${1:?usage: scripts/same-outputs.sh BASE_REV (or BASE_BIN=...)}
  wt="$work/base-tree"
  git worktree add -q --detach "$wt" "$rev"
  (cd "$wt" && CARGO_TARGET_DIR="$root/target/same-outputs-base" cargo build --release -q)
  BASE_BIN="$root/target/same-outputs-base/release/rotorsync"
fi
cargo build --release -q
NEW_BIN="$root/target/release/rotorsync"

# Compares two summary.json files: every field of the base must be in the
# new one with the same value (less the two wall-clock fields); fields only
# the new one has are listed (an added metric), not counted as a difference.
same_summary() {
  python3 - "$1" "$2" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
for d in (a, b):
    for k in ("wall_time_s", "agent_steps_per_s"):
        d.pop(k, None)
added, differs = [], []
def walk(x, y, path):
    if isinstance(x, dict) and isinstance(y, dict):
        for k in x:
            if k not in y:
                differs.append(path + k + " (missing)")
            else:
                walk(x[k], y[k], path + k + ".")
        added.extend(path + k for k in y if k not in x)
    elif x != y:
        differs.append(path.rstrip("."))
walk(a, b, "")
if added:
    print("added: " + ", ".join(sorted(set(added))))
sys.exit(1 if differs else 0)
PY
}

fail=0
n=0
for f in scenarios/paper/*.toml scenarios/examples/*.toml; do
  # Tuning files are not scenarios.
  grep -q '^\[scenario\]\|^scenario *=' "$f" && continue
  name=$(basename "$(dirname "$f")")-$(basename "$f" .toml)
  for which in base new; do
    bin=$BASE_BIN; [ $which = new ] && bin=$NEW_BIN
    "$bin" run "$f" --out "$work/$which/$name" > /dev/null 2>&1 || true
  done
  if [ ! -e "$work/base/$name/summary.json" ] && [ -e "$work/new/$name/summary.json" ]; then
    echo "new: $f (the base build cannot run it; not compared)"
    continue
  fi
  n=$((n + 1))
  for out in trace.csv summary.json; do
    a="$work/base/$name/$out" b="$work/new/$name/$out"
    if [ ! -e "$a" ] && [ ! -e "$b" ]; then continue; fi
    if [ $out = summary.json ]; then
      if ! same_summary "$a" "$b" >> "$work/added.txt"; then
        echo "DIFFERS: $f $out"; fail=1
      fi
    elif ! cmp -s "$a" "$b"; then
      echo "DIFFERS: $f $out"; fail=1
    fi
  done
done

for which in base new; do
  bin=$BASE_BIN; [ $which = new ] && bin=$NEW_BIN
  "$bin" tune scenarios/paper/tune.toml --seed 1 --generations 3 --quiet \
    --out "$work/$which/tune" > /dev/null 2>&1 || echo "tune failed ($which)"
done
if ! cmp -s "$work/base/tune/best.toml" "$work/new/tune/best.toml"; then
  echo "DIFFERS: tune best.toml"; fail=1
fi
# history.csv less its last column (wall_time_s).
if ! cmp -s <(cut -d, -f1-5 "$work/base/tune/history.csv") <(cut -d, -f1-5 "$work/new/tune/history.csv"); then
  echo "DIFFERS: tune history.csv"; fail=1
fi

if [ -s "$work/added.txt" ]; then
  sort -u "$work/added.txt" | sed 's/^/summary.json fields /'
fi
if [ $fail = 0 ]; then
  echo "identical: $n scenarios (trace.csv, summary.json) and the GA's best.toml, history.csv (less wall_time_s)"
fi
exit $fail
