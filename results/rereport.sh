#!/usr/bin/env bash
# Remake every report under results/ from the run folders committed there (no training, no sweep folder
# needed): the same `uid report` as results/regenerate.sh, with each report's own kept runs
# (results/<name>/runs, kept as results/<name>/runs.tar.xz) as its root. Run it after a change to how reports compute their numbers.
#   bash results/rereport.sh            # from the repository root; takes a few minutes
set -euo pipefail
cd "$(dirname "$0")/.."
report() {  # report DIR TITLE: DIR/runs -> DIR
  local dir=$1; shift
  uid report "$dir/runs" --out "$dir" --title "$1" > /dev/null
  echo "remade $dir"
}
title() { head -1 "$1/report.md" | sed -e 's/^# Report: //' -e 's/^# //'; }
for dir in $( (find results -name runs -type d -prune; find results -name runs.tar.xz | sed 's#\.tar\.xz$##') | sed 's#/runs$##' | sort -u); do
  [ -f "$dir/report.md" ] || continue
  report "$dir" "$(title "$dir")"
done
t=results/table2/runs
uid report results/d2-realigned/runs $t/HalfCheetah-v5/D2 $t/Walker2d-v5/D2 --out results/d2-realigned/vs-stored \
  --title "$(title results/d2-realigned/vs-stored)" > /dev/null && echo "remade results/d2-realigned/vs-stored"
uid report results/authors-recipe/runs $t/HalfCheetah-v5/D2/uid-gail $t/HalfCheetah-v5/D2/gail \
  $t/Walker2d-v5/D2/uid-gail $t/Walker2d-v5/D2/gail --out results/authors-recipe/vs-defaults \
  --title "$(title results/authors-recipe/vs-defaults)" > /dev/null && echo "remade results/authors-recipe/vs-defaults"
uid report results/table2-baselines/runs $t/HalfCheetah-v5/D2 --out results/table2-baselines/all-methods \
  --title "$(title results/table2-baselines/all-methods)" > /dev/null && echo "remade results/table2-baselines/all-methods"
