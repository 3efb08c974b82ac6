"""The stability study's table: each lever against its method's defaults, per cell.

    python results/stability/arms.py [REPORT_DIR]      (default: results/stability)
    python results/stability/arms.py results/authors-recipe/vs-defaults

Reads the report's summary.csv (one row per run). A method's defaults are its group whose runs are
Table 2's (their `run` path lies under results/table2/runs); every other group of the method is a
lever. Per group: the seeds' numbers (the mean of the last 100 evaluations), mean +- std (ddof 0),
Student's t-test against the method's defaults (scipy.stats.ttest_ind, equal variances), and how many
of the runs' last 100 evaluations stood still (results/table2/stability.py: 1,000 steps, return under
1,100), read from each run's folder as summary.csv names it (Walker2d only: elsewhere a low return
is not standing still, and the column says "-").
"""

from __future__ import annotations

import csv
import statistics
import sys
from pathlib import Path

from scipy import stats

from uidil.analysis import open_runs

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "table2"))
from stability import rows as run_rows  # noqa: E402


def standing(run: Path) -> int | None:
    """How many of the run's last 100 evaluations stood still (None where its folder is gone)."""
    run = open_runs(run)  # a kept run's folder inside its study's runs.tar.xz
    got = run_rows(run) if (run / "config.json").is_file() else []
    return got[0]["standing"] if got else None


def main() -> None:
    report = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parent)
    with open(report / "summary.csv") as f:
        runs = [r for r in csv.DictReader(f) if r["return_last100"]]
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for r in runs:
        groups.setdefault((f"{r['task']} {r['demos']}", r["method"], r["group"]), []).append(r)
    print(
        "| cell | method | group | seeds | mean +- std | p vs the method's defaults | standing still (of 100 x seeds) |"
    )
    print("|---|---|---|---|---|---|---|")
    for cell, method in sorted({(c, m) for c, m, _ in groups}, key=lambda cm: (cm[0], cm[1] != "uid-gail", cm[1])):
        mine = {g: rs for (c, m, g), rs in groups.items() if (c, m) == (cell, method)}
        defaults = [g for g, rs in mine.items() if all("results/table2/runs" in r["run"] for r in rs)]
        base = [float(r["return_last100"]) for r in mine[defaults[0]]] if len(defaults) == 1 else None
        for g, rs in sorted(mine.items(), key=lambda kv: (kv[0] not in defaults, kv[0])):
            rs = sorted(rs, key=lambda r: int(r["seed"]))
            vals = [float(r["return_last100"]) for r in rs]
            p = "-" if g in defaults or base is None or len(vals) < 2 else f"{stats.ttest_ind(vals, base).pvalue:.2f}"
            still = [standing(Path(r["run"])) for r in rs] if cell.startswith("Walker2d") else None
            still_txt = "-" if still is None else str(sum(still)) if all(s is not None for s in still) else "?"
            name = f"{g} (defaults)" if g in defaults else g
            print(
                f"| {cell} | {method} | {name} | {' / '.join(f'{v:.0f}' for v in vals)} | "
                f"{statistics.mean(vals):.0f} +- {statistics.pstdev(vals):.0f} | {p} | {still_txt} |"
            )


if __name__ == "__main__":
    main()
