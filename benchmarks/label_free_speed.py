"""Training speed of the label-free online methods against GAIL, in the same process.

Each method trains ``--steps`` environment steps on HalfCheetah-v5 from the UID authors' D2 HalfCheetah
files (imported into a temporary file), at the defaults but with evaluation effectively off, one torch
thread, the environments in the run's own process (``--num-workers 0``), and the runs one after the other in
this process; reported: each run's environment steps per CPU second of its training iterations
(``train_cpu_seconds`` of its summary: the whole cost of training, which other work on the machine does not
change, unlike wall time) and per wall second, the scoring time before training (in the whole call's wall
time), and each arm's ratio to GAIL's (of the medians over ``--repeats`` rounds).

Target (issue 24): every new online method trains at >= 80% of GAIL's steps/s.

    python benchmarks/label_free_speed.py                      # 100,000 steps each
    python benchmarks/label_free_speed.py --steps 20000        # a quick check
    python benchmarks/label_free_speed.py --steps 50000 --repeats 3 --arms uid-ref,ril-co   # busy machine

uid-ref runs with --alpha auto (as in experiments/label-free.toml); its reference (BC and the noisy rollouts)
is built before training, like the filter methods' scores. The last line is
``medians over K round(s): gail N steps/s; gail-filter M (ratio R); ...; --alpha auto against uid-gail: ratio R``. Numbers depend on
the machine and on whatever else it runs: compare runs made in one call on an idle machine.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

#: (label, method, extra settings): UID-GAIL with --alpha auto against UID-GAIL at a fixed alpha
ARMS = (
    ("gail", "gail", {}),
    ("gail-filter", "gail-filter", {}),
    ("gail-weight", "gail-weight", {}),
    ("uid-gail", "uid-gail", {}),
    ("uid-gail --alpha auto", "uid-gail", {"alpha_estimate": "bbe"}),
    ("uid-ref", "uid-ref", {"alpha_estimate": "bbe"}),
    ("ril-co", "ril-co", {}),
)
METHODS = tuple(a[0] for a in ARMS)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="rounds over the arms, one arm after another in each; each arm's median is reported "
        "(on a busy machine the load then falls on every arm alike)",
    )
    ap.add_argument(
        "--arms",
        default=",".join(METHODS),
        help=f"comma-separated labels of the arms to run (gail always runs); default: all of {METHODS}",
    )
    ap.add_argument(
        "--num-workers",
        type=int,
        default=0,
        help="environment worker processes per run; 0 (default): the environments in the run's own "
        "process, so that its CPU time is the whole cost of training and the ratios hold on a busy "
        "machine (the ratios are then of steps per CPU second); > 0: of steps per wall second",
    )
    ap.add_argument(
        "--data",
        default=os.environ.get("UIDIL_SHARED_DATA", str(Path(__file__).resolve().parents[2] / "shared" / "data")),
    )
    args = ap.parse_args(argv)
    wanted = {a.strip() for a in args.arms.split(",") if a.strip()} | {"gail"}
    unknown = wanted - set(METHODS)
    if unknown:
        print(f"unknown arm(s) {sorted(unknown)}; known: {', '.join(METHODS)}", file=sys.stderr)
        return 2
    arms = [a for a in ARMS if a[0] in wanted]
    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig
    from uidil.data import import_uid_h5, save

    files = sorted(Path(args.data).glob("uid-official/TRAJ_h5_D2/HalfCheetah-v2/*.h5"))
    if not files:
        print(f"no UID authors' D2 HalfCheetah files under {args.data} (set --data)", file=sys.stderr)
        return 2
    runs: dict[str, list[float]] = {label: [] for label, _, _ in arms}
    with tempfile.TemporaryDirectory() as tmp:
        demos = Path(tmp) / "d2.h5"
        save(import_uid_h5([str(f) for f in files], task="HalfCheetah-v5"), demos)
        for rep in range(args.repeats):
            for label, method, extra in arms:
                out = Path(tmp) / f"{label.split()[0]}-{len(runs[label])}-{rep}-{len(extra)}"
                cfg = TrainConfig(
                    method=method,
                    demos=str(demos),
                    steps=args.steps,
                    out=str(out),
                    eval_every=10 * args.steps,
                    torch_threads=1,
                    num_workers=args.num_workers,
                    **extra,
                )
                t0 = time.perf_counter()
                s = train_run(cfg, progress=False)
                wall = time.perf_counter() - t0
                cpu = s["steps"] / max(float(s["train_cpu_seconds"]), 1e-9)
                runs[label].append(cpu if args.num_workers == 0 else float(s["steps_per_second"]))
                print(
                    f"round {rep + 1}, {label}: {float(s['steps_per_second']):,.0f} steps/s of wall time, {cpu:,.0f} "
                    f"per CPU second of training, over {s['steps']:,} steps; the whole call {wall:.1f} s (with the "
                    f"one-time scoring or reference before training)",
                    flush=True,
                )
    speed = {label: statistics.median(v) for label, v in runs.items()}
    unit = "steps per CPU second" if args.num_workers == 0 else "steps/s of wall time"
    base = speed["gail"]
    line = f"gail {base:,.0f} {unit}; " + "; ".join(
        f"{m} {speed[m]:,.0f} (ratio {speed[m] / base:.2f})" for m in speed if m != "gail"
    )
    if "uid-gail" in speed and "uid-gail --alpha auto" in speed:
        line += f"; --alpha auto against uid-gail: ratio {speed['uid-gail --alpha auto'] / speed['uid-gail']:.2f}"
    print(f"medians over {args.repeats} round(s): " + line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
