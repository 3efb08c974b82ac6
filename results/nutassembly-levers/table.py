"""The adversarial levers on Nut Assembly: per (method, arm), the mean of the last 10 evaluations (the files' 0/1
reach reward), the best evaluation, the evaluations above 0 and the training speed, from each run's metrics.jsonl.
Usage: python results/nutassembly-levers/table.py sweeps/nutassembly-levers > results/nutassembly-levers/table.md"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def main(root: str) -> int:
    rows = []
    for summary in sorted(Path(root).glob("*/*/seed*/summary.json")):
        run = summary.parent
        s = json.loads(summary.read_text())
        evals = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines() if x.strip()]
        rets = np.array([e["eval/return_mean"] for e in evals if "eval/return_mean" in e])
        first = f"{rets[0]:.1f}" if len(rets) else "-"
        rows.append(
            f"| {run.parent.parent.name} | {run.parent.name} | {run.name} | {s['steps']:,} | {rets[-10:].mean():.1f} | "
            f"{rets.max():.1f} | {int((rets > 0).sum())} of {len(rets)} | {first} | "
            f"{s.get('steps_per_second') or 0:,.0f} |"
        )
    if not rows:
        print(f"no finished runs under {root}", file=sys.stderr)
        return 1
    print(
        "| method | arm | seed | steps | mean of the last 10 evaluations | best | evaluations above 0 | first "
        "evaluation (25,000 steps) | training steps/s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
