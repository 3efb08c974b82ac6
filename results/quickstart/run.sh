#!/usr/bin/env bash
# `uid quickstart` over seeds 0-2 (issue 25): each seed's printed tables and plot, then summary.md (mean over seeds,
# the acceptance checks). Resumable: the runs live under sweeps/quickstart. From the repository root:
#   bash results/quickstart/run.sh            (SEEDS="0 1 2" by default)
#   STEPS=2000000 bash results/quickstart/run.sh   (another budget: runs under sweeps/quickstart-steps2000000, the
#                                                  tables and plots in results/quickstart/steps-2m)
set -euo pipefail
cd "$(dirname "$0")/../.."
here=results/quickstart
root=sweeps/quickstart
if [ -n "${STEPS:-}" ]; then root=sweeps/quickstart-steps$STEPS; here=$here/steps-$((STEPS / 1000000))m; mkdir -p "$here"; fi
for s in ${SEEDS:-0 1 2}; do
  out=$root/seed$s
  uid quickstart --seed "$s" --out "$out" ${STEPS:+--steps "$STEPS"} --quiet | tee "$here/seed$s.txt"
  cp "$out/learning-curves.png" "$here/seed$s-learning-curves.png"
done
python results/quickstart/summary.py "$root" > "$here/summary.md"
cat "$here/summary.md"
