"""The offline trainer: methods that learn from the demonstrations alone, without interacting (BC, BCND).

They write the same run folder as the online loop (:mod:`uidil.algorithms.online`): ``step`` in
their metrics counts gradient steps (they take no environment steps), and evaluation uses the same
protocol (``eval_episodes`` episodes with the mean action), about ten times over the budget.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from uidil.algorithms.bc import EnsemblePolicy, fit_bc, fit_bcnd
from uidil.algorithms.progress import ProgressReporter
from uidil.config import TrainConfig
from uidil.data import Demonstrations
from uidil.envs.registry import task_spec
from uidil.envs.vector import SerialVecEnv, run_episodes
from uidil.nets import GaussianPolicy, NumpyActor
from uidil.runs import MetricsLog, RunDir, atomic_torch_save

BCND_ROUNDS = 5
BCND_ENSEMBLE = 5


def train_offline(cfg: TrainConfig, demos: Demonstrations, run: RunDir, reporter: ProgressReporter
                  ) -> dict[str, Any]:
    """Fit BC or BCND on ``demos`` (already without labels) into ``run`` and evaluate; returns the
    summary fields of the training itself."""
    spec = task_spec(cfg.task, cfg.env_kwargs)
    torch.manual_seed(cfg.seed)
    obs = demos.observations
    # the simulator receives clipped actions; the likelihood is fitted to those
    act = np.clip(demos.actions, spec.action_low, spec.action_high).astype(np.float32)
    venv = SerialVecEnv(cfg.task, cfg.eval_episodes, cfg.env_kwargs)
    log = MetricsLog(run)
    returns: list[float] = []
    started = time.perf_counter()
    eval_seconds = 0.0

    def evaluate(step: int, actor, metrics: dict[str, Any], state: dict[str, Any]) -> None:
        nonlocal eval_seconds
        t0 = time.perf_counter()
        rets, lengths = run_episodes(venv, actor, cfg.seed + 10_000 + len(returns) * cfg.eval_episodes)
        eval_seconds += time.perf_counter() - t0
        run.save_best(state, step, float(rets.mean()), returns)
        returns.append(float(rets.mean()))
        log.append({"step": step, "eval/return_mean": float(rets.mean()), "eval/return_std": float(rets.std()),
                    "eval/length_mean": float(lengths.mean()),
                    **{k: float(v) for k, v in metrics.items() if isinstance(v, (int, float))},
                    "time": time.perf_counter() - started})
        run.write_progress(step, cfg.bc_steps, returns[-1])
        reporter.update(step, returns[-1])

    def make_policy() -> GaussianPolicy:
        return GaussianPolicy(spec.obs_dim, spec.act_dim, cfg.hidden, cfg.log_std_init, cfg.obs_norm,
                              cfg.policy_mean == "tanh")

    every = max(1, cfg.bc_steps // 10)
    finished = False
    try:
        reporter.start(0)
        if cfg.method == "bc":
            policy = make_policy()
            fit_bc(policy, obs, act, steps=cfg.bc_steps, seed=cfg.seed, eval_every=every,
                   callback=lambda step, m: evaluate(step, NumpyActor(policy), m, {"policy": policy.state_dict()}))
            state = {"policy": policy.state_dict()}
        else:
            per_round = max(1, cfg.bc_steps // BCND_ROUNDS)
            members, _ = fit_bcnd(make_policy, obs, act, ensemble=BCND_ENSEMBLE, iterations=BCND_ROUNDS,
                                  steps_per_iteration=per_round, seed=cfg.seed,
                                  callback=lambda r, ms, m: evaluate(r * per_round, EnsemblePolicy(ms), m, {
                                      "policy": ms[0].state_dict(), "ensemble": [x.state_dict() for x in ms]}))
            policy = members[0]
            state = {"policy": policy.state_dict(), "ensemble": [m.state_dict() for m in members]}
        atomic_torch_save({**state, "config": cfg.__dict__}, run.checkpoint_path)
        finished = True
    finally:
        reporter.stop(cfg.bc_steps if finished else 0, returns[-1] if returns else None, finished=finished)
        venv.close()
        log.close()
    return {"steps": cfg.bc_steps, "env_steps": 0, "eval_returns": returns, "steps_per_second": None,
            "train_seconds": time.perf_counter() - started - eval_seconds, "eval_seconds": eval_seconds,
            "wall_seconds": time.perf_counter() - started}
