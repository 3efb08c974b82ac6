#!/usr/bin/env bash
# Issue 27, point 4: UID-GAIL against GAIL and BC on robosuite/NutAssemblyRound from the ten RoboTurk demonstrations,
# 3 seeds x 3M steps, with the levers chosen on the 500k-step probes (experiments/nutassembly-3m-levers.toml), then the
# report with the t-tests of UID-GAIL against GAIL (ttests.md) and of every method against BC (versus.md).
# Resumable: a finished run is skipped, an interrupted one resumes from its last checkpoint. From the repository root,
# robosuite extra installed (about 35 min per pair of 3M-step runs on this project's 2-core machine on a fast day):
#   bash results/nutassembly-3m-levers/run.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
for seed in 0 1 2; do  # seed by seed, so that a session cut short leaves paired seeds
  uid sweep experiments/nutassembly-3m-levers.toml --out sweeps/nutassembly-3m-levers --workers 2 --seeds "$seed"
done
uid report sweeps/nutassembly-3m-levers --out results/nutassembly-3m-levers --keep-runs --versus bc \
  --title "Nut Assembly (round), ten RoboTurk demonstrations, 3M steps, the measured levers"
