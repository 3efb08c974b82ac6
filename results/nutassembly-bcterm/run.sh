#!/usr/bin/env bash
# Runs experiments/nutassembly-bcterm.toml (issue 38 item 4): the BC-term arm on every seed first (the lever's 3 seeds),
# then the no-term arm seed by seed, one run at a time, from a worktree of commit d9d7516 (the code every run of it uses, so that edits on main do
# not reach running runs), and after each arm reports and measures how far the runs moved from their clone.
# Resumable: run it again after an interruption (finished runs are skipped, the kept archive's included, and
# interrupted ones resume from their checkpoints). From the main checkout's root, robosuite extra installed:
#   bash results/nutassembly-bcterm/run.sh
#   SEEDS="1 2" bash results/nutassembly-bcterm/run.sh
set -euo pipefail
main=$(cd "$(dirname "$0")/../.." && pwd)
wt=${WORKTREE:-/work/nut-wt}
commit=d9d7516
here=results/nutassembly-bcterm
if [ ! -d "$wt/src/uidil" ]; then git -C "$main" worktree add -f "$wt" "$commit"; fi
[ -d "$main/.venv" ] && . "$main/.venv/bin/activate"
PYTHONPATH="$wt/src" python -c "import uidil, sys; p = uidil.__file__; sys.exit(0 if p.startswith('$wt') else f'uidil comes from {p}, not $wt')"
reuse=()
[ -f "$main/$here/runs.tar.xz" ] && reuse=(--reuse "$main/$here/runs")
for only in '*bc_term*' '*'; do
  for seed in ${SEEDS:-0 1 2}; do
    echo "=== seed $seed, runs $only ($(date -u +%H:%M))"
    (cd "$wt" && PYTHONPATH="$wt/src" nice -n 10 uid sweep experiments/nutassembly-bcterm.toml \
      --out "$main/sweeps/nutassembly-bcterm" --workers 1 --seeds "$seed" --only "$only" "${reuse[@]}")
    # the report reads this session's sweep folder and the kept archive (a lost sweep folder drops no row)
    roots=("$main/sweeps/nutassembly-bcterm")
    [ -f "$main/$here/runs.tar.xz" ] && roots+=("$main/$here/runs")
    (cd "$main" && uid report "${roots[@]}" --out "$here" --keep-runs > /dev/null \
      && python "$here/closeness.py" sweeps/nutassembly-bcterm > "$here/closeness.md")
  done
done
