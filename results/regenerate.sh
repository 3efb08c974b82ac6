#!/usr/bin/env bash
# Regenerate the results folders from their specs: uid sweep (resumable: run it again after an
# interruption and it continues where it stopped), then uid report. From the repository root, with
# ../shared/data present. Sweep folders (checkpoints, TensorBoard files) go to sweeps/ (not committed);
# each report keeps its runs' config.json / metrics.jsonl / summary.json in results/<name>/runs.tar.xz (read as
# results/<name>/runs/ by uid report and uid sweep --reuse), and
# each sweep takes those finished runs back with --reuse (a new machine trains only what is missing).
set -euo pipefail
cd "$(dirname "$0")/.."
only_hc='--only HalfCheetah-v5/D2/uid-gail-correction=nnpu-grad_penalty=0/* --only HalfCheetah-v5/D2/gail-grad_penalty=0/*
 --only HalfCheetah-v5/D2/uid-gail-correction=none-grad_penalty=10/* --only HalfCheetah-v5/D2/gail-grad_penalty=10/*'
step=${1:-all}  # all, methods-smoke, halfcheetah-d2, ablation-discriminator, experts, shipped-demos, table2, table2-baselines, ratios, d2-realigned, ratios-realigned; not in all: table2-5seeds, gail-no-penalty, stability, authors-recipe, recipe-levers, authors-recipe-table2, nutassembly-3m
if [ "$step" = all ] || [ "$step" = methods-smoke ]; then
  uid sweep experiments/methods-smoke.toml --out sweeps/methods-smoke --reuse results/methods-smoke/runs
  uid report sweeps/methods-smoke --out results/methods-smoke --keep-runs --title "HalfCheetah-v5, D2, seed 0, 300k steps (smoke)"
fi
if [ "$step" = all ] || [ "$step" = halfcheetah-d2 ]; then
  # the HalfCheetah part of the discriminator ablation that the two HalfCheetah-D2 folders report
  set -f  # the --only patterns are globs for uid, not for the shell
  # shellcheck disable=SC2086
  uid sweep experiments/ablation-discriminator.toml --out sweeps/ablation-discriminator $only_hc \
    --reuse results/ablation-discriminator/runs
  set +f
  a=sweeps/ablation-discriminator/HalfCheetah-v5/D2
  uid report $a/uid-gail-correction=nnpu-grad_penalty=0 $a/gail-grad_penalty=0 --out results/halfcheetah-d2 --keep-runs \
    --title "HalfCheetah-v5, authors' D2, 2M steps: this project's defaults (nnpu, no gradient penalty)"
  uid report $a/uid-gail-correction=none-grad_penalty=10 $a/gail-grad_penalty=10 --out results/halfcheetah-d2-authors-disc \
    --keep-runs --title "HalfCheetah-v5, authors' D2, 2M steps: the authors' discriminator (gradient penalty 10, correction none)"
fi
if [ "$step" = all ] || [ "$step" = ablation-discriminator ]; then
  # the whole discriminator ablation (HalfCheetah-v5 and Walker2d-v5 D2, 3 seeds x 2M), with its t-tests
  uid sweep experiments/ablation-discriminator.toml --out sweeps/ablation-discriminator \
    --reuse results/ablation-discriminator/runs
  uid report sweeps/ablation-discriminator --out results/ablation-discriminator --keep-runs \
    --title "Discriminator ablation: correction x gradient penalty, the authors' batch, one update, 3 seeds x 2M"
fi
if [ "$step" = all ] || [ "$step" = experts ]; then
  uid sweep experiments/experts.toml --out sweeps/experts --reuse results/experts/runs
  uid report sweeps/experts --out results/experts --keep-runs --title "TRPO experts (v5), seed 0"
fi
if [ "$step" = all ] || [ "$step" = shipped-demos ]; then
  bash results/shipped-demos/run.sh  # the expert sweep, then uid demos collect into src/uidil/datasets/
fi
if [ "$step" = all ] || [ "$step" = table2 ]; then
  # the paper's protocol is 5 seeds x 5M steps (the spec); this machine ran 3 seeds x 2M (about 4 hours)
  uid sweep experiments/table2.toml --out sweeps/table2 --seeds 0,1,2 --steps 2000000 --reuse results/table2/runs
  uid report sweeps/table2 --out results/table2 --keep-runs --title "Table 2 on the authors' files: 3 seeds x 2M steps"
fi
if [ "$step" = all ] || [ "$step" = table2-baselines ]; then
  # Table 2's other methods on HalfCheetah-v5 D2, at the budget Table 2 used here (3 seeds x 2M)
  uid sweep experiments/baselines.toml --out sweeps/table2-baselines --seeds 0,1,2 --steps 2000000 \
    --reuse results/table2-baselines/runs
  uid report sweeps/table2-baselines --out results/table2-baselines --keep-runs \
    --title "Table 2's other methods, HalfCheetah-v5 D2: 3 seeds x 2M steps"
  # T-REX and D-REX again, in a folder of their own (on another machine they come out different)
  uid sweep experiments/baselines.toml --out sweeps/rex-rerun --seeds 0,1,2 --steps 2000000 \
    --only 'HalfCheetah-v5/D2/t-rex/*' --only 'HalfCheetah-v5/D2/d-rex/*' --reuse results/table2-baselines/rex-rerun/runs
  uid report sweeps/rex-rerun --out results/table2-baselines/rex-rerun --keep-runs \
    --title "T-REX and D-REX rerun on a second machine: HalfCheetah-v5 D2, 3 seeds x 2M"
fi
if [ "$step" = all ] || [ "$step" = ratios ]; then
  # Figure 1 on HalfCheetah-v5: the authors' D2 files mixed 1:1, 1:3, 1:5 (2 seeds x 1M, the spec)
  reuse=(); if [ -e results/ratios/runs.tar.xz ] || [ -d results/ratios/runs ]; then reuse=(--reuse results/ratios/runs); fi
  uid sweep experiments/ratios.toml --out sweeps/ratios "${reuse[@]}"
  uid report sweeps/ratios --out results/ratios --keep-runs --title "Figure 1 on HalfCheetah-v5: optimal share and alpha"
fi
if [ "$step" = all ] || [ "$step" = d2-realigned ]; then
  # Table 2's D2 cells with the authors' optimal file re-paired (its actions are stored a row late)
  uid sweep experiments/d2-realigned.toml --out sweeps/d2-realigned --reuse results/d2-realigned/runs
  uid report sweeps/d2-realigned --out results/d2-realigned --keep-runs \
    --title "Table 2's D2 cells, optimal file re-paired (D2-realigned), 3 seeds x 2M steps"
  uid report results/d2-realigned/runs results/table2/runs/HalfCheetah-v5/D2 results/table2/runs/Walker2d-v5/D2 \
    --out results/d2-realigned/vs-stored --title "D2 as stored and re-paired (D2-realigned), 3 seeds x 2M steps"
fi
if [ "$step" = all ] || [ "$step" = ratios-realigned ]; then
  # Figure 1 on the re-paired files (2 seeds x 1M, the spec)
  reuse=(); if [ -e results/ratios-realigned/runs.tar.xz ] || [ -d results/ratios-realigned/runs ]; then reuse=(--reuse results/ratios-realigned/runs); fi
  uid sweep experiments/ratios-realigned.toml --out sweeps/ratios-realigned "${reuse[@]}"
  uid report sweeps/ratios-realigned --out results/ratios-realigned --keep-runs \
    --title "Figure 1 on HalfCheetah-v5, optimal file re-paired: optimal share and alpha, 2 seeds x 1M"
fi
if [ "$step" = table2-5seeds ]; then
  # not in "all": Table 2 with the paper's 5 seeds (x 2M steps), about 6 hours on 2 cores from nothing
  uid sweep experiments/table2.toml --out sweeps/table2-5seeds --seeds 0,1,2,3,4 --steps 2000000 \
    --reuse results/table2-5seeds/runs
  uid report sweeps/table2-5seeds --out results/table2-5seeds --keep-runs \
    --title "Table 2 on the authors' files: 5 seeds x 2M steps"
fi
if [ "$step" = stability ]; then
  # not in "all": the levers of issue 8 on Walker2d-v5 D2, against Table 2's default runs
  uid sweep experiments/stability.toml --out sweeps/stability --reuse results/stability/runs/stability
  uid report sweeps/stability results/table2/runs/Walker2d-v5/D2/uid-gail results/table2/runs/Walker2d-v5/D2/gail \
    --out results/stability --keep-runs --title "Stability levers on Walker2d-v5 D2"
fi
if [ "$step" = authors-recipe ]; then
  # not in "all": the UID authors' whole recipe on UID-GAIL and GAIL, D2 (3 seeds x 2M)
  reuse=(); if [ -e results/authors-recipe/runs.tar.xz ] || [ -d results/authors-recipe/runs ]; then reuse=(--reuse results/authors-recipe/runs); fi
  uid sweep experiments/authors-recipe.toml --out sweeps/authors-recipe "${reuse[@]}"
  uid report sweeps/authors-recipe --out results/authors-recipe --keep-runs \
    --title "The UID authors' whole recipe, the authors' D2 files, 3 seeds x 2M steps"
  t=results/table2/runs
  uid report results/authors-recipe/runs $t/HalfCheetah-v5/D2/uid-gail $t/HalfCheetah-v5/D2/gail \
    $t/Walker2d-v5/D2/uid-gail $t/Walker2d-v5/D2/gail --out results/authors-recipe/vs-defaults \
    --title "The authors' recipe against the defaults (results/table2, seeds 0-2)"
  python results/stability/arms.py results/authors-recipe/vs-defaults
fi
if [ "$step" = recipe-levers ]; then
  # not in "all": the authors' recipe one lever at a time on GAIL and UID-GAIL, HalfCheetah D2 (3 seeds x 2M)
  reuse=(); if [ -e results/recipe-levers/runs.tar.xz ]; then reuse=(--reuse results/recipe-levers/runs/recipe-levers); fi
  uid sweep experiments/recipe-levers.toml --out sweeps/recipe-levers "${reuse[@]}"
  a=results/ablation-discriminator/runs/HalfCheetah-v5/D2; t=results/table2/runs/HalfCheetah-v5/D2
  r=results/authors-recipe/runs/HalfCheetah-v5/D2
  uid report sweeps/recipe-levers $t/gail $t/uid-gail $r/gail $r/uid-gail "$a/gail-batch_size=1000-grad_penalty=10" \
    "$a/uid-gail-batch_size=1000-correction=none-grad_penalty=10" --out results/recipe-levers --keep-runs \
    --title "The UID authors' recipe one lever at a time, HalfCheetah-v5 D2"
  python results/stability/arms.py results/recipe-levers > results/recipe-levers/arms.md
fi
if [ "$step" = authors-recipe-table2 ]; then
  # not in "all": Table 2 (every method and cell) under the authors' whole recipe (3 seeds x 2M)
  reuse=(--reuse results/authors-recipe/runs); if [ -e results/authors-recipe-table2/runs.tar.xz ] || [ -d results/authors-recipe-table2/runs ]; then reuse+=(--reuse results/authors-recipe-table2/runs); fi
  uid sweep experiments/authors-recipe-table2.toml --out sweeps/authors-recipe-table2 "${reuse[@]}"
  uid report sweeps/authors-recipe-table2 --out results/authors-recipe-table2 --keep-runs \
    --title "Table 2 under the UID authors' whole recipe, 3 seeds x 2M steps"
fi
if [ "$step" = gail-no-penalty ]; then
  # not in "all": GAIL without the gradient penalty on every Table 2 cell (3 seeds x 2M; the D2 runs are the ablation's)
  reuse=(--reuse results/ablation-discriminator/runs); if [ -e results/gail-no-penalty/runs.tar.xz ] || [ -d results/gail-no-penalty/runs ]; then reuse+=(--reuse results/gail-no-penalty/runs); fi
  uid sweep experiments/gail-no-penalty.toml --out sweeps/gail-no-penalty "${reuse[@]}"
  uid report sweeps/gail-no-penalty --out results/gail-no-penalty --keep-runs \
    --title "GAIL without the gradient penalty on every Table 2 cell, 3 seeds x 2M"
  python results/gail-no-penalty/compare.py > results/gail-no-penalty/compare.md
fi
if [ "$step" = nutassembly-3m ]; then
  # not in "all": needs the robosuite extra; about 2 hours a run on 2 cores
  uid sweep experiments/nutassembly-3m.toml --out sweeps/nutassembly-3m --reuse results/nutassembly-3m/runs
  uid report sweeps/nutassembly-3m --out results/nutassembly-3m --keep-runs \
    --title "Nut Assembly (round), ten RoboTurk demonstrations, 3M steps"
fi
