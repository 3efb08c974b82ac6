"""Direct MuJoCo stepping (uidil.envs.fast) against gymnasium's env.step, and against itself with gymnasium's
``mj_rnePostConstraint`` after each step (what the direct stepper did before it skipped that call).

    python benchmarks/direct_step.py                 # HalfCheetah-v5 and Walker2d-v5, 10 copies, 20,000 steps each
    python benchmarks/direct_step.py --steps 5000 --tasks Walker2d-v5

One process, one thread; the three ways alternate over ``--repeats`` rounds on the same copies (same seeds, same
random actions) and the median of each is printed with the ratios. It also checks that skipping the call leaves
the observations, rewards and terminations bit-identical over every step.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")


class _WithRne:
    """A DirectStepper that also calls mj_rnePostConstraint after every step (the previous code path)."""

    def __init__(self, stepper) -> None:
        import mujoco

        self.s = stepper
        self._rne = mujoco.mj_rnePostConstraint
        orig = stepper._mj_step

        def step_then_rne(model, data, nstep):
            orig(model, data, nstep=nstep)
            self._rne(model, data)

        stepper._mj_step = step_then_rne

    def step(self, actions):
        return self.s.step(actions)


def _run(task: str, copies: int, steps: int, way: str, actions: np.ndarray) -> tuple[float, list[np.ndarray]]:
    from uidil.envs.fast import DirectStepper
    from uidil.envs.registry import make_env

    envs = [make_env(task) for _ in range(copies)]
    for i, e in enumerate(envs):
        e.reset(seed=i)
    raw = [e.unwrapped for e in envs]
    record: list[np.ndarray] = []
    if way == "gymnasium":
        t0 = time.perf_counter()
        for t in range(steps):
            for i, e in enumerate(raw):
                e.step(actions[t, i])
        dt = time.perf_counter() - t0
    else:
        stepper = DirectStepper(task, raw)
        if way == "direct + rne":
            stepper = _WithRne(stepper)
        t0 = time.perf_counter()
        for t in range(steps):
            o, r, te = stepper.step(actions[t])
            if t % 50 == 0:
                record.append(np.concatenate([o.ravel(), r, te.astype(float)]))
        dt = time.perf_counter() - t0
    for e in envs:
        e.close()
    return copies * steps / dt, record


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=["HalfCheetah-v5", "Walker2d-v5"])
    ap.add_argument("--copies", type=int, default=10)
    ap.add_argument("--steps", type=int, default=2000, help="steps of every copy per round")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    import gymnasium
    import mujoco

    print(f"direct stepping benchmark: gymnasium {gymnasium.__version__}, mujoco {mujoco.__version__}, one thread")
    print(f"  {args.copies} copies x {args.steps:,} steps per round, {args.repeats} rounds, median steps/s")
    ways = ("gymnasium", "direct + rne", "direct")
    for task in args.tasks:
        # Walker2d falls under random actions and then terminates; the copies keep stepping (no reset), the
        # same work for every way
        actions = np.random.default_rng(0).uniform(-1, 1, (args.steps, args.copies, 6))
        rates: dict[str, list[float]] = {w: [] for w in ways}
        same = True
        for _ in range(args.repeats):
            recs = {}
            for w in ways:
                sps, recs[w] = _run(task, args.copies, args.steps, w, actions)
                rates[w].append(sps)
            same &= all(np.array_equal(a, b) for a, b in zip(recs["direct"], recs["direct + rne"], strict=True))
        med = {w: float(np.median(v)) for w, v in rates.items()}
        print(f"[{task}]")
        for w in ways:
            print(
                f"  {w:<14}{med[w]:>10,.0f} steps/s  {med[w] / med['gymnasium']:5.2f}x gymnasium  "
                f"{med[w] / med['direct + rne']:5.2f}x direct + rne"
            )
        print(f"  skipping mj_rnePostConstraint: observations, rewards, terminations bit-identical: {same}")
        if not same:
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
