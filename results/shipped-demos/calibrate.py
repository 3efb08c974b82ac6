"""Shipped sets with the UID authors' quality profile: their non-optimal demonstrators chosen *by measured
return*, not by noise level or checkpoint step.

The UID appendix's HalfCheetah demonstrators, as shares of the optimal one's return: D2 (action noise) about
40% / 24% / 12%, D1 (checkpoints) about 56% / 32% / -5%. A first pass collects every candidate (each noise
level of a fine grid, each checkpoint of the expert) exactly as the set will hold it (``--transitions``, the
seed, its own noise stream), and each target share takes the candidate whose measured share is closest (the
return under noise is far from smooth in xi on HalfCheetah: a run either keeps its gait or flips over, so
a share measured on other episodes does not carry over); the set is collected with those, and its shares
are printed, written into the file's metadata (``metadata["targets"]``) and into ``--table`` (JSON).

    python results/shipped-demos/calibrate.py EXPERT --kind d2 --transitions 1000 --optimal-transitions 10000 \
        --out src/uidil/datasets/halfcheetah-v5-d2.h5
    python results/shipped-demos/calibrate.py EXPERT --kind d1 --out src/uidil/datasets/halfcheetah-v5-d1.h5
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

#: target shares of the optimal demonstrator's return (UID appendix, HalfCheetah)
TARGETS = {"d2": (0.40, 0.24, 0.12), "d1": (0.56, 0.32, -0.05)}
#: D2's probe grid of noise levels xi (the paper's model a ~ N(mean action, xi^2))
GRID = tuple(round(float(x), 4) for x in np.arange(0.05, 1.0001, 0.0125))


def shares(demos, optimal: str = "optimal") -> dict[str, float]:
    """Each source's mean episode return as a share of the optimal source's."""
    q = demos.metadata["quality"]
    best = float(q[optimal]["mean_return"])
    return {name: float(v["mean_return"]) / best for name, v in q.items()}


def pick(measured: dict, targets: tuple[float, ...], worse: int = 1) -> list:
    """For each target share, best first, the candidate whose measured share is closest among those beyond the
    previous pick in the direction of ``worse`` (+1: a larger key is a worse demonstrator, D2's noise level;
    -1: a smaller one, D1's checkpoint step), so the demonstrators keep the authors' order (a noisier one
    below a less noisy one; an earlier checkpoint below a later one): on a single episode the return under
    noise is far from smooth in xi (an episode that flips over scores little at any noise level), and the
    closest share alone could take such an outlier at a small xi for the worst demonstrator."""
    chosen: list = []
    for t in sorted(targets, reverse=True):
        left = {k: v for k, v in measured.items() if not chosen or (k - chosen[-1]) * worse > 0}
        if not left:
            raise SystemExit(f"no candidate left beyond {chosen[-1]} for the target share {t}: widen the grid")
        chosen.append(min(left, key=lambda k: (abs(left[k] - t), k)))
    return chosen


def add_initial_checkpoint(expert_dir: Path) -> bool:
    """Add the expert's training run's initial policy (step 0: the same construction as its start, from its
    ``config.json`` and seed) to its checkpoints, for D1's worst demonstrator (the authors' is below zero: an
    early policy, before the first kept checkpoint at 250,000 steps). Returns whether it was added."""
    from uidil.algorithms.online import OnlineTrainer
    from uidil.config import TrainConfig
    from uidil.runs import atomic_torch_save, atomic_write_text

    index = expert_dir / "expert.json"
    info = json.loads(index.read_text())
    if any(c["step"] == 0 for c in info["checkpoints"]):
        return False
    cfg = TrainConfig.from_dict(json.loads((expert_dir / "config.json").read_text()))
    trainer = OnlineTrainer(cfg, None, None)
    rel = "checkpoints/step_0.pt"
    atomic_torch_save({"policy": trainer.policy.state_dict(), "step": 0, "eval_return": None}, expert_dir / rel)
    info["checkpoints"] = [{"path": rel, "step": 0, "eval_return": None}, *info["checkpoints"]]
    atomic_write_text(index, json.dumps(info, indent=2) + "\n")
    return True


def as_of(expert, step: int | None):
    """The expert folder as if its training had stopped at checkpoint ``step``: that checkpoint is the final
    policy (the optimal demonstrator) and only the checkpoints before it remain (D1's candidates)."""
    if step is None:
        return expert
    import dataclasses as dc

    final = expert.find(step)
    return dc.replace(expert, final=final, checkpoints=tuple(c for c in expert.checkpoints if c.step <= final.step))


def collect_d2_set(expert, levels: list[float], args) -> object:
    """D2 with the optimal demonstrator at ``--optimal-transitions`` and each noise level at ``--transitions``:
    collected apart (each demonstrator has its own noise stream and the same start states either way) and
    merged, the quality tables of both kept."""
    import dataclasses as dc

    from uidil.data import Demonstrations
    from uidil.experts.collect import collect_d2

    n_opt = args.optimal_transitions or args.transitions
    if n_opt == args.transitions:
        return collect_d2(
            expert, levels, transitions_per_demonstrator=args.transitions, seed=args.seed, checkpoint=args.checkpoint
        )
    opt = collect_d2(expert, [], transitions_per_demonstrator=n_opt, seed=args.seed, checkpoint=args.checkpoint)
    noisy = collect_d2(
        expert,
        levels,
        include_optimal=False,
        transitions_per_demonstrator=args.transitions,
        seed=args.seed,
        checkpoint=args.checkpoint,
    )
    both = Demonstrations.concatenate([opt, noisy])
    meta = dict(noisy.metadata)
    meta["quality"] = {**opt.metadata["quality"], **noisy.metadata["quality"]}
    meta["sources"] = {**opt.metadata["sources"], **noisy.metadata["sources"]}
    meta["collection"] = {**noisy.metadata["collection"], "optimal_action": "mean", "optimal_transitions": n_opt}
    return dc.replace(both, metadata=meta)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("expert", help="expert folder (uid expert train / the shipped-demos sweep's rl run)")
    ap.add_argument("--kind", choices=("d1", "d2"), required=True)
    ap.add_argument("--out", required=True, help="demonstration file to write")
    ap.add_argument("--transitions", type=int, default=5000, help="transitions per demonstrator of the set")
    ap.add_argument(
        "--optimal-transitions",
        type=int,
        default=None,
        help="d2: transitions of the optimal demonstrator (default --transitions; the UID authors' D2 files hold "
        "10,000 optimal transitions and 1,000 of each noisy demonstrator)",
    )
    ap.add_argument(
        "--checkpoint",
        type=int,
        default=None,
        help="the step of the expert's checkpoint that acts as the optimal demonstrator (default: the final one); "
        "D1's candidates are then the checkpoints before it",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--table", default=None, help="JSON file for the quality table (default: beside --out)")
    args = ap.parse_args(argv)
    from uidil.data import save
    from uidil.experts.collect import _noise_name, collect_d1, load_expert

    if args.kind == "d1" and add_initial_checkpoint(Path(args.expert)):
        print("added the initial policy (step 0) to the expert's checkpoints", flush=True)
    expert = as_of(load_expert(args.expert), args.checkpoint)
    args.checkpoint = None  # the expert now ends there
    targets = TARGETS[args.kind]
    # the probe collects each candidate exactly as the set will (same transitions, seed and noise stream per
    # demonstrator), so the chosen demonstrators' shares in the set are the measured ones
    if args.kind == "d2":
        probe = collect_d2_set(expert, list(GRID), args)
        by_name = shares(probe)
        measured = {xi: by_name[_noise_name(xi)] for xi in GRID}
        print("probe (xi: share): " + ", ".join(f"{x:g}: {v:.2f}" for x, v in measured.items()), flush=True)
        chosen = sorted(pick(measured, targets, worse=1))
        demos = collect_d2_set(expert, chosen, args)
        picks = [f"xi {x:g}" for x in chosen]
    else:
        cands = [c for c in expert.checkpoints if c != expert.final]
        probe = collect_d1(
            expert, checkpoints=[c.step for c in cands], transitions_per_demonstrator=args.transitions, seed=args.seed
        )
        by_name = shares(probe)
        steps = {c.step: by_name[f"step{c.step}"] for c in cands}
        print("probe (step: share): " + ", ".join(f"{k}: {v:.2f}" for k, v in steps.items()), flush=True)
        chosen_steps = pick(steps, targets, worse=-1)
        demos = collect_d1(
            expert, checkpoints=chosen_steps, transitions_per_demonstrator=args.transitions, seed=args.seed
        )
        picks = [f"step {s}" for s in chosen_steps]
    got = shares(demos)
    names = [n for n in demos.source_names if n != "optimal"]
    ordered = sorted(names, key=lambda n: -got[n])
    table = {
        "kind": args.kind,
        "optimal_return": float(demos.metadata["quality"]["optimal"]["mean_return"]),
        "demonstrators": [
            {
                "source": n,
                "target_share": t,
                "share": round(got[n], 4),
                "mean_return": float(demos.metadata["quality"][n]["mean_return"]),
            }
            for n, t in zip(ordered, sorted(targets, reverse=True), strict=True)
        ],
        "chosen": picks,
        "seed": args.seed,
    }
    demos = dataclasses.replace(demos, metadata={**demos.metadata, "targets": table})
    save(demos, args.out, overwrite=True)
    out_table = Path(args.table or Path(args.out).with_suffix(".quality.json"))
    out_table.write_text(json.dumps(table, indent=2) + "\n")
    for row in table["demonstrators"]:
        print(
            f"{row['source']}: return {row['mean_return']:.1f}, {100 * row['share']:.0f}% of the optimal "
            f"{table['optimal_return']:.1f} (target {100 * row['target_share']:.0f}%)"
        )
    print(f"wrote {args.out} and {out_table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
