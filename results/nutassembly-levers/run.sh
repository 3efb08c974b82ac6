#!/usr/bin/env bash
# Issue 27, point 4: what GAIL and UID-GAIL need to learn robosuite/NutAssemblyRound from the ten RoboTurk
# demonstrations, one lever added at a time, seed 0, a short budget (STEPS, 500,000 by default; the paper's is 3M),
# evaluated every 25,000 steps (10 episodes) with the files' 0/1 reach reward. Resumable (a finished run is skipped, an interrupted one resumes).
# From the repository root, robosuite extra installed:
#   bash results/nutassembly-levers/run.sh          (JOBS=2 at a time; ARMS, METHODS, SEED narrow it)
#   python results/nutassembly-levers/table.py sweeps/nutassembly-levers > results/nutassembly-levers/table.md
set -euo pipefail
cd "$(dirname "$0")/../.."
root=sweeps/nutassembly-levers
. results/nut-runs.sh
nut_setup "$root"
starts="--env-kwarg start=demos --env-kwarg start_file=$files"
# the features that can match across the two simulators: grip-site position (23-25), nut position (30-32),
# nut position in the end-effector frame (37-39); docs/tasks/nutassembly.md has the layout
feat="--disc-obs 23:26,30:33,37:40"
declare -A ARMS_OPTS=(
  [defaults]=""
  [demo-starts]="$starts"
  [demo-starts+bc-init]="$starts --init-policy bc"
  [demo-starts+bc-init+features]="$starts --init-policy bc $feat"
  [demo-starts+bc-init+features+no-penalty]="$starts --init-policy bc $feat --grad-penalty 0"
  [demo-starts+bc-init+features+small-std]="$starts --init-policy bc $feat --log-std-init -1.6"
)
jobs=()
for method in ${METHODS:-gail uid-gail}; do
  for arm in ${ARMS:-demo-starts+bc-init demo-starts+bc-init+features demo-starts+bc-init+features+no-penalty}; do
    out=$root/$method/$arm/seed${SEED:-0}
    [ -f "$out/summary.json" ] && continue
    resume=""; [ -f "$out/config.json" ] && resume="--resume"
    jobs+=("uid train --method $method --task robosuite/NutAssemblyRound --demos $root/nut.h5 --env-kwarg reward=binary ${ARMS_OPTS[$arm]} --steps ${STEPS:-500000} --seed ${SEED:-0} --torch-threads 1 --eval-every 25000 --checkpoint-every 100000 --out $out $resume --quiet")
  done
done
run_jobs "$root" "${jobs[@]}"
