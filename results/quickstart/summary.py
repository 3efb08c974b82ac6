"""The quickstart over seeds: each method's return (mean +- sample std over seeds), its share of the optimal
demonstrator's, and issue 25's checks (GAIL and UID-GAIL at least 50% of the optimal on the mean, every method
above the worst demonstrator). Usage: python results/quickstart/summary.py sweeps/quickstart > summary.md"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def main(root: str) -> int:
    rows: dict[str, list[float]] = {}
    walls: dict[str, list[float]] = {}
    demonstrators: dict[str, float] = {}
    seeds = sorted(Path(root).glob("seed*"))
    for seed in seeds:
        for summary in sorted(seed.glob("HalfCheetah-v5/D2/*/seed*/summary.json")):
            s = json.loads(summary.read_text())
            method = summary.parent.parent.name
            rows.setdefault(method, []).append(float(s["final_return"]))
            walls.setdefault(method, []).append(float(s.get("wall_seconds") or 0.0) / 60)
            for d in s.get("demo_sources") or []:
                demonstrators[d["name"]] = float(d.get("file_mean_return") or d["mean_return"])
    if not rows:
        print(f"no finished quickstart runs under {root}", file=sys.stderr)
        return 1
    best, worst = max(demonstrators.values()), min(demonstrators.values())
    print(f"# uid quickstart over {len(seeds)} seeds ({', '.join(s.name for s in seeds)})\n")
    print("HalfCheetah-v5, the shipped D2 set; return: an online method's mean over its final window of evaluations,")
    print("an offline one's final policy; mean +- sample std (ddof=1) over seeds.\n")
    print("| demonstrator | return |\n|---|---|")
    for name, r in sorted(demonstrators.items(), key=lambda x: -x[1]):
        print(f"| {name} | {r:.1f} |")
    print("\n| method | seeds | return | % of optimal | per seed | wall time (min, mean) |\n|---|---|---|---|---|---|")
    checks = []
    for method, rs in rows.items():
        x = np.asarray(rs)
        sd = x.std(ddof=1) if len(x) > 1 else float("nan")
        share = x.mean() / best
        per = " / ".join(f"{v:.0f}" for v in x)
        print(
            f"| {method} | {len(x)} | {x.mean():.1f} +- {sd:.1f} | {100 * share:.0f}% | {per} | {np.mean(walls[method]):.1f} |"
        )
        checks.append((f"{method} above the worst demonstrator ({worst:.1f})", x.mean() > worst))
        if method in ("gail", "uid-gail"):
            checks.append((f"{method} at least 50% of the optimal ({0.5 * best:.1f})", share >= 0.5))
    print("\nChecks (issue 25):\n")
    for what, ok in checks:
        print(f"- {'holds' if ok else '**fails**'}: {what}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "sweeps/quickstart"))
