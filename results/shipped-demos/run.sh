#!/usr/bin/env bash
# The demonstration sets shipped inside the package (src/uidil/datasets/), made by the project itself:
# TRPO experts on HalfCheetah-v5, seeds 0-2 (experiments/shipped-demos.toml, run by uid sweep: resumable,
# run this script again after an interruption; TRPO on HalfCheetah gets stuck in a poor gait on some
# seeds), the one with the best final return chosen, then D2 (the expert with Gaussian action noise, the paper's noise
# model a ~ N(mean action, xi^2)) and D1 (three checkpoints plus the expert), their noise levels / checkpoints
# chosen by measured return (calibrate.py), 5,000 transitions (five episodes) per demonstrator.
# From the repository root: bash results/shipped-demos/run.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
here=results/shipped-demos
datasets=src/uidil/datasets
sweep=sweeps/shipped-demos
# ONLY='*seed2' bash results/shipped-demos/run.sh trains one seed only (seed 2 was the best of three before)
uid sweep experiments/shipped-demos.toml --out "$sweep" ${ONLY:+--only "$ONLY"}
expert=$(python - "$sweep/HalfCheetah-v5/rl" <<'PY'
import json, sys
from pathlib import Path
runs = {d: json.loads((d / "summary.json").read_text())["final_return"] for d in Path(sys.argv[1]).glob("seed*")}
for d, r in sorted(runs.items()):
    print(f"{d.name}: final return {r:.1f}", file=sys.stderr)
print(max(runs, key=runs.get))
PY
)
echo "expert: $expert"
# the non-optimal demonstrators chosen by measured return to match the UID authors' HalfCheetah profile (D2 about
# 40 / 24 / 12% of the optimal return, D1 about 56 / 32 / -5%): calibrate.py probes every noise level of a grid /
# every checkpoint, picks the closest, collects 5,000 transitions per demonstrator and writes the quality table
python "$here/calibrate.py" "$expert" --kind d2 --out "$datasets/halfcheetah-v5-d2.h5" --table "$here/quality-d2.json"
python "$here/calibrate.py" "$expert" --kind d1 --out "$datasets/halfcheetah-v5-d1.h5" --table "$here/quality-d1.json"
# keep the expert's small files (checkpoint list with returns, metrics, config, summary) beside this script
rm -rf "$here/expert-halfcheetah-v5" && mkdir -p "$here/expert-halfcheetah-v5"
cp "$expert"/{config.json,expert.json,summary.json} "$here/expert-halfcheetah-v5/"
python -c "import sys; from uidil.runs import kept_metrics; sys.stdout.buffer.write(kept_metrics(open(sys.argv[1]).read()))" "$expert/metrics.jsonl" > "$here/expert-halfcheetah-v5/metrics.jsonl.xz"
{ uid demos info "$datasets/halfcheetah-v5-d2.h5"; uid demos info "$datasets/halfcheetah-v5-d1.h5"; } > "$here/info.txt"
cat "$here/info.txt"
