"""Re-evaluation of a saved run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from uidil.config import TrainConfig
from uidil.envs.registry import task_spec
from uidil.envs.vector import SerialVecEnv, run_episodes
from uidil.errors import UidError
from uidil.nets import GaussianPolicy, NumpyActor
from uidil.runs import RunDir


def load_policy(run_dir: str | Path):
    """(config, actor) of a run: a :class:`NumpyActor` of its policy, or BCND's ensemble."""
    run = RunDir(run_dir)
    cfg = TrainConfig.from_dict(run.read_config())
    if not run.checkpoint_path.exists():
        raise UidError(f"{run.path} has no checkpoint yet (checkpoints/latest.pt)")
    try:
        state = torch.load(run.checkpoint_path, weights_only=False)
    except Exception as exc:
        raise UidError(f"cannot read checkpoint {run.checkpoint_path}: {exc}") from exc
    spec = task_spec(cfg.task, cfg.env_kwargs)

    def build(sd) -> GaussianPolicy:
        policy = GaussianPolicy(spec.obs_dim, spec.act_dim, cfg.hidden, cfg.log_std_init, cfg.obs_norm,
                                cfg.policy_mean == "tanh")
        policy.load_state_dict(sd)
        return policy

    if "ensemble" in state:
        from uidil.algorithms.bc import EnsemblePolicy

        return cfg, EnsemblePolicy([build(sd) for sd in state["ensemble"]])
    return cfg, NumpyActor(build(state["policy"]))


def evaluate_run(run_dir: str | Path, episodes: int = 10, seed: int = 12345) -> np.ndarray:
    """Returns of ``episodes`` episodes of the saved policy's mean action."""
    if episodes <= 0:
        raise UidError(f"episodes must be positive, got {episodes}")
    if seed < 0:
        raise UidError(f"seed must be a non-negative integer, got {seed}")
    cfg, actor = load_policy(run_dir)
    venv = SerialVecEnv(cfg.task, episodes, cfg.env_kwargs)
    try:
        returns, _ = run_episodes(venv, actor, seed)
    finally:
        venv.close()
    return returns
