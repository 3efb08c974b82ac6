"""What the discriminators say about each hidden source at the end of training (Figure 3's numbers).

    python results/table2/discriminators.py [RUNS_DIR] [--last N]      (default: results/table2/runs, 20)

Per task, demonstration set and GAIL-type method (GAIL, UID-GAIL): the share of each source's pairs
that the discriminator calls "demonstration" (``disc/p_demo/<source>``, logged by every run) and
its accuracy on agent pairs (``disc/acc_agent``), each the mean over the last N logged rows of a run
and then over its seeds. Sources in order of their demonstrators' mean return (best first), read
from each run's demonstration file when it is there, else from the file names' order.
"""

from __future__ import annotations

import argparse
import collections
import json
import statistics
from pathlib import Path

PREFIX = "disc/p_demo/"


def source_returns(config: dict) -> dict[str, float]:
    """Mean episode return per source of the run's demonstration file ({} if the file is gone)."""
    try:
        from uidil.data.formats import load

        demos = load(config["demos"])
    except Exception:  # noqa: BLE001 - any missing or unreadable file: fall back to the names
        return {}
    return {row["name"]: row["mean_return"] for row in demos.source_table()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="?", type=Path, default=Path(__file__).parent / "runs")
    ap.add_argument("--last", type=int, default=20)
    args = ap.parse_args()
    cells: dict[tuple[str, str, str], list[dict[str, float]]] = collections.defaultdict(list)
    returns: dict[tuple[str, str], dict[str, float]] = {}
    for f in sorted(args.runs.rglob("metrics.jsonl")):
        config = json.loads((f.parent / "config.json").read_text())
        if config["method"] not in ("gail", "uid-gail"):
            continue
        rows = [json.loads(x) for x in f.read_text().splitlines() if x.strip()]
        rows = [r for r in rows if any(k.startswith(PREFIX) for k in r)][-args.last:]
        if not rows:
            continue
        keys = [k for k in rows[-1] if k.startswith(PREFIX)] + ["disc/acc_agent"]
        key = (config["task"], config.get("demos_name") or Path(config["demos"]).stem, config["method"])
        cells[key].append({k: statistics.mean(r[k] for r in rows) for k in keys})
        returns.setdefault(key[:2], source_returns(config))
    for (task, demos) in sorted({k[:2] for k in cells}):
        names = [k.removeprefix(PREFIX) for k in cells[(task, demos, "gail")][0] if k.startswith(PREFIX)] \
            if (task, demos, "gail") in cells else []
        ret = returns.get((task, demos), {})
        names.sort(key=lambda n: -ret.get(n, 0.0)) if ret else names.sort()
        print(f"\n{task} {demos}: share of each source's pairs called 'demonstration', last {args.last} rows")
        print("| method | seeds | " + " | ".join(
            f"{n.split('_')[-1]}" + (f" ({ret[n]:.0f})" if n in ret else "") for n in names) + " | agent pairs called 'agent' |")
        print("|---|---|" + "---|" * len(names) + "---|")
        for method in ("gail", "uid-gail"):
            runs = cells.get((task, demos, method), [])
            if not runs:
                continue
            vals = [statistics.mean(r[PREFIX + n] for r in runs) for n in names]
            acc = statistics.mean(r["disc/acc_agent"] for r in runs)
            print(f"| {method} | {len(runs)} | " + " | ".join(f"{v:.2f}" for v in vals) + f" | {acc:.3f} |")


if __name__ == "__main__":
    main()
