#!/usr/bin/env bash
# Issue 27, point 3: the levers on BC for robosuite/NutAssemblyRound from the ten RoboTurk demonstrations, each with
# both start-state options, 3 seeds each; evaluated with the files' 0/1 reach reward (reward=binary) on 20 episodes
# of the final policy. Resumable (finished runs are skipped). From the repository root, robosuite extra installed:
#   bash results/nutassembly-bc/run.sh            (JOBS=2 runs at a time by default; STARTS, ONLY_LEVERS, SEEDS narrow it)
#   python results/nutassembly-bc/table.py sweeps/nutassembly-bc > results/nutassembly-bc/table.md
set -euo pipefail
cd "$(dirname "$0")/../.."
root=sweeps/nutassembly-bc
. results/nut-runs.sh
nut_setup "$root"
# lever name -> uid train options
declare -A LEVERS=(
  [default]=""
  [steps50k]="--bc-steps 50000"
  [ensemble5]="--bc-ensemble 5"
  [ensemble10]="--bc-ensemble 10"
  [holdout]="--bc-holdout 0.2 --bc-steps 50000"
  [no-obs-norm]="--no-obs-norm"
  [wide]="--hidden 256,256"
  [obs-noise]="--bc-obs-noise 0.1"
  [ensemble5+obs-noise]="--bc-ensemble 5 --bc-obs-noise 0.1"
  [history2]="--bc-history 2"
  [ensemble5+history2]="--bc-ensemble 5 --bc-history 2"
  [ensemble5+wide]="--bc-ensemble 5 --hidden 256,256"
)
jobs=()
for start in ${STARTS:-default demos}; do
  kw="--env-kwarg reward=binary"
  [ "$start" = demos ] && kw="$kw --env-kwarg start=demos --env-kwarg start_file=$files"
  for lever in ${ONLY_LEVERS:-default steps50k ensemble5 ensemble10 holdout no-obs-norm wide obs-noise ensemble5+obs-noise history2 ensemble5+history2 ensemble5+wide}; do
    for seed in ${SEEDS:-0 1 2}; do
      out=$root/start-$start/$lever/seed$seed
      [ -f "$out/summary.json" ] && continue
      jobs+=("uid train --method bc --task robosuite/NutAssemblyRound --demos $root/nut.h5 $kw ${LEVERS[$lever]} --seed $seed --eval-episodes 20 --torch-threads 1 --out $out --overwrite --quiet")
    done
  done
done
run_jobs "$root" "${jobs[@]}"
