"""Put back into results/label-free/runs.tar.xz the 15 runs an archive-path clash of `uid report --keep-runs` lost
(issue 37): Walker2d-v5 D2 re-paired's bc, bc-select and GAIL without the penalty, seeds 0-4, whose folders shared
their names with HalfCheetah-v5's under the report's roots. results/fair-play/run.sh phase 2 made them again at the
same settings (the frozen worktree of results/fair-play/FROZEN.md: the same code for these methods); this script
checks that every remade run gives the committed summary.csv's numbers (to 1e-6) before it adds a file.

    python results/label-free/add-lost-runs.py [SWEEP]      # SWEEP: default sweeps/fair-play
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import sys
import tempfile
from pathlib import Path

from uidil.analysis import keep_runs

ROOT = Path(__file__).resolve().parents[2]
HERE = ROOT / "results" / "label-free"
CELL = Path("Walker2d-v5") / "D2-realigned"
#: the sweep's run folder -> the group name label-free's summary.csv gives it
GROUPS = {"bc": "bc", "bc-select": "bc-select", "gail-eval_schedule=tail-grad_penalty=0": "gail (grad_penalty=0)"}


def main() -> None:
    sweep = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "sweeps" / "fair-play"
    with open(HERE / "summary.csv") as f:
        committed = {
            (r["group"], int(r["seed"])): r
            for r in csv.DictReader(f)
            if r["task"] == "Walker2d-v5" and r["demos"] == "D2-realigned"
        }
    with tempfile.TemporaryDirectory() as tmp:
        stage = Path(tmp) / "runs"
        for folder, group in GROUPS.items():
            for seed in range(5):
                src = sweep / CELL / folder / f"seed{seed}"
                summary = json.loads((src / "summary.json").read_text())
                want = committed[(group, seed)]
                for key in ("final_return", "return_last100"):
                    if not want[key]:  # an offline run's summary.csv row has no return_last100
                        continue
                    got, ref = float(summary[key]), float(want[key])
                    if not math.isclose(got, ref, rel_tol=1e-6):
                        sys.exit(f"{src}: {key} {got} differs from results/label-free/summary.csv's {ref}")
                dest = stage / CELL / folder / f"seed{seed}"
                dest.mkdir(parents=True)
                for name in ("config.json", "summary.json", "metrics.jsonl"):
                    shutil.copyfile(src / name, dest / name)
                print(f"{CELL / folder / f'seed{seed}'}: final return {summary['final_return']:.1f} as committed")
        kept, skipped = keep_runs([stage], HERE / "runs")
    print(f"added {kept} runs to {HERE / 'runs.tar.xz'} ({skipped} skipped)")


if __name__ == "__main__":
    main()
