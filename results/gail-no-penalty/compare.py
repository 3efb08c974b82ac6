"""GAIL without the gradient penalty (this folder) against Table 2 at the defaults (results/table2-5seeds).

    python results/gail-no-penalty/compare.py > results/gail-no-penalty/compare.md

Reads the two summary.csv files; per cell, the mean +- std (ddof 0) over seeds of the mean of the last 100
evaluations, and Student's two-sided t-test (equal variances: `uid report`'s own mean_std and ttest) of GAIL without
the penalty against GAIL with it and against UID-GAIL (both at the defaults), over all their seeds and over
seeds 0-2 only (the seeds this folder has)."""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

from uidil.analysis import mean_std, ttest

HERE = Path(__file__).resolve().parent
TABLE2 = HERE.parent / "table2-5seeds" / "summary.csv"


def returns(
    rows: list[dict[str, str]], task: str, demos: str, method: str, seeds: set[int] | None = None
) -> list[float]:
    return [
        float(r["return_last100"])
        for r in rows
        if (r["task"], r["demos"], r["method"]) == (task, demos, method)
        and r["return_last100"]
        and (seeds is None or int(r["seed"]) in seeds)
    ]


def fmt(xs: list[float]) -> str:
    m, s, n = mean_std(xs)
    return f"{m:.0f} +- {s:.0f} ({n})"


def p(a: list[float], b: list[float]) -> str:
    pvalue = ttest(a, b)[1]
    return "-" if math.isnan(pvalue) else f"{pvalue:.2f}"


def main() -> int:
    mine = list(csv.DictReader(open(HERE / "summary.csv")))
    table2 = list(csv.DictReader(open(TABLE2)))
    print(
        "| cell | GAIL, no penalty | GAIL, penalty 10 (defaults) | p | UID-GAIL (defaults) | p | "
        "seeds 0-2: GAIL penalty 10, p | seeds 0-2: UID-GAIL, p |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for task in sorted({r["task"] for r in mine}):
        for demos in sorted({r["demos"] for r in mine if r["task"] == task}):
            g0 = returns(mine, task, demos, "gail")
            seeds = {int(r["seed"]) for r in mine if (r["task"], r["demos"]) == (task, demos)}
            g10, uid = returns(table2, task, demos, "gail"), returns(table2, task, demos, "uid-gail")
            g10s, uids = (returns(table2, task, demos, m, seeds) for m in ("gail", "uid-gail"))
            print(
                f"| {task} {demos} | {fmt(g0)} | {fmt(g10)} | {p(g0, g10)} | {fmt(uid)} | {p(uid, g0)} | "
                f"{fmt(g10s)}, {p(g0, g10s)} | {fmt(uids)}, {p(uids, g0)} |"
            )
    print("\nMean of the last 100 evaluations, mean +- std over seeds (number of seeds); p: Student's t-test.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
