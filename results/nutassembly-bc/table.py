"""The BC levers on Nut Assembly: each (start option, lever)'s final return over seeds (mean +- sample std, ddof=1),
as a share of the ten demonstrations' mean reach return (their stored 0/1 reward summed per file).
Usage: python results/nutassembly-bc/table.py sweeps/nutassembly-bc > results/nutassembly-bc/table.md"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def main(root: str) -> int:
    cells: dict[tuple[str, str], list[float]] = {}
    demos: list[float] = []
    for summary in sorted(Path(root).glob("start-*/*/seed*/summary.json")):
        s = json.loads(summary.read_text())
        lever, start = summary.parent.parent.name, summary.parent.parent.parent.name.removeprefix("start-")
        cells.setdefault((start, lever), []).append(float(s["final_return"]))
        if not demos:
            demos = [float(d.get("file_mean_return") or d["mean_return"]) for d in s.get("demo_sources") or []]
    if not cells:
        print(f"no finished runs under {root}", file=sys.stderr)
        return 1
    target = float(np.mean(demos))
    print(f"The ten demonstrations' mean reach return (reward=binary): {target:.1f}; half of it: {target / 2:.1f}.\n")
    print("| start | lever | seeds | return (mean +- std) | % of the demonstrations' | per seed |")
    print("|---|---|---|---|---|---|")
    for (start, lever), rs in sorted(cells.items()):
        x = np.asarray(rs)
        sd = f"{x.std(ddof=1):.1f}" if len(x) > 1 else "-"
        per = " / ".join(f"{v:.0f}" for v in x)
        print(f"| {start} | {lever} | {len(x)} | {x.mean():.1f} +- {sd} | {100 * x.mean() / target:.0f}% | {per} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
