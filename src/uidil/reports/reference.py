"""Reference returns for normalisation: the uniform random policy's return per task (the 0 of a
normalised return; the 1 is the best demonstrator of the run's training set).

Measured on this project's machine (gymnasium 1.4.0, mujoco 3.9.0) with::

    python benchmarks/random_returns.py          # 10 episodes per task, seed 0

Actions uniform in each task's action box; an episode ends at its time limit (1,000 steps) or when
the task terminates it (Hopper and Walker2d fall after about 30 steps, Ant after about 160), as in
uidil's evaluation. ``Ant-v4`` is built as uidil builds it (with contact forces). Printed output:

    HalfCheetah-v5   mean    -246.0 std     57.6 min    -340.1 max    -125.4 mean_length  1000.0
    Walker2d-v5      mean       5.7 std      9.8 min      -2.8 max      24.7 mean_length    27.7
    Hopper-v5        mean      31.1 std     29.4 min       9.9 max     109.2 mean_length    31.7
    Ant-v5           mean     -48.0 std     92.9 min    -315.8 max      21.9 mean_length   159.3
    HalfCheetah-v4   mean    -246.0 std     57.6 min    -340.1 max    -125.4 mean_length  1000.0
    Walker2d-v4      mean       5.8 std     12.0 min      -7.8 max      37.1 mean_length    28.1
    Hopper-v4        mean      32.1 std     29.4 min      10.9 max     110.2 mean_length    31.7
    Ant-v4           mean     -47.1 std     93.2 min    -315.8 max      22.9 mean_length   159.3
"""

from __future__ import annotations

RANDOM_RETURNS_COMMAND = "python benchmarks/random_returns.py --episodes 10 --seed 0"

#: task -> mean return of the uniform random policy over 10 episodes (see the module docstring).
RANDOM_RETURNS: dict[str, float] = {
    "HalfCheetah-v5": -246.0,
    "Walker2d-v5": 5.7,
    "Hopper-v5": 31.1,
    "Ant-v5": -48.0,
    "HalfCheetah-v4": -246.0,
    "Walker2d-v4": 5.8,
    "Hopper-v4": 32.1,
    "Ant-v4": -47.1,
}


def random_return(task: str) -> float | None:
    """The random policy's return on ``task``, or None when it was not measured."""
    return RANDOM_RETURNS.get(task)
