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
#: offline methods: gradient steps per second of one clone (batch 256, 2 x 100 units, one torch thread), from
#: results/label-free on this machine (BC's 10,000 steps and 100 final evaluation episodes in 104 s on HalfCheetah,
#: bc-select's 105,000 in 762 s), 2026-12-18..24
OFFLINE_STEPS_PER_SECOND = 125.0
#: the environment-stepping speed (evaluation steps/s with a policy) the REFERENCE numbers were measured at: a
#: probe of this machine now (:func:`probe_eval_speed`) scales every projection by now / then
PROBE_SECONDS = 1.5


#: gradient steps per second of one clone by architecture (one torch thread, batch 256, 2 x 100 units), measured
#: alone: feed-forward 970, recurrent 27, chunking 780 on HalfCheetah (docs/methods/bc-rnn.md,
#: docs/methods/bc-chunk.md, 2026-12-25); recurrent 26.6 and chunking 666 on Nut Assembly's shapes (46-dim
#: observations, 7-dim actions) on 2026-12-25 with both cores busy
POLICY_STEPS_PER_SECOND = {"mlp": 970.0, "rnn": 27.0, "chunk": 780.0}


def gradient_steps(cfg: TrainConfig) -> int:
    """The cloning gradient steps an offline run takes: its clones times ``bc_steps``, plus the scorer's clones
    for the score-using methods (5 bootstrap clones of ``score_steps``)."""
    from uidil.algorithms.methods import get_method

    method = get_method(cfg.method)
    scoring = 5 * int(cfg.score_steps)
    return method.clone_count(cfg) * int(cfg.bc_steps) + (scoring if method.uses_scores else 0)


def offline_seconds(cfg: TrainConfig) -> float:
    """An offline run's seconds before its final evaluation: every gradient step at the measured rate of a
    feed-forward run's whole training (:data:`OFFLINE_STEPS_PER_SECOND`, its evaluations along the way included),
    and a sequence clone's steps the extra time of their architecture's gradient step on top
    (:data:`POLICY_STEPS_PER_SECOND`: a recurrent step costs 1/27 s where a feed-forward one costs 1/970, not 36
    times the whole feed-forward rate, which counts the evaluations 36 times too)."""
    from uidil.algorithms.methods import get_method

    method = get_method(cfg.method)
    kind = method.clone_policy(cfg)
    extra = 1.0 / POLICY_STEPS_PER_SECOND[kind] - 1.0 / POLICY_STEPS_PER_SECOND["mlp"]
    clone_steps = method.clone_count(cfg) * int(cfg.bc_steps)
    return gradient_steps(cfg) / OFFLINE_STEPS_PER_SECOND + clone_steps * extra


def probe_eval_speed(task: str, env_kwargs: dict | None = None, seconds: float = PROBE_SECONDS) -> float:
    """Evaluation steps/s on this machine now: 5 copies of ``task`` stepped by an untrained 2 x 100 policy's mean
    action for ``seconds`` (the VM's speed varies up to 4x from day to day; projections are scaled by it)."""
    import time

    from uidil.envs.registry import task_spec
    from uidil.envs.vector import SerialVecEnv
    from uidil.nets import GaussianPolicy, NumpyActor

    spec = task_spec(task, env_kwargs)
    actor = NumpyActor(GaussianPolicy(spec.obs_dim, spec.act_dim, (100, 100), 0.0, True, False))
    venv = SerialVecEnv(task, 5, env_kwargs)
    try:
        obs, steps, t0 = venv.reset(0), 0, time.perf_counter()
        while (elapsed := time.perf_counter() - t0) < seconds:
            obs = venv.step(actor.mean_action(obs)).obs
            steps += venv.num_envs
    finally:
        venv.close()
    return steps / elapsed


def throughput(task: str, measured: dict[str, tuple[float, float]] | None = None) -> tuple[float, float, str]:
    """(training steps/s, evaluation steps/s, where the numbers come from)."""
    if measured and task in measured:
        return (*measured[task], "finished runs")
    if task in REFERENCE:
        return (*REFERENCE[task], "benchmarks/table2_cost.py")
    if task in MEASURED_ELSEWHERE:
        return MEASURED_ELSEWHERE[task]
    return (*UNKNOWN_TASK, "a guess: no measurement for this task")


def run_seconds(cfg: TrainConfig, measured: dict[str, tuple[float, float]] | None = None, speed: float = 1.0) -> float:
    """Projected wall seconds of one run: training plus evaluation episodes of full length (an offline run: its
    clones' gradient steps and its final evaluation), divided by ``speed`` (this machine now against the
    reference's day: :func:`probe_eval_speed` / the reference's evaluation speed)."""
    from uidil.algorithms.methods import get_method
    from uidil.envs.registry import task_spec

    train_sps, eval_sps, _ = throughput(cfg.task, measured)
    horizon = task_spec(cfg.task, cfg.env_kwargs).max_episode_steps
    if get_method(cfg.method).offline:
        final = cfg.final_window * cfg.eval_episodes * horizon / eval_sps
        return (offline_seconds(cfg) + final) / speed
    return (cfg.steps / train_sps + evaluations(cfg) * cfg.eval_episodes * horizon / eval_sps) / speed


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
