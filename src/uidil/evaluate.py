"""Re-evaluation of a saved run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uidil.api import Policy
from uidil.api import load_policy as _load
from uidil.config import TrainConfig
from uidil.envs.vector import run_episodes_in_rounds
from uidil.errors import UidError
from uidil.runs import RunDir


def load_policy(run_dir: str | Path, checkpoint: str = "latest", seed: int | None = None) -> tuple[TrainConfig, Policy]:
    """(config, policy) of a run folder; ``checkpoint`` is ``latest`` or ``best``; ``seed`` seeds the
    policy's sampled actions."""
    policy = _load(run_dir, checkpoint, seed=seed)
    return TrainConfig.from_dict(RunDir(run_dir).read_config()), policy


def _check(episodes: int, seed: int) -> None:
    if episodes <= 0:
        raise UidError(f"episodes must be positive, got {episodes}")
    if seed < 0:
        raise UidError(f"seed must be a non-negative integer, got {seed}")


class _Sampler:
    """An actor whose "mean action" is a sample of the policy (clipped to the action space), so that
    :func:`run_episodes` plays the policy as it acted during training."""

    def __init__(self, policy: Policy) -> None:
        self.policy = policy

    def start_episodes(self) -> None:
        self.policy.start_episodes()

    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        return self.policy.predict(obs, deterministic=False)[0]


def evaluate_policy(policy: Policy, episodes: int = 10, seed: int = 12345, stochastic: bool = False) -> np.ndarray:
    """Returns of ``episodes`` episodes of ``policy`` on its task (episode ``i`` reset with ``seed + i``): its
    mean action, or actions sampled from it with ``stochastic`` (the policy's own generator draws them)."""
    _check(episodes, seed)
    actor = _Sampler(policy) if stochastic else policy
    returns, _ = run_episodes_in_rounds(policy.task, episodes, policy.env_kwargs, actor, seed)
    return returns


def evaluate_run(
    run_dir: str | Path, episodes: int = 10, seed: int = 12345, checkpoint: str = "latest", stochastic: bool = False
) -> np.ndarray:
    """Returns of ``episodes`` episodes of the saved policy's mean action (the paper's evaluation), or of
    actions sampled from it with ``stochastic`` (how it acted while training; the action noise is
    seeded by ``seed`` too)."""
    _check(episodes, seed)
    _, policy = load_policy(run_dir, checkpoint, seed)
    return evaluate_policy(policy, episodes, seed, stochastic)
