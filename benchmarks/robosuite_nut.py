"""Speed of the Nut Assembly task: this adapter's control loop against robosuite's own ``env.step``.

Needs the robosuite extra (``pip install -e ".[robosuite]"``). Two measurements, each made for
both loops in this process, alternating, so that whatever else the machine runs weighs on both:

A. One environment, random actions in [-1, 1]: best of ``--repeats`` x ``--steps`` steps
   (``NutAssemblyRoundEnv(fast=True)``, the default, against ``fast=False``, robosuite's
   ``env.step``). Both leave MuJoCo's state bit for bit alike (tests/test_robosuite_nut.py).
B. With ``--train N``: ``uid train --method uid-gail`` for N steps from the ten RoboTurk files
   (20 environments in 2 worker processes, one torch thread), ``steps_per_second`` from each run's
   summary, with ``--env-kwarg fast=false`` for the reference.

    python benchmarks/robosuite_nut.py                 # A only (about a minute)
    python benchmarks/robosuite_nut.py --train 20000   # and B (a few minutes)

The last line is always ``fast N steps/s, robosuite M steps/s, ratio R`` (of A).
"""

from __future__ import annotations

import argparse
import glob
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
FILES = REPO_ROOT.parent / "shared" / "data" / "roboturk-nutassembly-round" / "*.h5"


def env_rate(env, steps: int, rng: np.random.Generator) -> float:
    env.reset(seed=int(rng.integers(1 << 30)))
    actions = rng.uniform(-1.0, 1.0, (steps, 7))
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    return steps / (time.perf_counter() - t0)


def train_rate(tmp: Path, demos: Path, steps: int, fast: bool) -> float:
    out = tmp / f"run-{'fast' if fast else 'robosuite'}"
    cmd = [
        sys.executable,
        "-m",
        "uidil.cli",
        "train",
        "--method",
        "uid-gail",
        "--task",
        "robosuite/NutAssemblyRound",
        "--demos",
        str(demos),
        "--steps",
        str(steps),
        "--torch-threads",
        "1",
        "--eval-every",
        str(10 * steps),
        "--out",
        str(out),
        "--quiet",
    ]
    if not fast:
        cmd += ["--env-kwarg", "fast=false"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return float(json.loads((out / "summary.json").read_text())["steps_per_second"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=2000, help="steps per timed block of A")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--train", type=int, default=0, help="also B: training steps per run (0: skip)")
    args = ap.parse_args()

    from uidil.envs.robosuite_nut import NutAssemblyRoundEnv

    envs = {True: NutAssemblyRoundEnv(fast=True), False: NutAssemblyRoundEnv(fast=False)}
    rng = np.random.default_rng(0)
    best = {True: 0.0, False: 0.0}
    for _ in range(args.repeats):
        for fast, env in envs.items():
            best[fast] = max(best[fast], env_rate(env, args.steps, rng))
    for env in envs.values():
        env.close()
    if args.train:
        files = sorted(glob.glob(str(FILES)))
        if len(files) != 10:
            sys.exit(f"B needs the ten RoboTurk files in {FILES.parent}")
        with tempfile.TemporaryDirectory() as tmp:
            demos = Path(tmp) / "roboturk.h5"
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "uidil.cli",
                    "demos",
                    "import",
                    *files,
                    "--format",
                    "uid-h5",
                    "--task",
                    "robosuite/NutAssemblyRound",
                    "--out",
                    str(demos),
                ],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            rates = {fast: train_rate(Path(tmp), demos, args.train, fast) for fast in (True, False)}
        print(
            f"B: uid train (uid-gail, {args.train:,} steps): fast {rates[True]:.0f} steps/s, "
            f"robosuite {rates[False]:.0f} steps/s, ratio {rates[True] / rates[False]:.2f}"
        )
    print(f"fast {best[True]:.0f} steps/s, robosuite {best[False]:.0f} steps/s, ratio {best[True] / best[False]:.2f}")


if __name__ == "__main__":
    main()
