"""What a run costs on this machine: projected from training and evaluation throughput.

``REFERENCE`` holds throughputs measured on the project's 2-core machine by
``python benchmarks/table2_cost.py`` (the numbers and the date are in that script's output, copied
here); finished runs of a sweep folder give better numbers for that machine, and
``measured_throughput`` reads them.
"""

from __future__ import annotations

from pathlib import Path

from uidil.config import TrainConfig, evaluations

#: task -> (training steps/s, evaluation steps/s), measured by ``python benchmarks/table2_cost.py --repeats 2``
#: on this project's 2-core machine on 2026-12-13 (22:52-23:01 UTC, load average about 1.8 from other
#: work; code of the commit that added direct MuJoCo stepping): training is the mean over gail,
#: uid-gail, wail and uid-wail (HalfCheetah 13,215 / 13,235 / 11,479 / 12,194; Walker2d 8,768 / 8,324 /
#: 9,382 / 8,883), evaluation with full 1,000-step episodes (Walker2d without early termination).
REFERENCE: dict[str, tuple[float, float]] = {
    "HalfCheetah-v5": (12_531.0, 32_875.0),
    "Walker2d-v5": (8_839.0, 12_382.0),
}
#: tasks measured otherwise: robosuite/NutAssemblyRound by a 20,000-step ``uid train --method uid-gail``
#: (784 training steps/s, evaluation 20,000 steps in 16.2 s; docs/tasks/nutassembly.md), 2026-12-14
MEASURED_ELSEWHERE: dict[str, tuple[float, float, str]] = {
    "robosuite/NutAssemblyRound": (784.0, 1_235.0, "docs/tasks/nutassembly.md"),
}
#: when a task is not in the table: HalfCheetah-v5's numbers scaled by this (a guess, said so in the output)
UNKNOWN_TASK = (10_000.0, 25_000.0)
#: offline methods (BC, BCND): gradient steps per second and evaluation episodes (rough; small next to RL runs)
OFFLINE_STEPS_PER_SECOND = 500.0


def throughput(task: str, measured: dict[str, tuple[float, float]] | None = None) -> tuple[float, float, str]:
    """(training steps/s, evaluation steps/s, where the numbers come from)."""
    if measured and task in measured:
        return (*measured[task], "finished runs")
    if task in REFERENCE:
        return (*REFERENCE[task], "benchmarks/table2_cost.py")
    if task in MEASURED_ELSEWHERE:
        return MEASURED_ELSEWHERE[task]
    return (*UNKNOWN_TASK, "a guess: no measurement for this task")


def run_seconds(cfg: TrainConfig, measured: dict[str, tuple[float, float]] | None = None) -> float:
    """Projected wall seconds of one run: training plus evaluation episodes of full length."""
    from uidil.algorithms.methods import get_method
    from uidil.envs.registry import task_spec

    if get_method(cfg.method).family == "offline":
        return cfg.bc_steps / OFFLINE_STEPS_PER_SECOND
    train_sps, eval_sps, _ = throughput(cfg.task, measured)
    horizon = task_spec(cfg.task, cfg.env_kwargs).max_episode_steps
    return cfg.steps / train_sps + evaluations(cfg) * cfg.eval_episodes * horizon / eval_sps


def measured_throughput(root: str | Path) -> dict[str, tuple[float, float]]:
    """Training steps/s per task from the finished runs under ``root`` (evaluation from the reference)."""
    import json

    by: dict[str, list[float]] = {}
    for s in Path(root).rglob("summary.json"):
        try:
            d = json.loads(s.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if d.get("steps_per_second") and d.get("task"):
            by.setdefault(d["task"], []).append(float(d["steps_per_second"]))
    out = {}
    for task, v in by.items():
        eval_sps = throughput(task)[1]
        out[task] = (sorted(v)[len(v) // 2], eval_sps)
    return out
