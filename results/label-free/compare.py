"""Issue 24's goal, cell by cell: each label-free method against BC on everything and GAIL at its better
penalty setting, from the summary.csv files of `uid report` (default: results/label-free/summary.csv).

Per cell: every group's mean +- sample std (ddof=1) over seeds of the paper's number (the mean of the last
100 evaluations; an offline run's final policy's evaluation), its share of the optimal demonstrator's return
(the optimal source's mean over its whole file), and for each label-free group the one-sided Welch test
(H1: better) against BC and against the better of the GAIL groups (the higher mean), with Holm's correction
over the label-free groups x cells x references of the table.

    python results/label-free/compare.py [SUMMARY.csv ...] > results/label-free/compare.md
"""

from __future__ import annotations

import csv
import math
import sys
from collections import defaultdict
from pathlib import Path

from uidil.analysis import holm, mean_std, welch

LABEL_FREE = ("bc-filter", "bc-weight", "bc-select", "gail-filter", "gail-weight", "uid-ref", "ril-co")
REFERENCE = {"bc": "BC on everything", "gail": "GAIL"}
CEILINGS = {"2iwil": "2IWIL (20% labels)"}


def number(row: dict[str, str]) -> float:
    v = row.get("return_last100") or row.get("final_return")
    return float(v)


def main(paths: list[str]) -> int:
    paths = paths or [str(Path(__file__).parent / "summary.csv")]
    groups: dict[tuple[str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    method_of: dict[str, str] = {}
    optimal: dict[tuple[str, str], float] = {}
    for p in paths:
        with open(p) as f:
            for row in csv.DictReader(f):
                cell = (row["task"], row["demos"])
                groups[cell][row["group"]].append(number(row))
                method_of[row["group"]] = row["method"]
                if row.get("best_demo_return"):
                    optimal.setdefault(cell, float(row["best_demo_return"]))
    print("# Label-free methods against BC and GAIL, cell by cell\n")
    print(
        f"`python results/label-free/compare.py {' '.join(paths)}`. Mean +- sample std (ddof=1) over seeds of "
        "the paper's number (mean of the last 100 evaluations; offline: the final policy's evaluation); "
        "% opt: of the optimal demonstrator's return (its whole file); p: one-sided Welch (H1: the label-free "
        "method is better), Holm: corrected over every test of this table. An oracle (the optimal source "
        "alone) reads which source is optimal; 2IWIL reads 20% confidence labels: neither is label-free.\n"
    )
    tests: list[tuple[tuple[str, str], str, str, float]] = []
    lines: dict[tuple[str, str], list[str]] = {}
    for cell in sorted(groups):
        gs = groups[cell]
        opt = optimal.get(cell)
        refs = {"bc": [g for g in gs if method_of[g] == "bc" and "bc_holdout" not in g]}
        gail = [g for g in gs if method_of[g] == "gail"]
        if gail:
            refs["gail"] = [max(gail, key=lambda g: mean_std(gs[g])[0])]
        rows = []
        for g in sorted(gs, key=lambda g: -mean_std(gs[g])[0]):
            m, s, n = mean_std(gs[g])
            share = f"{100 * m / opt:.0f}%" if opt else "-"
            rows.append(f"| {g} | {m:.0f} ± {s:.0f} | {n} | {share} |")
            if method_of[g] in LABEL_FREE:
                for ref, names in refs.items():
                    for r in names:
                        tests.append((cell, g, r, welch(gs[g], gs[r], alternative="greater")[1]))
        lines[cell] = rows
    adjusted = holm([t[3] for t in tests])
    for cell in sorted(groups):
        print(f"## {cell[0]} {cell[1]} (optimal demonstrator {optimal.get(cell, float('nan')):.0f})\n")
        print("| group | mean ± std | seeds | % opt |\n|---|---|---|---|")
        print("\n".join(lines[cell]))
        own = [(t, a) for t, a in zip(tests, adjusted) if t[0] == cell]
        if own:
            print("\n| label-free | against | p (one-sided Welch) | Holm |\n|---|---|---|---|")
            for (c, g, r, p), a in own:
                fmt = lambda x: "-" if math.isnan(x) else f"{x:.4f}"  # noqa: E731
                print(f"| {g} | {r} | {fmt(p)} | {fmt(a)} |")
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
