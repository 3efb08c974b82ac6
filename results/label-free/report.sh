#!/usr/bin/env bash
# The label-free report: the runs of sweeps/label-free (experiments/label-free.toml), the selection cells' runs
# at the chosen settings from sweeps/label-free-select (the same code and settings: not run twice), and the
# GAIL / UID-GAIL runs of earlier studies on the same cells (results/gail-no-penalty, results/table2-5seeds,
# results/d2-realigned), uid-ref and ril-co from sweeps/label-free-online, then compare.md. From the repository root.
set -euo pipefail
cd "$(dirname "$0")/../.."
S=sweeps/label-free-select
roots=()
for d in sweeps/label-free/*/*; do
  case "$d" in
    */HalfCheetah-v5/D2-realigned|*/Walker2d-v5/D1) continue ;;  # the selection cells: from $S below
    */demos) continue ;;
  esac
  [ -d "$d" ] && roots+=("$d")
done
for t in HalfCheetah-v5/D2-realigned Walker2d-v5/D1; do
  for g in bc bc-filter-keep_share=0.25 bc-weight-score_temperature=1 bc-select; do
    [ -d "$S/$t/$g" ] && roots+=("$S/$t/$g")
  done
  # from the 5-seed plan on these cells: the online methods, and seeds 3-4 of the offline ones (seeds 0-2 are
  # the selection's runs above: the same code and settings, not counted twice)
  for g in sweeps/label-free/$t/*; do
    case "$(basename "$g")" in
      bc|bc-filter|bc-weight|bc-select)
        for d in "$g"/seed3 "$g"/seed4; do [ -f "$d/summary.json" ] && roots+=("$d"); done ;;
      *) [ -d "$g" ] && roots+=("$g") ;;
    esac
  done
done
# uid-ref and ril-co (experiments/label-free-online.toml)
for d in sweeps/label-free-online/*/*; do
  case "$d" in */demos) continue ;; esac
  [ -d "$d" ] && roots+=("$d")
done
for t in HalfCheetah-v5 Walker2d-v5; do
  roots+=("results/gail-no-penalty/runs/$t/D1" "results/table2-5seeds/runs/$t/D1/gail" "results/table2-5seeds/runs/$t/D1/uid-gail"
          "results/d2-realigned/runs/$t/D2-realigned/gail" "results/d2-realigned/runs/$t/D2-realigned/uid-gail")
done
uid report "${roots[@]}" --out results/label-free --keep-runs --title "Label-free methods against BC and GAIL (issue 24)"
python results/label-free/compare.py > results/label-free/compare.md
echo "wrote results/label-free/compare.md"
