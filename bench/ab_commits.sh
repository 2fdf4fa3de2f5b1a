#!/bin/bash
# A/B of two checkouts on a noisy machine: runs `bench/scratch/jad3_prof.py [ARGS]` (JAD3 ms per
# update) from each checkout in turn, N times, each importing `decomarl` from its own src/.
#   git worktree add /tmp/old <commit>; bash bench/ab_commits.sh /tmp/old . 5 [ALG ENV]
set -e
A=$(realpath "$1"); B=$(realpath "$2"); N=$3; shift 3
PY=${PY:-$PWD/.venv/bin/python}  # not realpath: that would leave the venv
root=$(mktemp -d)
for d in "$A" "$B"; do mkdir -p "$root/$(basename "$d")"; ln -sfn "$d/src" "$root/$(basename "$d")/decomarl"; done
for _ in $(seq "$N"); do
  for d in "$A" "$B"; do
    (cd "$d" && PYTHONPATH="$root/$(basename "$d")" "$PY" "$B/bench/scratch/jad3_prof.py" "$@" | grep ms/update | sed "s|^|$(basename "$d"): |")
  done
done
rm -rf "$root"
