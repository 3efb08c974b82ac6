"""How UID and its backbone learn, from the runs' metrics.jsonl (no checkpoints needed): the evaluation
return (mean action) and the training return (sampled actions) over windows of training steps with the
t-test of each UID / backbone pair, and, over the last 40 evaluations, the policy's std, the
discriminator's mean D on each demonstrator (hidden labels, never read by training), its accuracy on agent
pairs and the mean policy reward.

    python results/table2-5seeds/dynamics.py [RUNS_DIR] [--out FILE.md]

RUNS_DIR holds TASK/DEMOS/METHOD/seedN run folders (default: this folder's runs/); prints Markdown and
writes it to --out (default: dynamics.md beside this script when RUNS_DIR is the default).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy import stats

from uidil.analysis import open_runs, read_metrics

WINDOWS = [(0, 500_000), (500_000, 1_000_000), (1_000_000, 1_500_000), (1_500_000, 2_000_000)]
PAIRS = [("uid-gail", "gail"), ("uid-wail", "wail")]


def load(run: Path) -> list[dict]:
    return read_metrics(run)  # metrics.jsonl or a kept run's metrics.jsonl.xz


def window_mean(rows: list[dict], key: str, lo: float, hi: float) -> float:
    vals = [r[key] for r in rows if key in r and lo < r["step"] <= hi]
    return float(np.mean(vals)) if vals else float("nan")


def tail(rows: list[dict], key: str, n: int = 40) -> float:
    vals = [r[key] for r in rows if key in r][-n:]
    return float(np.mean(vals)) if vals else float("nan")


def cell_runs(root: Path) -> dict[tuple[str, str, str], list[list[dict]]]:
    out: dict[tuple[str, str, str], list[list[dict]]] = {}
    for m in sorted(open_runs(root).glob("*/*/*/seed*/config.json")):  # runs/ or runs.tar.xz
        task, demos, method = m.parts[-5:-2]
        out.setdefault((task, demos, method), []).append(load(m.parent))
    return out


def fmt_p(a: list[float], b: list[float]) -> str:
    if len(a) < 2 or len(b) < 2:
        return "-"
    return f"{stats.ttest_ind(a, b).pvalue:.2f}"


def report(root: Path) -> str:
    runs = cell_runs(root)
    cells = sorted({(t, d) for t, d, _ in runs})
    heads = " | ".join(f"{lo / 1e6:g}-{hi / 1e6:g}M" for lo, hi in WINDOWS)
    lines = [
        "## Return over training: UID / backbone (p)",
        "",
        "Mean over seeds of each run's mean return in the window; eval: the mean action (the paper's "
        "evaluation); sampled: the training episodes' return (actions sampled from the policy). Four equal "
        "windows of 0.5M steps, every one shown; p: t-test per window, not corrected for the many tests.",
        "",
        f"| cell | pair | return | {heads} |",
        "|---|---|---|" + "---|" * len(WINDOWS),
    ]
    for task, demos in cells:
        for u, b in PAIRS:
            if (task, demos, u) not in runs or (task, demos, b) not in runs:
                continue
            for key, name in (("eval/return_mean", "eval"), ("train/episode_return", "sampled")):
                cols = []
                for lo, hi in WINDOWS:
                    a = [window_mean(r, key, lo, hi) for r in runs[task, demos, u]]
                    c = [window_mean(r, key, lo, hi) for r in runs[task, demos, b]]
                    cols.append(f"{np.mean(a):.0f} / {np.mean(c):.0f} ({fmt_p(a, c)})")
                lines.append(f"| {task} {demos} | {u} / {b} | {name} | " + " | ".join(cols) + " |")
    lines += [
        "",
        "## The end of training (last 40 evaluations)",
        "",
        'Mean over seeds. D_mean per demonstrator: D = probability of "demonstration" (UID: of the residual, '
        "good part); sources in file order (D2: xi = 0 / 0.25 / 0.4 / 0.6; D1: t1 ... t4, t4 the best). "
        'acc agent: share of agent pairs called "agent"; reward: mean policy reward on the agent\'s pairs.',
        "",
        "| cell | method | seeds | policy std | D_mean per demonstrator | acc agent | reward |",
        "|---|---|---|---|---|---|---|",
    ]
    for task, demos in cells:
        for method in ("gail", "uid-gail", "wail", "uid-wail"):
            rs = runs.get((task, demos, method))
            if not rs:
                continue
            keys = sorted(k for k in rs[0][-1] if k.startswith("disc/D_mean/"))
            d = " / ".join(f"{np.mean([tail(r, k) for r in rs]):.2f}" for k in keys) or "-"
            lines.append(
                f"| {task} {demos} | {method} | {len(rs)} | {np.mean([tail(r, 'policy/std') for r in rs]):.2f} "
                f"| {d} | {np.mean([tail(r, 'disc/acc_agent') for r in rs]):.3f} "
                f"| {np.mean([tail(r, 'reward/mean') for r in rs]):.3f} |"
            )
    return "\n".join(lines) + "\n"


def main() -> None:
    here = Path(__file__).parent
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="?", type=Path, default=here / "runs")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    default = args.runs == here / "runs"
    args.runs = open_runs(args.runs)  # runs/ or the runs.tar.xz kept beside it
    if not args.runs.is_dir():
        raise SystemExit(f"{args.runs} is not a folder of TASK/DEMOS/METHOD/seedN runs")
    text = report(args.runs)
    out = args.out or (here / "dynamics.md" if default else None)
    if out:
        out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
