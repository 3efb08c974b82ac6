"""The mean action against sampled actions: how each trained policy scores when it acts as it did while
training (sampling from its Gaussian) and as the paper evaluates it (its mean action), and how wide its
Gaussian is. On the D2 sets the demonstrators are the optimal policy plus zero-mean action noise, so a
learner that matches the whole mixture learns that noise as its std while its mean action stays near the
optimal one: evaluating the mean strips the noise the learner imitated.

    python results/policy-noise/noise.py [ROOT...] [--episodes 20] [--out results/policy-noise]

A ROOT is a sweep folder (every finished run under it, one with a summary.json, is evaluated at the end
of training, checkpoints/latest.pt, and its policy saved, about 60 kB, as
--out/policies/SWEEP/TASK/DEMOS/METHOD/seedN.pt) or a folder of such saved policies (default:
--out/policies, what is committed here). Writes noise.csv and noise.md to --out and prints the table.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from uidil.analysis import evaluate_policy
from uidil.api import load_policy

SEED = 12345


def collect(roots: list[Path], store: Path) -> list[Path]:
    """The policy files to evaluate: finished runs' final policies saved into ``store`` (same
    SWEEP/TASK/DEMOS/METHOD/seedN layout), and policy files found under the roots."""
    files: list[Path] = []
    for root in roots:
        for ckpt in sorted(root.rglob("checkpoints/latest.pt")):
            run = ckpt.parent.parent
            if not (run / "summary.json").exists():  # finished runs only
                continue
            dest = store / Path(*run.parts[-5:-1]) / f"{run.name}.pt"
            dest.parent.mkdir(parents=True, exist_ok=True)
            load_policy(run).save(dest)
            files.append(dest)
        files += [p for p in sorted(root.rglob("seed*.pt")) if "checkpoints" not in p.parts and p not in files]
    return files


def measure(file: Path, episodes: int) -> dict:
    sweep, task, demos, method = file.parts[-5:-1]
    policy = load_policy(file, seed=SEED)
    std = float(np.mean([np.exp(net.log_std.detach().numpy()).mean() for net in policy.networks]))
    mean = evaluate_policy(policy, episodes, SEED)
    sampled = evaluate_policy(policy, episodes, SEED, stochastic=True)
    return {
        "sweep": sweep,
        "task": task,
        "demos": demos,
        "method": method,
        "seed": int(file.stem[4:]),
        "policy_std": std,
        "mean_action": float(mean.mean()),
        "sampled": float(sampled.mean()),
        "sampled_std": float(sampled.std()),
        "gap": float(mean.mean() - sampled.mean()),
        "policy": str(file),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("roots", nargs="*", type=Path)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent)
    args = ap.parse_args()
    roots = args.roots or [args.out / "policies"]
    rows = [measure(f, args.episodes) for f in collect(roots, args.out / "policies")]
    if not rows:
        raise SystemExit(f"no finished run or saved policy under {', '.join(map(str, roots))}")
    with open(args.out / "noise.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = [
        f"Returns of the policy at the end of training, {args.episodes} episodes each (seed {SEED}): its mean "
        "action (the paper's evaluation) and actions sampled from it (how it acted while training); "
        "policy std: the mean over action dimensions of its Gaussian's std.",
        "",
        "| sweep | task | demos | method | seed | policy std | mean action | sampled | mean - sampled |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["task"], r["demos"], r["sweep"], r["method"], r["seed"])):
        lines.append(
            f"| {r['sweep']} | {r['task']} | {r['demos']} | {r['method']} | {r['seed']} "
            f"| {r['policy_std']:.2f} | {r['mean_action']:.0f} | {r['sampled']:.0f} +- {r['sampled_std']:.0f} "
            f"| {r['gap']:.0f} |"
        )
    text = "\n".join(lines) + "\n"
    (args.out / "noise.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
