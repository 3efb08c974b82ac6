"""How the label-free pipeline scales with the data: `uid demos score` and `bc-select` at 10k, 100k and 1M
transitions, against plain BC on the same data, each in its own process (wall time and peak memory of that
process).

The sets are the shipped HalfCheetah-v5 D2 set (13,000 transitions: ten optimal episodes, one of each of three noisy
demonstrators) repeated episode by episode up to N transitions, each copy's observations and actions jittered by
1% of their std (so that no two copies are equal and the nearest-neighbour search of bc-select's criterion sees N
distinct states). BC and bc-select run at their defaults (10,000 gradient steps per clone: the training cost does
not grow with N, the scoring, the holdout split and the selection's nearest-neighbour search over the best-scoring
quarter do), one torch thread, the final evaluation included.

Target (issue 39): 1M transitions scored and selected in under 15 minutes on this 2-core machine with under 8 GB,
time growing no worse than linearly in the data.

    python benchmarks/label_free_scale.py                           # 10k, 100k, 1M
    python benchmarks/label_free_scale.py --sizes 10000,100000 --fast   # a quick check (the fast preset)

Last line: ``1M: score S s, bc-select T s (R x BC's B s), peak M MB; time exponent E`` (E: the slope of log time
against log N between the first and the last size; 1.0 is linear).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def make_set(n: int, path: Path, seed: int = 0) -> None:
    """The shipped D2 set repeated (whole episodes, jittered) up to ``n`` transitions, written to ``path``."""
    import numpy as np

    from uidil.data import Demonstrations, load, save

    base = load("halfcheetah-v5-d2")
    rng = np.random.default_rng(seed)
    o_sd, a_sd = base.observations.std(0), base.actions.std(0)
    parts, total = [], 0
    while total < n:
        k = min(base.n, n - total)
        part = base.select(np.arange(k)) if k < base.n else base
        jitter = {
            "observations": part.observations + 0.01 * o_sd * rng.standard_normal(part.observations.shape),
            "actions": part.actions + 0.01 * a_sd * rng.standard_normal(part.actions.shape),
        }
        import dataclasses

        parts.append(dataclasses.replace(part, **{k2: v.astype(np.float32) for k2, v in jitter.items()}))
        total += k
    save(Demonstrations.concatenate(parts), path, overwrite=True)


def child(args: argparse.Namespace) -> None:
    """One measured job in this process: ``score`` or a training run; prints its wall seconds as JSON."""
    import torch

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    if args.job == "score":
        from uidil.algorithms.scoring import score
        from uidil.data import load
        from uidil.envs.registry import task_spec

        demos = load(args.file)
        spec = task_spec(demos.task)
        score(demos, "bc-likelihood", spec.action_low, spec.action_high)
    else:
        import uidil
        from uidil.config import TrainConfig

        cfg = TrainConfig.from_preset("fast", method=args.job) if args.fast else TrainConfig(method=args.job)
        import dataclasses

        cfg = dataclasses.replace(cfg, demos=args.file, out=args.out, torch_threads=1, mixing="all")
        uidil.train(cfg, overwrite=True)
    print(json.dumps({"seconds": time.perf_counter() - t0}))


def measure(job: str, file: Path, out: Path, fast: bool) -> tuple[float, float]:
    """(wall seconds, peak resident MB) of ``job`` in a child process."""
    cmd = [sys.executable, __file__, "--child", job, "--file", str(file), "--out", str(out)] + (
        ["--fast"] if fast else []
    )
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(p.pid, 0)
    stdout, stderr = p.stdout.read(), p.stderr.read()  # type: ignore[union-attr]
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise SystemExit(f"{job} on {file} failed:\n{stderr[-2000:]}")
    seconds = json.loads(stdout.strip().splitlines()[-1])["seconds"]
    return seconds, usage.ru_maxrss / 1024  # ru_maxrss is in KiB on Linux


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="10000,100000,1000000", help="transitions per set, comma-separated")
    ap.add_argument("--fast", action="store_true", help="the fast preset (a quick check of the script)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--file", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        args.job = args.child
        child(args)
        return 0
    sizes = [int(s) for s in args.sizes.split(",")]
    rows = []
    with tempfile.TemporaryDirectory(prefix="uidil-scale-") as tmp:
        for n in sizes:
            file = Path(tmp) / f"set-{n}.h5"
            make_set(n, file)
            s_score, m_score = measure("score", file, Path(tmp) / "unused", args.fast)
            s_bc, m_bc = measure("bc", file, Path(tmp) / f"bc-{n}", args.fast)
            s_sel, m_sel = measure("bc-select", file, Path(tmp) / f"sel-{n}", args.fast)
            rows.append((n, s_score, s_sel, s_bc, max(m_score, m_sel)))
            print(
                f"{n:>9,} transitions: score {s_score:7.1f} s ({m_score:,.0f} MB), bc-select {s_sel:7.1f} s "
                f"({m_sel:,.0f} MB; {s_sel / s_bc:.2f} x BC's {s_bc:.1f} s, {m_bc:,.0f} MB)",
                flush=True,
            )
    (n0, a0, b0, _, _), (n1, a1, b1, c1, m1) = rows[0], rows[-1]
    exponent = math.log((a1 + b1) / (a0 + b0)) / math.log(n1 / n0) if n1 > n0 else float("nan")
    print(
        f"{n1:,}: score {a1:.0f} s, bc-select {b1:.0f} s ({b1 / c1:.2f} x BC's {c1:.0f} s), peak {m1:,.0f} MB; "
        f"time exponent {exponent:.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
