"""Re-evaluation of a saved run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uidil.api import Policy
from uidil.api import load_policy as _load
from uidil.config import TrainConfig
from uidil.envs.vector import SerialVecEnv, run_episodes
from uidil.errors import UidError
from uidil.runs import RunDir


def load_policy(run_dir: str | Path, checkpoint: str = "latest") -> tuple[TrainConfig, Policy]:
    """(config, policy) of a run folder; ``checkpoint`` is ``latest`` or ``best``."""
    policy = _load(run_dir, checkpoint)
    return TrainConfig.from_dict(RunDir(run_dir).read_config()), policy


def evaluate_run(run_dir: str | Path, episodes: int = 10, seed: int = 12345, checkpoint: str = "latest"
                 ) -> np.ndarray:
    """Returns of ``episodes`` episodes of the saved policy's mean action."""
    if episodes <= 0:
        raise UidError(f"episodes must be positive, got {episodes}")
    if seed < 0:
        raise UidError(f"seed must be a non-negative integer, got {seed}")
    cfg, policy = load_policy(run_dir, checkpoint)
    venv = SerialVecEnv(cfg.task, episodes, cfg.env_kwargs)
    try:
        returns, _ = run_episodes(venv, policy, seed)
    finally:
        venv.close()
    return returns
