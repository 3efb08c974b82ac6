#!/usr/bin/env bash
# The demonstration sets shipped inside the package (src/uidil/datasets/), made by the project itself:
# TRPO experts on HalfCheetah-v5, seeds 0 and 1 with a tanh mean (experiments/shipped-demos.toml, run by uid sweep: resumable,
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
# ONLY='*seed1' bash results/shipped-demos/run.sh trains one seed only; EXPERT=DIR CHECKPOINT=STEP skip the choice below
uid sweep experiments/shipped-demos.toml --out "$sweep" ${ONLY:+--only "$ONLY"}
# the optimal demonstrator: in each finished run, the checkpoint whose evaluation return is nearest the UID authors'
# HalfCheetah optimal demonstrator's (4,129, their appendix), if within 10% of it; of those, the one whose share of its
# return holds best under the paper's smallest noise (xi 0.25, five episodes of 1,000 steps): a gait that noise flips
# over makes noisy demonstrators unlike the authors' (seed 1's 3.5M policy of a 10M run on 2026-12-24 flipped in 46%
# of the steps at xi 0.25, seed 0's 1.75M one in none)
# EXPERT=DIR CHECKPOINT=STEP skip the choice
read -r expert checkpoint < <(
  if [ -n "${EXPERT:-}" ]; then echo "$EXPERT ${CHECKPOINT:?with EXPERT, CHECKPOINT=STEP too}"; else
  python - "$sweep/HalfCheetah-v5/rl" <<'PY'
import sys
from pathlib import Path
from uidil.experts.collect import collect_d2, load_expert
AUTHORS_OPTIMAL = 4129.0
runs = [d for d in sorted(Path(sys.argv[1]).glob("seed*")) if (d / "summary.json").exists()]
held = {}
for d in runs:
    expert = load_expert(d)
    ckpt = min(expert.checkpoints, key=lambda c: abs((c.eval_return or -1e9) - AUTHORS_OPTIMAL))
    if abs(ckpt.eval_return - AUTHORS_OPTIMAL) > 0.1 * AUTHORS_OPTIMAL:
        print(f"{d.name}: no checkpoint within 10% of {AUTHORS_OPTIMAL:.0f} (nearest {ckpt.eval_return:.1f})", file=sys.stderr)
        continue
    noisy = collect_d2(expert, [0.25], include_optimal=False, transitions_per_demonstrator=5000, seed=0, checkpoint=ckpt.step)
    r = noisy.metadata["quality"]["xi0.25"]["mean_return"]
    held[(d, ckpt.step)] = r / ckpt.eval_return
    print(f"{d.name}: checkpoint {ckpt.step} (evaluation {ckpt.eval_return:.1f}), under xi 0.25 noise {r:.1f}", file=sys.stderr)
if not held:
    sys.exit("no expert reached within 10% of the authors' optimal return: train longer (experiments/shipped-demos.toml)")
d, step = max(held, key=held.get)
print(d, step)
PY
  fi)
echo "expert: $expert, optimal demonstrator: its checkpoint at step $checkpoint"
# the non-optimal demonstrators chosen by measured return to match the UID authors' HalfCheetah profile (D2 about
# 40 / 24 / 12% of the optimal return, D1 about 56 / 32 / -5%): calibrate.py probes every noise level of a grid /
# every checkpoint, picks the closest, collects 5,000 transitions per demonstrator and writes the quality table
# D2 as the authors' D2 files are made up: 10,000 optimal transitions (ten episodes) and 1,000 (one episode) of each
# noisy demonstrator, 77% optimal (with 5,000 of each, 25% optimal, GAIL and UID-GAIL learned little in 1-2M steps)
python "$here/calibrate.py" "$expert" --kind d2 --transitions 1000 --optimal-transitions 10000 \
  --checkpoint "$checkpoint" --out "$datasets/halfcheetah-v5-d2.h5" --table "$here/quality-d2.json"
python "$here/calibrate.py" "$expert" --kind d1 --checkpoint "$checkpoint" --out "$datasets/halfcheetah-v5-d1.h5" --table "$here/quality-d1.json"
# keep the expert's small files (checkpoint list with returns, metrics, config, summary) beside this script
rm -rf "$here/expert-halfcheetah-v5" && mkdir -p "$here/expert-halfcheetah-v5"
cp "$expert"/{config.json,expert.json,summary.json} "$here/expert-halfcheetah-v5/"
python -c "import sys; from uidil.runs import kept_metrics; sys.stdout.buffer.write(kept_metrics(open(sys.argv[1]).read()))" "$expert/metrics.jsonl" > "$here/expert-halfcheetah-v5/metrics.jsonl.xz"
{ uid demos info "$datasets/halfcheetah-v5-d2.h5"; uid demos info "$datasets/halfcheetah-v5-d1.h5"; } > "$here/info.txt"
cat "$here/info.txt"
