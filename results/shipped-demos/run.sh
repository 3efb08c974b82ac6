#!/usr/bin/env bash
# The demonstration sets shipped inside the package (src/uidil/datasets/), made by the project itself:
# TRPO experts on HalfCheetah-v5, seeds 0-2 (experiments/shipped-demos.toml, run by uid sweep: resumable,
# run this script again after an interruption; TRPO on HalfCheetah gets stuck in a poor gait on some
# seeds), the one with the best final return chosen, then D2 (the expert with Gaussian action noise, the paper's noise
# model a ~ N(mean action, xi^2)) and D1 (three checkpoints plus the expert), their noise levels / checkpoints
# chosen by measured return (calibrate.py); D2 holds ten optimal episodes and one of each noisy demonstrator (the
# authors' D2 make-up), D1 5,000 transitions (five episodes) per demonstrator.
# From the repository root: bash results/shipped-demos/run.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
here=results/shipped-demos
datasets=src/uidil/datasets
sweep=sweeps/shipped-demos
# ONLY='*seed1' bash results/shipped-demos/run.sh trains one seed only; EXPERT=DIR skips the choice below
uid sweep experiments/shipped-demos.toml --out "$sweep" ${ONLY:+--only "$ONLY"}
# the expert: of the finished runs, the one whose return holds best under the paper's smallest noise (xi 0.25, five
# episodes of 1,000 steps); a gait that noise flips over makes noisy demonstrators unlike the authors' (seed 2 of
# 2026-12-18 ran tilted, pitch 0.9 rad, and fell to 21% of its return at xi 0.2; seed 1 ran level, 47% at xi 0.6)
expert=${EXPERT:-$(python - "$sweep/HalfCheetah-v5/rl" <<'PY'
import json, sys
from pathlib import Path
from uidil.experts.collect import collect_d2, load_expert
runs = [d for d in sorted(Path(sys.argv[1]).glob("seed*")) if (d / "summary.json").exists()]
held = {}
for d in runs:
    noisy = collect_d2(load_expert(d), [0.25], include_optimal=False, transitions_per_demonstrator=5000, seed=0)
    held[d] = noisy.metadata["quality"]["xi0.25"]["mean_return"]
    final = json.loads((d / "summary.json").read_text())["final_return"]
    print(f"{d.name}: final return {final:.1f}, under xi 0.25 noise {held[d]:.1f}", file=sys.stderr)
print(max(held, key=held.get))
PY
)}
echo "expert: $expert"
# the non-optimal demonstrators chosen by measured return to match the UID authors' HalfCheetah profile (D2 about
# 40 / 24 / 12% of the optimal return, D1 about 56 / 32 / -5%): calibrate.py probes every noise level of a grid /
# every checkpoint, picks the closest, collects 5,000 transitions per demonstrator and writes the quality table
# D2 as the authors' D2 files are made up: 10,000 optimal transitions (ten episodes) and 1,000 (one episode) of each
# noisy demonstrator, 77% optimal (with 5,000 of each, 25% optimal, GAIL and UID-GAIL learned little in 1-2M steps)
python "$here/calibrate.py" "$expert" --kind d2 --transitions 1000 --optimal-transitions 10000 \
  --out "$datasets/halfcheetah-v5-d2.h5" --table "$here/quality-d2.json"
python "$here/calibrate.py" "$expert" --kind d1 --out "$datasets/halfcheetah-v5-d1.h5" --table "$here/quality-d1.json"
# keep the expert's small files (checkpoint list with returns, metrics, config, summary) beside this script
rm -rf "$here/expert-halfcheetah-v5" && mkdir -p "$here/expert-halfcheetah-v5"
cp "$expert"/{config.json,expert.json,summary.json} "$here/expert-halfcheetah-v5/"
python -c "import sys; from uidil.runs import kept_metrics; sys.stdout.buffer.write(kept_metrics(open(sys.argv[1]).read()))" "$expert/metrics.jsonl" > "$here/expert-halfcheetah-v5/metrics.jsonl.xz"
{ uid demos info "$datasets/halfcheetah-v5-d2.h5"; uid demos info "$datasets/halfcheetah-v5-d1.h5"; } > "$here/info.txt"
cat "$here/info.txt"
