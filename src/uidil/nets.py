"""Networks: MLPs, the Gaussian policy, the value function, the discriminator, and normalisers.

Paper appendix: two hidden layers of 100 tanh units for policy, value and discriminator.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn


def adam(params, lr: float, eps: float = 1e-8) -> torch.optim.Adam:
    """Adam with its multi-tensor ("foreach") update: the same arithmetic as the per-tensor loop that torch
    picks by default on the CPU, bit for bit (tests/test_rl.py), in fewer kernel calls. Measured by
    ``python benchmarks/update_path.py`` on 2026-12-18 (one run each, idle 2-core machine): the update path of one
    iteration 337 vs 373 ms with two torch threads (1.11x), about the same with one (513-542 vs 507-521 ms)."""
    return torch.optim.Adam(params, lr=lr, eps=eps, foreach=True)


def mlp(in_dim: int, out_dim: int, hidden: tuple[int, ...] = (100, 100), out_gain: float = 1.0) -> nn.Sequential:
    """Tanh MLP with orthogonal initialisation (last layer scaled by ``out_gain``)."""
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        lin = nn.Linear(d, h)
        nn.init.orthogonal_(lin.weight, gain=math.sqrt(2))
        nn.init.zeros_(lin.bias)
        layers += [lin, nn.Tanh()]
        d = h
    last = nn.Linear(d, out_dim)
    nn.init.orthogonal_(last.weight, gain=out_gain)
    nn.init.zeros_(last.bias)
    layers.append(last)
    return nn.Sequential(*layers)


class RunningNorm(nn.Module):
    """Running mean/variance of observations (Welford, merged per batch); ``clip`` bounds the result."""

    mean: torch.Tensor  # buffers (register_buffer)
    var: torch.Tensor
    count: torch.Tensor

    def __init__(self, dim: int, clip: float = 10.0, eps: float = 1e-8) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(eps, dtype=torch.float64))
        self.clip = clip
        self.eps = eps
        self._mean32 = torch.zeros(dim)
        self._std32 = torch.ones(dim)

    @torch.no_grad()
    def update(self, x: np.ndarray | torch.Tensor) -> None:
        x = torch.as_tensor(np.asarray(x), dtype=torch.float64, device=self.mean.device).reshape(-1, self.mean.shape[0])
        b_mean, b_var, b = x.mean(0), x.var(0, unbiased=False), x.shape[0]
        delta = b_mean - self.mean
        tot = self.count + b
        self.mean += delta * b / tot
        self.var.copy_((self.var * self.count + b_var * b + delta**2 * self.count * b / tot) / tot)
        self.count.copy_(tot)
        self.sync()

    def sync(self) -> None:
        self._mean32 = self.mean.float()
        self._std32 = torch.sqrt(self.var + self.eps).float()

    def _load_from_state_dict(self, *args, **kwargs):  # keep the float32 cache in step with loaded buffers
        super()._load_from_state_dict(*args, **kwargs)
        self.sync()

    def _apply(self, fn, *args, **kwargs):  # .to(device) moves the buffers: the cache follows
        out = super()._apply(fn, *args, **kwargs)
        self.sync()
        return out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.clamp((x - self._mean32) / self._std32, -self.clip, self.clip)


class FixedNorm(nn.Module):
    """Standardisation with statistics fixed once (the discriminator's, from the demonstrations)."""

    mean: torch.Tensor  # buffers (register_buffer)
    std: torch.Tensor

    def __init__(self, mean: np.ndarray, std: np.ndarray, clip: float = 10.0) -> None:
        super().__init__()
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(np.maximum(std, 1e-3), dtype=torch.float32))
        self.clip = clip

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.clamp((x - self.mean) / self.std, -self.clip, self.clip)


class GaussianPolicy(nn.Module):
    """a ~ N(mu(s), diag(exp(log_std))^2), with a state-independent log std (as in TRPO).

    ``tanh_mean``: mu(s) = tanh(MLP(s)), the mean squashed into [-1, 1] (the UID authors' default,
    ``tanh_mean=1``); otherwise the MLP's output itself (the paper's appendix says nothing of a squash).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...] = (100, 100),
        log_std_init: float = 0.0,
        obs_norm: bool = True,
        tanh_mean: bool = False,
    ) -> None:
        super().__init__()
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.tanh_mean = bool(tanh_mean)
        self.norm = RunningNorm(obs_dim) if obs_norm else nn.Identity()
        self.mu = mlp(obs_dim, act_dim, hidden, out_gain=0.01)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(log_std_init)))

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns (mean ``[B, A]``, log std ``[A]``)."""
        mean = self.mu(self.norm(obs))
        return (torch.tanh(mean) if self.tanh_mean else mean), self.log_std

    def log_prob(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """log pi(a|s), shape ``[B]``."""
        mean, log_std = self(obs)
        return gaussian_log_prob(mean, log_std, act)

    @torch.no_grad()
    def act(
        self, obs: np.ndarray, deterministic: bool = False, generator: torch.Generator | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Sample (or take the mean) for a batch of observations; returns (actions, log-probs)."""
        o = torch.as_tensor(obs, dtype=torch.float32, device=self.log_std.device)
        mean, log_std = self(o)
        if deterministic:
            a = mean
        else:
            a = mean + torch.exp(log_std) * torch.randn(mean.shape, generator=generator).to(mean.device)
        return a.cpu().numpy(), gaussian_log_prob(mean, log_std, a).cpu().numpy()


def gaussian_entropy(mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """Entropy of the diagonal Gaussian, summed over action dimensions, ``[B]``."""
    return (log_std + 0.5 * math.log(2 * math.pi * math.e)).expand_as(mean).sum(-1)


def gaussian_log_prob(mean: torch.Tensor, log_std: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """Diagonal Gaussian log density summed over action dimensions, ``[B]``."""
    z = (act - mean) * torch.exp(-log_std)
    return (-0.5 * z.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)


def gaussian_kl(
    mean_old: torch.Tensor, log_std_old: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor
) -> torch.Tensor:
    """KL(old || new) per sample, ``[B]``."""
    var_old, var = torch.exp(2 * log_std_old), torch.exp(2 * log_std)
    kl = log_std - log_std_old + (var_old + (mean_old - mean).pow(2)) / (2 * var) - 0.5
    return kl.sum(-1)


class ValueNet(nn.Module):
    """V(s), shape ``[B]``; shares the policy's observation normaliser when given one."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...] = (100, 100), norm: nn.Module | None = None) -> None:
        super().__init__()
        self.norm = norm if norm is not None else nn.Identity()
        self.v = mlp(obs_dim, 1, hidden)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.v(self.norm(obs)).squeeze(-1)


class Discriminator(nn.Module):
    """Logit z(s, a) of 'this pair comes from the demonstrations' (D = sigmoid(z); logits_demo_is_high).

    For critic-based objectives (WAIL) the same output is the critic value r(s, a).
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...] = (100, 100),
        norm: nn.Module | None = None,
        heads: int = 1,
    ) -> None:
        """``heads`` > 1: as many independent networks on the same input (RIL-Co's two classifiers); the
        first one's logit is the discriminator's output (reward, analyses), :meth:`all_heads` gives all."""
        super().__init__()
        self.norm = norm if norm is not None else nn.Identity()
        self.net = mlp(obs_dim + act_dim, 1, hidden)
        self.more = nn.ModuleList([mlp(obs_dim + act_dim, 1, hidden) for _ in range(heads - 1)])

    @property
    def heads(self) -> int:
        return 1 + len(self.more)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x``: concatenated (s, a) ``[B, obs_dim + act_dim]``; returns logits ``[B]`` (the first head)."""
        return self.net(self.norm(x)).squeeze(-1)

    def all_heads(self, x: torch.Tensor) -> torch.Tensor:
        """Logits of every head ``[B, heads]``."""
        h = self.norm(x)
        return torch.cat([self.net(h), *(m(h) for m in self.more)], -1)

    def each_head(self, xs: list[torch.Tensor]) -> list[torch.Tensor]:
        """Head k's logits ``[B_k]`` on ``xs[k]`` (one input per head: the gradient penalty takes every head's
        input gradient in one backward pass)."""
        nets = [self.net, *self.more]
        return [net(self.norm(x)).squeeze(-1) for net, x in zip(nets, xs, strict=True)]


class NumpyActor:
    """A frozen copy of a :class:`GaussianPolicy` that samples with NumPy.

    Stepping 20 environments calls the policy on a [20, obs_dim] batch hundreds of times per
    iteration, where torch's per-call overhead (about 100 us) costs more than the arithmetic; this
    copy does the same computation in about 15 us. Rebuild it after every policy update.
    """

    def __init__(self, policy: GaussianPolicy) -> None:
        self.mean: np.ndarray | None
        self.std: np.ndarray | None
        with torch.no_grad():
            norm = policy.norm
            if isinstance(norm, RunningNorm):
                self.mean, self.std = norm._mean32.cpu().numpy().copy(), norm._std32.cpu().numpy().copy()
                self.clip = norm.clip
            else:
                self.mean = self.std = None
                self.clip = 0.0
            lins = [m for m in policy.mu if isinstance(m, nn.Linear)]
            self.layers = [
                (m.weight.detach().cpu().numpy().T.copy(), m.bias.detach().cpu().numpy().copy()) for m in lins
            ]
            self.log_std = policy.log_std.detach().cpu().numpy().copy()
        self.tanh_mean = policy.tanh_mean
        self.std_a = np.exp(self.log_std)
        self.log_norm = float(-self.log_std.sum() - 0.5 * len(self.log_std) * math.log(2 * math.pi))

    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32)
        if self.mean is not None and self.std is not None:  # set together in __init__
            x = np.clip((x - self.mean) / self.std, -self.clip, self.clip)
        for k, (w, b) in enumerate(self.layers):
            x = x @ w + b
            if k < len(self.layers) - 1 or self.tanh_mean:
                x = np.tanh(x)
        return x

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Sampled actions ``[B, A]`` and their log-probabilities ``[B]``."""
        mu = self.mean_action(obs)
        z = rng.standard_normal(mu.shape).astype(np.float32)
        act = mu + self.std_a.astype(np.float32) * z
        logp = (-0.5 * z * z).sum(-1) + self.log_norm
        return act.astype(np.float32), logp.astype(np.float32)
