"""Rollout storage and generalised advantage estimation, shared by every generator learner."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class Rollout:
    """T steps of N environments. Shapes: ``obs``/``next_obs`` ``[T, N, obs_dim]``, ``actions``
    ``[T, N, act_dim]`` (as sampled, before clipping), ``log_probs``/``rewards``/``env_rewards``/
    ``terminated``/``truncated`` ``[T, N]``.

    ``next_obs[t]`` is the observation that followed step t, also when the episode ended there (the
    final observation, before the automatic reset). ``rewards`` are what the learner optimises (the
    discriminator's reward in imitation); ``env_rewards`` are the task's, kept for logging only.
    """

    obs: np.ndarray
    actions: np.ndarray
    log_probs: np.ndarray
    next_obs: np.ndarray
    env_rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    rewards: np.ndarray | None = None

    @property
    def num_steps(self) -> int:
        return int(self.obs.shape[0] * self.obs.shape[1])

    def flat(self, name: str) -> np.ndarray:
        x = getattr(self, name)
        return x.reshape(x.shape[0] * x.shape[1], *x.shape[2:])


def compute_gae(
    rewards: np.ndarray,
    values: np.ndarray,
    next_values: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    gamma: float,
    lam: float,
    bootstrap_truncation: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Advantages and returns (Schulman et al. 2016), all arrays ``[T, N]``.

    delta_t = r_t + gamma * (1 - terminal_t) * V(s_{t+1}) - V(s_t)
    A_t     = delta_t + gamma * lam * (1 - done_t) * A_{t+1}
    A time-limit truncation is not a terminal state, so by default its final observation's value is
    bootstrapped (Pardo et al. 2018); ``bootstrap_truncation=False`` treats it as terminal, as the
    UID authors' code does.
    """
    done = terminated | truncated
    terminal = done if not bootstrap_truncation else terminated
    T = rewards.shape[0]
    adv = np.zeros_like(values, dtype=np.float64)
    last = np.zeros(values.shape[1], dtype=np.float64)
    for t in range(T - 1, -1, -1):
        delta = rewards[t] + gamma * (1.0 - terminal[t]) * next_values[t] - values[t]
        last = delta + gamma * lam * (1.0 - done[t]) * last
        adv[t] = last
    return adv.astype(np.float32), (adv + values).astype(np.float32)


def update_inputs(value_fn: torch.nn.Module, batch: Rollout, cfg) -> tuple[torch.Tensor, ...]:
    """What every learner's update starts from, flat ``[T*N, ...]`` tensors: (obs, actions,
    advantages, returns), with advantages and returns from the value function and GAE (``cfg`` has
    ``gamma``, ``gae_lambda`` and ``bootstrap_truncation``)."""
    T, N = batch.obs.shape[:2]
    device = next(value_fn.parameters()).device  # the networks' device (--device); rollouts come from the CPU
    obs = torch.as_tensor(batch.flat("obs"), device=device)
    next_obs = torch.as_tensor(batch.flat("next_obs"), device=device)
    with torch.no_grad():
        v = value_fn(obs).cpu().numpy().reshape(T, N)
        nv = value_fn(next_obs).cpu().numpy().reshape(T, N)
    assert batch.rewards is not None, "set rollout.rewards before the update"
    adv, ret = compute_gae(
        batch.rewards, v, nv, batch.terminated, batch.truncated, cfg.gamma, cfg.gae_lambda, cfg.bootstrap_truncation
    )
    return (
        obs,
        torch.as_tensor(batch.flat("actions"), device=device),
        torch.as_tensor(adv.reshape(-1), device=device),
        torch.as_tensor(ret.reshape(-1), device=device),
    )


def fit_value(
    value_fn: torch.nn.Module,
    opt: torch.optim.Optimizer,
    obs: torch.Tensor,
    returns: torch.Tensor,
    epochs: int,
    minibatch: int,
    generator: torch.Generator,
) -> float:
    """A few epochs of mean-squared regression of V on the returns; the last epoch's mean loss."""
    n = len(obs)
    loss_sum, count = 0.0, 0
    for _ in range(epochs):
        perm = torch.randperm(n, generator=generator).to(obs.device)
        loss_sum, count = 0.0, 0
        for i in range(0, n, minibatch):
            idx = perm[i : i + minibatch]
            loss = (value_fn(obs[idx]) - returns[idx]).pow(2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            loss_sum += float(loss.detach())
            count += 1
    return loss_sum / max(count, 1)
