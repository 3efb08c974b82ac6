"""How far each run of experiments/nutassembly-bcterm.toml moved from the clone it started from (issue 38 item 4).

For every finished run under the given folders (default: sweeps/nutassembly-bcterm): the mean action's squared
error on the demonstration pairs that ``--init-policy bc`` held out, of the clone it started from (``init/val_mse``,
logged by the run), of its final policy and of its best-evaluation checkpoint (``uidil.analysis.clone_error``), with
the run's paper's number (the mean of its last 100 evaluations) and its share of evaluation episodes reaching the
handle. Needs the run folders' checkpoints (a report's runs.tar.xz keeps none): run it on the sweep folder, from the
repository root. Its rows are merged into closeness.csv beside this file (a run measured once stays there when a
later session's sweep folder no longer has it), and the table of every row is printed.

    python results/nutassembly-bcterm/closeness.py [SWEEP ...] > results/nutassembly-bcterm/closeness.md
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from uidil.analysis import clone_error, mean_std, read_metrics, read_summary

CSV = Path(__file__).with_name("closeness.csv")
FIELDS = ["arm", "method", "seed", "init", "final", "best", "return", "reached"]


def rows(roots: list[Path]) -> list[dict]:
    out = []
    for summary in sorted(p for root in roots for p in root.rglob("summary.json")):
        run = summary.parent
        if not (run / "checkpoints" / "latest.pt").exists():
            continue  # reused from an archive, which keeps no checkpoints (its row is in closeness.csv already)
        init = next((m["init/val_mse"] for m in read_metrics(run) if "init/val_mse" in m), None)
        if init is None:
            continue  # not a bc-started run
        s = read_summary(run)
        out.append(
            {
                "arm": "bc-term" if "bc_term=" in run.parent.name else "no-term",
                "method": s["method"],
                "seed": s["seed"],
                "init": float(init),
                "final": clone_error(run, "latest"),
                "best": clone_error(run, "best"),
                "return": float(s.get("return_last100", s["final_return"])),
                "reached": (s.get("task_metrics") or {}).get("reached"),
            }
        )
    return out


def main(argv: list[str]) -> None:
    roots = [Path(a) for a in argv] or [Path("sweeps/nutassembly-bcterm")]
    merged = {}
    if CSV.exists():
        for r in csv.DictReader(CSV.open()):
            merged[(r["arm"], r["method"], int(r["seed"]))] = {
                **r,
                "seed": int(r["seed"]),
                **{k: float(r[k]) for k in ("init", "final", "best", "return")},
                "reached": float(r["reached"]) if r["reached"] else None,
            }
    for r in rows(roots):
        merged[(r["arm"], r["method"], r["seed"])] = r
    table = [merged[k] for k in sorted(merged)]
    with CSV.open("w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        w.writerows({k: ("" if r[k] is None else r[k]) for k in FIELDS} for r in table)
    print("# How far the runs moved from their clone (`python results/nutassembly-bcterm/closeness.py`)\n")
    print(
        "Mean action's squared error on the pairs `--init-policy bc` held out (20% of the blocks, the run's seed): "
        "of the clone the run started from (`init/val_mse`), of its final policy and of its best-evaluation "
        "checkpoint; the paper's number (the mean of the last 100 evaluations of the return, rows within reach of the "
        "handle per episode: the files' 0/1 reward, `reward=binary`) and the share of "
        "evaluation episodes reaching the handle.\n"
    )
    print("| arm | method | seed | clone | final | best checkpoint | final / clone | paper's number | reached |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in table:
        reached = "" if r["reached"] is None else f"{100 * r['reached']:.0f}%"
        print(
            f"| {r['arm']} | {r['method']} | {r['seed']} | {r['init']:.4f} | {r['final']:.4f} | {r['best']:.4f} | "
            f"{r['final'] / r['init']:.2f} | {r['return']:.1f} | {reached} |"
        )
    for arm in ("bc-term", "no-term"):
        ratios = [r["final"] / r["init"] for r in table if r["arm"] == arm]
        if ratios:
            m, sd, _ = mean_std(ratios)
            print(f"\n{arm}: final / clone error {m:.2f} +- {sd:.2f} over {len(ratios)} runs")


if __name__ == "__main__":
    main(sys.argv[1:])
