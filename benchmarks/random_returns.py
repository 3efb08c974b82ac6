"""Return of the uniform random policy on the MuJoCo tasks, the 0 of the normalised return.

Actions are drawn uniformly from each task's action box; every episode runs to its time limit
(1,000 steps) or to termination, whichever comes first (Hopper and Walker2d fall early; Ant-v4 with
contact forces and Ant-v5 can terminate when the torso leaves the healthy range). Each task is built
through uidil's registry (``Ant-v4`` with contact forces, as uidil trains it).

Run::

    python benchmarks/random_returns.py                 # 10 episodes per task, seed 0
    python benchmarks/random_returns.py --episodes 10 --seed 0 --task Hopper-v5

It prints one line per task (``TASK mean std min max mean_length``) and then a Python dict to paste
into ``src/uidil/reports/reference.py``.
"""

from __future__ import annotations

import argparse

import numpy as np

from uidil.envs.registry import make_env

TASKS = ["HalfCheetah-v5", "Walker2d-v5", "Hopper-v5", "Ant-v5", "HalfCheetah-v4", "Walker2d-v4", "Hopper-v4", "Ant-v4"]


def random_returns(
    task: str, episodes: int = 10, seed: int = 0, max_steps: int = 1000
) -> tuple[np.ndarray, np.ndarray]:
    """Returns and lengths of ``episodes`` episodes of uniform random actions."""
    env = make_env(task)
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    returns, lengths = [], []
    for ep in range(episodes):
        env.reset(seed=seed * 1000 + ep)
        total, n = 0.0, 0
        for _ in range(max_steps):
            _, r, terminated, truncated, _ = env.step(rng.uniform(low, high).astype(env.action_space.dtype))
            total += float(r)
            n += 1
            if terminated or truncated:
                break
        returns.append(total)
        lengths.append(n)
    env.close()
    return np.array(returns), np.array(lengths)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--task", action="append", help="task (repeatable); default: the eight MuJoCo tasks")
    args = p.parse_args()
    table = {}
    for task in args.task or TASKS:
        r, n = random_returns(task, args.episodes, args.seed)
        table[task] = round(float(r.mean()), 1)
        print(
            f"{task:16s} mean {r.mean():9.1f} std {r.std():8.1f} min {r.min():9.1f} max {r.max():9.1f} "
            f"mean_length {n.mean():7.1f}",
            flush=True,
        )
    print("RANDOM_RETURNS = {" + ", ".join(f'"{k}": {v}' for k, v in table.items()) + "}")


if __name__ == "__main__":
    main()
