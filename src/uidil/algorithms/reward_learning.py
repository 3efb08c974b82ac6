"""Methods that learn a reward first and then run RL on it (T-REX, D-REX).

``prepare_*`` returns a reward function ``(obs [B, d], act [B, a]) -> r [B]`` and metrics; the one
training loop then optimises it with the generator learner, without a discriminator.
"""

from __future__ import annotations

import numpy as np
import torch

from uidil.algorithms.method_types import SETUP_ENV_STEPS
from uidil.algorithms.pairs import clip_actions
from uidil.algorithms.rex import (
    RewardNet,
    drex_rollouts,
    learned_reward_fn,
    sample_snippet_pairs,
    train_reward,
    trex_trajectories,
)
from uidil.data import Demonstrations


def _fit(cfg, trajectories, ranks) -> tuple:
    rng = np.random.default_rng(cfg.seed)
    obs_i, obs_j, prefer_j = sample_snippet_pairs(trajectories, ranks, cfg.rex_pairs, cfg.rex_snippet, rng)
    net = RewardNet.for_trajectories(trajectories)
    torch.manual_seed(cfg.seed)
    metrics = train_reward(net, obs_i, obs_j, prefer_j, iterations=cfg.rex_iterations, seed=cfg.seed)
    out = {f"rex/{k}": float(v) for k, v in metrics.items() if isinstance(v, (int, float))}
    return learned_reward_fn(net), out


def prepare_trex(cfg, labelled: Demonstrations, demos: Demonstrations):
    """T-REX: rank the demonstrations by their demonstrator's mean return (reads the hidden labels)."""
    trajectories, ranks = trex_trajectories(labelled)
    return _fit(cfg, trajectories, ranks)


def prepare_drex(cfg, labelled: Demonstrations | None, demos: Demonstrations):
    """D-REX: behavioural cloning on the unlabeled demonstrations, rollouts of the BC policy with
    epsilon-greedy noise, ranked by noise level; no labels are read."""
    from uidil.nets import NumpyActor

    policy, bc_metrics = bc_policy(cfg, demos)
    rollouts = drex_rollouts(
        NumpyActor(policy), cfg.task, episodes_per_level=cfg.drex_episodes, env_kwargs=cfg.env_kwargs, seed=cfg.seed
    )
    reward, metrics = _fit(cfg, rollouts.trajectories, rollouts.ranks)
    metrics.update({f"drex/{k}": float(v) for k, v in bc_metrics.items()})
    for eps in sorted(set(rollouts.noise)):
        rets = [r for e, r in zip(rollouts.noise, rollouts.returns) if e == eps]
        metrics[f"drex/return_eps{eps:g}"] = float(np.mean(rets))
    metrics[SETUP_ENV_STEPS] = float(sum(rollouts.lengths))
    return reward, metrics


def bc_policy(cfg, demos: Demonstrations):
    """The policy D-REX (and uid-ref's reference) clones from the unlabeled demonstrations: ``cfg``'s
    network, ``bc_steps`` steps of behavioural cloning on the actions clipped to the task's bounds.
    Returns (policy, the cloning's metrics)."""
    from uidil.algorithms.bc import fit_bc
    from uidil.envs.registry import task_spec
    from uidil.nets import GaussianPolicy

    spec = task_spec(cfg.task, cfg.env_kwargs)
    torch.manual_seed(cfg.seed)
    policy = GaussianPolicy(
        spec.obs_dim, spec.act_dim, cfg.hidden, cfg.log_std_init, cfg.obs_norm, cfg.policy_mean == "tanh"
    )
    act = clip_actions(demos.actions, spec.action_low, spec.action_high)
    return policy, fit_bc(policy, demos.observations, act, steps=cfg.bc_steps, seed=cfg.seed)
