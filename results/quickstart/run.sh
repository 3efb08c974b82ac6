#!/usr/bin/env bash
# `uid quickstart` over seeds 0-2 (issue 25): each seed's printed tables and plot, then summary.md (mean over seeds,
# the acceptance checks). Resumable: the runs live under sweeps/quickstart. From the repository root:
#   bash results/quickstart/run.sh            (SEEDS="0 1 2" by default)
set -euo pipefail
cd "$(dirname "$0")/../.."
here=results/quickstart
for s in ${SEEDS:-0 1 2}; do
  out=sweeps/quickstart/seed$s
  uid quickstart --seed "$s" --out "$out" --quiet | tee "$here/seed$s.txt"
  cp "$out/learning-curves.png" "$here/seed$s-learning-curves.png"
done
python "$here/summary.py" sweeps/quickstart > "$here/summary.md"
cat "$here/summary.md"
