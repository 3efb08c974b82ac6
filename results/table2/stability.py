"""Why Walker2d runs swing: per run, the last 100 evaluations against what the discriminator did.

    python results/table2/stability.py [RUNS_DIR]      (default: results/table2/runs)

A Walker2d evaluation of 1,000 steps that returns under 1,100 is the policy standing still (the
environment pays 1 per step alive, and little else when it does not walk): the mean action has
learned to survive, not to walk. Printed per run: the paper's number (mean of the last 100
evaluations), how many of those 100 stood still, the mean training-episode return of the same
window (the stochastic policy), and, over the same window, the mean GAIL-type reward the agent got
(reward/mean) and the discriminator's accuracy on agent pairs (disc/acc_agent).
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

from uidil.analysis import open_runs, read_metrics


def rows(runs: Path) -> list[dict]:
    out = []
    runs = open_runs(runs)  # a kept runs/ folder, or runs.tar.xz beside where it was
    for f in sorted(runs.rglob("config.json")):
        lines = read_metrics(f.parent)
        ev = [x for x in lines if "eval/return_mean" in x][-100:]
        if not ev or "Walker2d" not in str(f):
            continue
        first = ev[0]["step"]
        window = [x for x in lines if x["step"] >= first]

        def mean(key: str) -> float:
            vals = [x[key] for x in window if key in x]
            return statistics.mean(vals) if vals else float("nan")

        out.append(
            {
                "run": str(f.parent.relative_to(runs)),
                "last100": statistics.mean(x["eval/return_mean"] for x in ev),
                "standing": sum(x["eval/length_mean"] > 990 and x["eval/return_mean"] < 1100 for x in ev),
                "train_return": mean("train/episode_return"),
                "reward": mean("reward/mean"),
                "acc_agent": mean("disc/acc_agent"),
            }
        )
    return out


def main() -> None:
    runs = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parent / "runs")
    print(
        "| run | mean of last 100 evals | of them standing still | training-episode return | reward/mean | "
        "disc/acc_agent |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows(runs):
        print(
            f"| {r['run']} | {r['last100']:.0f} | {r['standing']} | {r['train_return']:.0f} | {r['reward']:.3f} | "
            f"{r['acc_agent']:.3f} |"
        )


if __name__ == "__main__":
    main()
