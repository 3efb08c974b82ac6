#!/usr/bin/env bash
# Runs experiments/fair-play.toml in the order issue 36 needs it, from a worktree of the frozen commit (FROZEN.md),
# two runs at a time, resumable: run it again after an interruption (finished runs are skipped, interrupted ones
# resume from their checkpoints). From the main checkout's root:
#   bash results/fair-play/run.sh            # every phase
#   PHASES="1 2" bash results/fair-play/run.sh
# Phase 1: the offline methods on the 8 new cells, seeds 0-2. Phase 2: GAIL without the penalty (its better setting
# on 3 of Table 2's 4 cells, results/gail-no-penalty) and UID-GAIL on them, seeds 0-2. Phase 3: RIL-Co and uid-ref
# there, seeds 0-2. Phase 4: Table 2's cells (BC, COBC, bc-select, careful BC; RIL-Co, uid-ref), seeds 0-4.
# Phase 5: seeds 3-4 of phases 1-3. Phase 6: GAIL with the default penalty 10 on the new cells.
set -euo pipefail
main=$(cd "$(dirname "$0")/../.." && pwd)
frozen=${FROZEN:-/work/frozen}
commit=60d1c90
if [ ! -d "$frozen/src/uidil" ]; then git -C "$main" worktree add -f "$frozen" "$commit"; fi
cp "$main/experiments/fair-play.toml" "$frozen/experiments/fair-play.toml"   # the spec (no code) from main
[ -d "$main/.venv" ] && . "$main/.venv/bin/activate"
export PYTHONPATH="$frozen/src"
python -c "import uidil, sys; p = uidil.__file__; sys.exit(0 if p.startswith('$frozen') else f'uidil comes from {p}, not $frozen')"
new=(--only '*/VILD-*/*' --only 'Hopper-v5/*')   # every run of the 8 new cells
# the finished runs of earlier sessions come back from the report's archive (sweeps/ does not survive a session)
reuse=()
[ -f "$main/results/fair-play/runs.tar.xz" ] && reuse=(--reuse "$main/results/fair-play/runs")
sweep() { (cd "$frozen" && nice -n 10 uid sweep experiments/fair-play.toml --out "$main/sweeps/fair-play" --workers "${WORKERS:-2}" "${reuse[@]}" "$@"); }
for phase in ${PHASES:-1 2 3 4 5 6}; do
  echo "=== phase $phase ($(date -u +%H:%M))"
  case $phase in
    1) sweep --seeds 0,1,2 --only '*/VILD-*/bc*' --only '*/VILD-*/cobc*' --only 'Hopper-v5/*/bc*' --only 'Hopper-v5/*/cobc*' ;;
    2) sweep --seeds 0,1,2 --only '*/VILD-*/gail-*grad_penalty=0*' --only 'Hopper-v5/*/gail-*grad_penalty=0*' \
             --only '*/VILD-*/uid-gail*' --only 'Hopper-v5/*/uid-gail*' ;;
    3) sweep --seeds 0,1,2 --only '*/VILD-*/ril-co*' --only 'Hopper-v5/*/ril-co*' --only '*/VILD-*/uid-ref*' --only 'Hopper-v5/*/uid-ref*' ;;
    4) sweep --only '*/D1/*' --only '*/D2-realigned/*' ;;
    5) sweep --seeds 3,4 --only '*/VILD-*/bc*' --only '*/VILD-*/cobc*' --only 'Hopper-v5/*/bc*' --only 'Hopper-v5/*/cobc*' \
             --only '*/VILD-*/gail-*grad_penalty=0*' --only 'Hopper-v5/*/gail-*grad_penalty=0*' \
             --only '*/VILD-*/uid-gail*' --only 'Hopper-v5/*/uid-gail*' --only '*/VILD-*/ril-co*' \
             --only 'Hopper-v5/*/ril-co*' --only '*/VILD-*/uid-ref*' --only 'Hopper-v5/*/uid-ref*' ;;
    6) sweep "${new[@]}" ;;
  esac
done
