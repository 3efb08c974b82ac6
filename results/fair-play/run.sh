#!/usr/bin/env bash
# Runs experiments/fair-play.toml in the order issue 36 needs it, from a worktree of the frozen commit (FROZEN.md),
# two runs at a time, resumable: run it again after an interruption (finished runs are skipped, interrupted ones
# resume from their checkpoints). From the main checkout's root:
#   bash results/fair-play/run.sh            # every phase
#   PHASES="1 2" bash results/fair-play/run.sh
#   OUT=fair-play-b PHASES=6 WORKERS=1 bash results/fair-play/run.sh   # a second process beside the first, on other
#                                                                       # phases, into its own sweep folder
# Phases, in the order the acceptance needs them (re-ordered on 2026-12-25; the runs and settings are the same):
# 1: the offline methods on the 8 new cells, seeds 0-2. 2: Walker2d D2 re-paired's BC, bc-select and GAIL (penalty
# 0), seeds 0-4: the runs results/label-free/runs.tar.xz lost (issue 37). 3: the offline methods on the new cells,
# seeds 3-4. 4: GAIL without the penalty (its better setting on 3 of Table 2's 4 cells) on the new cells, seeds 0-4.
# 5: UID-GAIL there, seeds 0-4. 6: the rest of Table 2's cells (offline rows, RIL-Co, uid-ref), seeds 0-4.
# 7: RIL-Co and uid-ref on the new cells, then GAIL with the default penalty 10 there (every seed). 4b: GAIL with the
# default penalty 10 on the new cells alone (phase 7's last sweep, brought forward: the acceptance compares with GAIL
# at its better penalty, so both penalties come before UID-GAIL); the default order runs it after phase 4.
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
sweep() { (cd "$frozen" && nice -n 10 uid sweep experiments/fair-play.toml --out "$main/sweeps/${OUT:-fair-play}" --workers "${WORKERS:-2}" "${reuse[@]}" "$@"); }
for phase in ${PHASES:-1 2 3 4 4b 5 6 7}; do
  echo "=== phase $phase ($(date -u +%H:%M))"
  case $phase in
    1) sweep --seeds 0,1,2 --only '*/VILD-*/bc*' --only '*/VILD-*/cobc*' --only 'Hopper-v5/*/bc*' --only 'Hopper-v5/*/cobc*' ;;
    2) sweep --only 'Walker2d-v5/D2-realigned/bc/*' --only 'Walker2d-v5/D2-realigned/bc-select/*' \
             --only 'Walker2d-v5/D2-realigned/gail-*grad_penalty=0*' ;;
    3) sweep --seeds 3,4 --only '*/VILD-*/bc*' --only '*/VILD-*/cobc*' --only 'Hopper-v5/*/bc*' --only 'Hopper-v5/*/cobc*' ;;
    4) sweep --only '*/VILD-*/gail-*grad_penalty=0*' --only 'Hopper-v5/*/gail-*grad_penalty=0*' ;;
    4b) sweep --only '*/VILD-*/gail-eval_schedule=tail/*' --only 'Hopper-v5/*/gail-eval_schedule=tail-mixing=all/*' ;;
    5) sweep --only '*/VILD-*/uid-gail*' --only 'Hopper-v5/*/uid-gail*' ;;
    6) sweep --only '*/D1/*' --only '*/D2-realigned/*' ;;
    7) sweep --only '*/VILD-*/ril-co*' --only 'Hopper-v5/*/ril-co*' --only '*/VILD-*/uid-ref*' --only 'Hopper-v5/*/uid-ref*'
       sweep "${new[@]}" ;;
  esac
done
