"""What the discriminators say about each hidden source at the end of training (Figure 3's numbers).

    python results/table2/discriminators.py [RUNS_DIR] [--last N]      (default: results/table2/runs, 20)

Per task, demonstration set and GAIL-type method (GAIL, UID-GAIL): the share of each source's pairs
that the discriminator calls "demonstration" (``disc/p_demo/<source>``, logged by every run) and
its accuracy on agent pairs (``disc/acc_agent``), each the mean over the last N logged rows of a run
and then over its seeds. Sources best first by their mean return over the whole file
(:func:`uidil.reports.groups.source_return`), shown as "file / training set" where the run's
training set (the first 1,000 transitions of each file) averages otherwise.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from uidil.analysis import P_DEMO, source_return
from uidil.analysis import collect_runs as collect


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="?", type=Path, default=Path(__file__).parent / "runs")
    ap.add_argument("--last", type=int, default=20)
    args = ap.parse_args()
    groups = [g for g in collect(args.runs).groups if g.method in ("gail", "uid-gail")]
    for cell in sorted({g.cell for g in groups}):
        runs = [r for g in groups if g.cell == cell for r in g.runs]
        sources = {d["name"]: d for r in runs for d in r.demo_sources or [] if source_return(d) is not None}
        returns = {n: source_return(d) for n, d in sources.items()}

        def shown(n: str) -> str:
            train = sources[n].get("mean_return")
            both = train is not None and abs(train - returns[n]) >= 1.0
            return f" ({returns[n]:.0f}" + (f" / {train:.0f})" if both else ")")

        names = sorted({s for r in runs for s in r.p_demo_sources()}, key=lambda n: -returns.get(n, 0.0))
        print(f"\n{cell[0]} {cell[1]}: share of each source's pairs called 'demonstration', last {args.last} rows")
        print(
            "| method | seeds | "
            + " | ".join(n.split("_")[-1] + (shown(n) if n in returns else "") for n in names)
            + " | agent pairs called 'agent' |"
        )
        print("|---|---|" + "---|" * len(names) + "---|")
        for g in sorted((g for g in groups if g.cell == cell), key=lambda g: g.method):

            def mean_of(key: str) -> float:  # per run over its last rows, then over the seeds
                return statistics.mean(statistics.mean(r.series(key)[1][-args.last :]) for r in g.runs)

            print(
                f"| {g.method} | {g.n_seeds} | "
                + " | ".join(f"{mean_of(P_DEMO + n):.2f}" for n in names)
                + f" | {mean_of('disc/acc_agent'):.3f} |"
            )


if __name__ == "__main__":
    main()
