"""T-REX and D-REX: a reward learned from ranked trajectories, for RL to maximise.

T-REX (Brown, Goo, Nagarajan & Niekum, ICML 2019, "Extrapolating beyond suboptimal demonstrations
via inverse reinforcement learning from observations") fits a state reward r(s) so that, for two
snippets of ranked trajectories, the sum of predicted rewards says which one is better
(Bradley-Terry model, T-REX eq. 1). D-REX (Brown, Goo & Niekum, CoRL 2019, "Better-than-demonstrator
imitation learning via automatically-ranked demonstrations") needs no ranking: it rolls out a
behavioural-cloning policy with more and more epsilon-greedy noise and ranks the rollouts by noise
(less noise = better), then learns the reward exactly as T-REX does.

Pipeline (what each function does; see ``docs/methods/t-rex.md`` and ``d-rex.md``)::

    trajectories, ranks = trex_trajectories(demos_labelled)          # T-REX: reads hidden labels
    trajectories, ranks = drex_trajectories(bc_actor, task)           # D-REX: no labels
    net = RewardNet.for_trajectories(trajectories)
    obs_i, obs_j, prefer_j = sample_snippet_pairs(trajectories, ranks, 5000, 50, rng)
    metrics = train_reward(net, obs_i, obs_j, prefer_j)               # Bradley-Terry loss
    reward = learned_reward_fn(net)                                   # (obs, act) -> r, for RL

Defaults follow the UID paper's appendix (Wang, Du & Xu, AAAI 2023) for its T-REX and D-REX
baselines: "5,000 random pairs of length-50 snippets, Adam 1e-4, batch 64, 5,000 iterations";
the reward network is the appendix's 2 x 100 tanh MLP used for every network in that paper.

Ranking supervision. T-REX, like 2IWIL, *needs* to know how good each demonstration is: here the
rank of a trajectory is its demonstrator's mean episode return, read from the hidden ``source`` and
``rewards`` labels of :class:`~uidil.data.Demonstrations`. It is therefore one of the methods that
reads demonstration quality, unlike UID, GAIL and D-REX, which train on
``Demonstrations.without_labels()``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import torch
from torch import nn

from uidil.data.demos import Demonstrations
from uidil.errors import UidError
from uidil.nets import FixedNorm, adam, mlp

__all__ = [
    "DrexRollouts",
    "LearnedReward",
    "RewardNet",
    "bradley_terry_loss",
    "drex_rollouts",
    "drex_trajectories",
    "learned_reward_fn",
    "predicted_returns",
    "sample_snippet_pairs",
    "train_reward",
    "trex_trajectories",
]


# ----------------------------------------------------------------------------- the reward network


class RewardNet(nn.Module):
    """r(x) for one step, with x = s (state-only, as T-REX: ``use_actions=False``) or x = (s, a).

    Inputs are standardised with *fixed* statistics given at construction (the mean and std of the
    training inputs, see :meth:`for_trajectories`), then passed to a tanh MLP (default 2 x 100, the
    UID appendix's network). ``forward(x)`` maps ``[..., in_dim]`` to ``[...]``.

    ``reward_mean`` / ``reward_std`` (buffers) are the mean and std of the predicted per-step reward
    on the training snippets; :func:`train_reward` sets them and :func:`learned_reward_fn` uses them
    to normalise the reward handed to RL.
    """

    reward_mean: torch.Tensor  # buffers (register_buffer)
    reward_std: torch.Tensor

    def __init__(
        self,
        mean: np.ndarray,
        std: np.ndarray,
        *,
        use_actions: bool = False,
        obs_dim: int | None = None,
        hidden: tuple[int, ...] = (100, 100),
    ) -> None:
        super().__init__()
        mean = np.asarray(mean, dtype=np.float64).reshape(-1)
        std = np.asarray(std, dtype=np.float64).reshape(-1)
        if mean.shape != std.shape or mean.size == 0:
            raise UidError(f"RewardNet needs mean and std of one non-empty shape, got {mean.shape} and {std.shape}")
        self.in_dim = int(mean.size)
        self.use_actions = bool(use_actions)
        if self.use_actions and (obs_dim is None or not 0 < obs_dim < self.in_dim):
            raise UidError(f"use_actions=True needs obs_dim with 0 < obs_dim < input size {self.in_dim}, got {obs_dim}")
        self.obs_dim = int(obs_dim) if obs_dim is not None else self.in_dim
        self.norm = FixedNorm(mean, std)
        self.net = mlp(self.in_dim, 1, hidden)
        self.register_buffer("reward_mean", torch.zeros(()))
        self.register_buffer("reward_std", torch.ones(()))

    @classmethod
    def for_trajectories(
        cls,
        trajectories: Sequence[np.ndarray],
        *,
        use_actions: bool = False,
        obs_dim: int | None = None,
        hidden: tuple[int, ...] = (100, 100),
    ) -> RewardNet:
        """A network whose input statistics are those of all rows of ``trajectories`` (``[T_k, in_dim]``)."""
        rows = np.concatenate([np.asarray(t, dtype=np.float64) for t in trajectories], axis=0)
        return cls(rows.mean(0), rows.std(0), use_actions=use_actions, obs_dim=obs_dim, hidden=hidden)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(self.norm(x)).squeeze(-1)


# ----------------------------------------------------------------------------- the loss


def bradley_terry_loss(returns_i: torch.Tensor, returns_j: torch.Tensor, prefer_j: torch.Tensor) -> torch.Tensor:
    """Cross-entropy of the Bradley-Terry preference model (T-REX eq. 1), averaged over the batch.

    ``returns_i``, ``returns_j``: ``[B]`` predicted returns R = sum of r_theta(s) over each snippet;
    ``prefer_j``: ``[B]`` 1 where snippet j is the better one, 0 where i is (values in between are
    read as soft labels). With P(j preferred) = exp(R_j) / (exp(R_i) + exp(R_j)):

        loss = mean_B[ -prefer_j log P(j preferred) - (1 - prefer_j) log P(i preferred) ]
    """
    # logits of the two-way softmax over (i, j): [B, 2]
    logits = torch.stack([returns_i, returns_j], dim=-1)
    # log P(i preferred), log P(j preferred) = R - log(exp R_i + exp R_j), computed stably
    log_p = torch.log_softmax(logits, dim=-1)
    y = prefer_j.to(log_p.dtype)
    # cross-entropy against the label, per pair: -[y log P_j + (1 - y) log P_i]
    per_pair = -(y * log_p[..., 1] + (1.0 - y) * log_p[..., 0])
    return per_pair.mean()


# ----------------------------------------------------------------------------- snippet pairs


def sample_snippet_pairs(
    trajectories: Sequence[np.ndarray],
    ranks: Sequence[float],
    n_pairs: int,
    length: int,
    rng: np.random.Generator,
    *,
    later_better: bool = True,
    short: str = "shrink",
    min_rank_gap: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random pairs of equal-length snippets from trajectories of different rank.

    - ``trajectories``: arrays ``[T_k, d]`` (observations, or observation-action rows); ``ranks``:
      one number per trajectory, higher = better.
    - A pair is two trajectories drawn uniformly (independently, so the order is random) among those
      whose ranks differ by more than ``min_rank_gap`` (0: any different ranks; the D-REX authors'
      MuJoCo code uses a noise margin of 0.3). ``prefer_j`` is 1 where j has the higher rank.
    - Snippet starts (``later_better=True``, T-REX's rule from the authors' Atari code): the worse
      trajectory's snippet starts uniformly in ``[0, min(T_worse, T_better) - L]`` and the better
      one's uniformly in ``[start_worse, T_better - L]``, so the better snippet never starts earlier
      (a snippet late in a good trajectory is not compared with one later in a bad trajectory, which
      progress alone could make look better). ``later_better=False``: independent uniform starts,
      as the T-REX and D-REX MuJoCo code does.
    - Short trajectories (fewer than ``length`` rows): ``short="shrink"`` (default) uses
      L = min(length, shortest trajectory) for every pair (with a warning), so no ranked
      trajectory is dropped; ``short="skip"`` drops the short trajectories and keeps L = length.

    Returns ``obs_i [n, L, d]``, ``obs_j [n, L, d]`` (float32) and ``prefer_j [n]`` (float32, 0/1).
    Deterministic for a given ``rng`` state.
    """
    if len(trajectories) != len(ranks):
        raise UidError(f"{len(trajectories)} trajectories but {len(ranks)} ranks")
    if n_pairs < 1 or length < 1:
        raise UidError(f"n_pairs and length must be positive, got {n_pairs} and {length}")
    if short not in ("shrink", "skip"):
        raise UidError(f"short must be 'shrink' or 'skip', got {short!r}")
    trajs = [np.asarray(t, dtype=np.float32) for t in trajectories]
    if any(t.ndim != 2 or t.shape[0] == 0 for t in trajs):
        raise UidError("every trajectory must be a non-empty [T, d] array")
    if len({t.shape[1] for t in trajs}) != 1:
        raise UidError(f"trajectories have different row sizes {sorted({t.shape[1] for t in trajs})}")
    rank = np.asarray(ranks, dtype=np.float64)
    lens = np.array([t.shape[0] for t in trajs])
    keep = np.arange(len(trajs))
    L = int(length)
    if short == "skip":
        keep = np.flatnonzero(lens >= length)
    elif lens.min() < length:
        L = int(lens.min())
        warnings.warn(
            f"a trajectory has only {L} rows, so snippets are {L} steps long instead of {length}", stacklevel=2
        )
    # valid ordered pairs among the kept trajectories
    r = rank[keep]
    valid = np.abs(r[:, None] - r[None, :]) > min_rank_gap
    if not valid.any():
        raise UidError(
            f"no two trajectories{f' of at least {length} rows' if short == 'skip' else ''} have ranks "
            f"more than {min_rank_gap} apart: snippet pairs need trajectories of different quality"
        )
    flat = np.flatnonzero(valid.ravel())
    pick = flat[rng.integers(0, flat.size, n_pairs)]
    i = keep[pick // keep.size]
    j = keep[pick % keep.size]
    prefer_j = rank[j] > rank[i]
    better = np.where(prefer_j, j, i)
    worse = np.where(prefer_j, i, j)
    if later_better:
        start_w = rng.integers(0, np.minimum(lens[worse], lens[better]) - L + 1)
        start_b = rng.integers(start_w, lens[better] - L + 1)
    else:
        start_w = rng.integers(0, lens[worse] - L + 1)
        start_b = rng.integers(0, lens[better] - L + 1)
    start_i = np.where(prefer_j, start_w, start_b)
    start_j = np.where(prefer_j, start_b, start_w)
    d = trajs[0].shape[1]
    obs_i = np.empty((n_pairs, L, d), np.float32)
    obs_j = np.empty((n_pairs, L, d), np.float32)
    for k in range(n_pairs):
        obs_i[k] = trajs[i[k]][start_i[k] : start_i[k] + L]
        obs_j[k] = trajs[j[k]][start_j[k] : start_j[k] + L]
    return obs_i, obs_j, prefer_j.astype(np.float32)


# ----------------------------------------------------------------------------- training


def _snippet_returns(net: RewardNet, x: torch.Tensor) -> torch.Tensor:
    """Sum of predicted rewards over each snippet: ``[B, L, d]`` -> ``[B]``."""
    b, length, d = x.shape
    return net(x.reshape(b * length, d)).reshape(b, length).sum(1)


def _pair_returns(net: RewardNet, xi: torch.Tensor, xj: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Predicted returns of both snippets of each pair, with one forward pass: ``[B]``, ``[B]``."""
    r = _snippet_returns(net, torch.cat([xi, xj]))
    return r[: xi.shape[0]], r[xi.shape[0] :]


def _weight_l2(net: RewardNet) -> torch.Tensor:
    # a Tensor, not sum()'s start 0: net.net is an mlp(), which always has a Linear layer
    return cast(torch.Tensor, sum((m.weight**2).sum() for m in net.net if isinstance(m, nn.Linear)))


@torch.no_grad()
def _evaluate(
    net: RewardNet, xi: torch.Tensor, xj: torch.Tensor, y: torch.Tensor, chunk: int = 1024
) -> tuple[float, float]:
    losses, correct = [], 0.0
    for a in range(0, xi.shape[0], chunk):
        ri, rj = _pair_returns(net, xi[a : a + chunk], xj[a : a + chunk])
        yy = y[a : a + chunk]
        losses.append(float(bradley_terry_loss(ri, rj, yy)) * yy.shape[0])
        correct += float(((rj > ri) == (yy > 0.5)).sum())
    return sum(losses) / xi.shape[0], correct / xi.shape[0]


def train_reward(
    net: RewardNet,
    obs_i: np.ndarray,
    obs_j: np.ndarray,
    prefer_j: np.ndarray,
    *,
    iterations: int = 5000,
    batch_size: int = 64,
    lr: float = 1e-4,
    seed: int = 0,
    l2_reg: float = 0.0,
    log_every: int = 500,
) -> dict[str, Any]:
    """Fit ``net`` to snippet preferences with the Bradley-Terry loss and Adam.

    Each iteration draws ``batch_size`` pairs uniformly with replacement (generator seeded with
    ``seed``) and takes one Adam step on :func:`bradley_terry_loss` (+ ``l2_reg`` x the sum of
    squared weights, the T-REX/D-REX authors' MuJoCo code uses 0.01; the UID appendix names none).
    Defaults (UID appendix): 5,000 iterations, batch 64, Adam lr 1e-4.

    Afterwards sets ``net.reward_mean`` / ``net.reward_std`` to the mean and std of the predicted
    per-step reward over all training snippet rows, and returns metrics: ``loss`` and ``accuracy``
    (share of all training pairs whose preferred snippet gets the higher predicted return, ties
    counted wrong), both after training; ``initial_loss``, ``initial_accuracy``; ``history``
    (iteration, minibatch loss) every ``log_every`` iterations; ``pairs``, ``snippet_length``.
    """
    xi = torch.as_tensor(np.asarray(obs_i), dtype=torch.float32)
    xj = torch.as_tensor(np.asarray(obs_j), dtype=torch.float32)
    y = torch.as_tensor(np.asarray(prefer_j), dtype=torch.float32)
    if xi.ndim != 3 or xi.shape != xj.shape or y.shape != (xi.shape[0],):
        raise UidError(
            f"expected obs_i, obs_j [n, L, d] and prefer_j [n], got {tuple(xi.shape)}, "
            f"{tuple(xj.shape)}, {tuple(y.shape)}"
        )
    if xi.shape[2] != net.in_dim:
        raise UidError(f"snippet rows have size {xi.shape[2]} but the reward network expects {net.in_dim}")
    n = xi.shape[0]
    gen = torch.Generator().manual_seed(seed)
    opt = adam(net.parameters(), lr=lr)
    net.train()
    init_loss, init_acc = _evaluate(net, xi, xj, y)
    history: list[tuple[int, float]] = []
    for it in range(iterations):
        idx = torch.randint(0, n, (batch_size,), generator=gen)
        loss = bradley_terry_loss(*_pair_returns(net, xi[idx], xj[idx]), y[idx])
        if l2_reg:
            loss = loss + l2_reg * _weight_l2(net)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if log_every and (it % log_every == 0 or it == iterations - 1):
            history.append((it, float(loss.detach())))
    net.eval()
    final_loss, final_acc = _evaluate(net, xi, xj, y)
    with torch.no_grad():
        rows = torch.cat([xi, xj]).reshape(-1, xi.shape[2])
        r = torch.cat([net(rows[a : a + 65536]) for a in range(0, rows.shape[0], 65536)])
        net.reward_mean.fill_(float(r.mean()))
        net.reward_std.fill_(max(float(r.std()), 1e-8))
    return {
        "loss": final_loss,
        "accuracy": final_acc,
        "initial_loss": init_loss,
        "initial_accuracy": init_acc,
        "history": history,
        "pairs": int(n),
        "snippet_length": int(xi.shape[1]),
        "iterations": int(iterations),
        "reward_mean": float(net.reward_mean),
        "reward_std": float(net.reward_std),
    }


@torch.no_grad()
def predicted_returns(net: RewardNet, trajectories: Sequence[np.ndarray]) -> np.ndarray:
    """Sum of the (unnormalised) predicted reward over each whole trajectory, ``[K]`` float64."""
    net.eval()
    return np.array([float(net(torch.as_tensor(np.asarray(t), dtype=torch.float32)).sum()) for t in trajectories])


# ----------------------------------------------------------------------------- T-REX rankings


def _features(obs: np.ndarray, act: np.ndarray, use_actions: bool) -> np.ndarray:
    x = np.concatenate([obs, act], axis=1) if use_actions else obs
    return np.ascontiguousarray(x, dtype=np.float32)


def trex_trajectories(
    demos_labelled: Demonstrations, *, by: str = "source", use_actions: bool = False
) -> tuple[list[np.ndarray], list[float]]:
    """T-REX's ranked trajectories: every demonstration episode, ranked by demonstrator quality.

    ``by="source"`` (default, the UID appendix's "rankings from demonstrator quality"): an
    episode's rank is the mean episode return of its demonstrator (episodes grouped by the hidden
    ``source`` label, returns from the hidden ``rewards``), so episodes of one demonstrator tie and
    are never paired with each other. ``by="episode"``: its own return (T-REX's original setting,
    a total order of the demonstrations).

    **This reads hidden labels.** T-REX, like 2IWIL, needs ranking supervision: it is one of the
    methods that know how good each demonstration is, so it must be given the *labelled* set, not
    ``without_labels()``. Returns trajectories ``[T_k, obs_dim]`` (``[T_k, obs_dim + act_dim]`` with
    ``use_actions``) and their ranks (higher = better).
    """
    if by not in ("source", "episode"):
        raise UidError(f"by must be 'source' or 'episode', got {by!r}")
    if demos_labelled.rewards is None:
        raise UidError(
            "T-REX ranks demonstrations by their return, but these demonstrations carry no rewards "
            "(pass the labelled set, not without_labels())"
        )
    bounds = demos_labelled.episode_bounds()
    returns = demos_labelled.episode_returns()
    sources = demos_labelled.episode_sources()
    if by == "source":
        means = {int(s): float(returns[sources == s].mean()) for s in np.unique(sources)}
        ranks = [means[int(s)] for s in sources]
        if len(means) < 2:
            raise UidError(
                f"T-REX ranking by demonstrator needs at least two demonstrators, these demonstrations "
                f"have one ({demos_labelled.source_names[int(sources[0])]!r}): give T-REX a set of several "
                f"demonstrators (uid demos import FILE1 FILE2 ..., one source per file, or uid demos collect)"
            )
    else:
        ranks = [float(r) for r in returns]
    feats = _features(demos_labelled.observations, demos_labelled.actions, use_actions)
    trajectories = [feats[a:b].copy() for a, b in bounds]
    return trajectories, ranks


# ----------------------------------------------------------------------------- D-REX rankings


@dataclass
class DrexRollouts:
    """Noise-injected rollouts: per trajectory its rows, rank (-epsilon), epsilon, true return, length.

    ``returns`` are the environment's returns, for diagnostics only (D-REX never reads them).
    """

    trajectories: list[np.ndarray]
    ranks: list[float]
    noise: list[float]
    returns: list[float]
    lengths: list[int]


def drex_rollouts(
    policy_actor,
    task: str,
    noise_levels: Sequence[float] = (0.0, 0.25, 0.5, 0.75, 1.0),
    episodes_per_level: int = 5,
    env_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    *,
    use_actions: bool = False,
) -> DrexRollouts:
    """Roll out ``policy_actor`` with epsilon-greedy noise, ``episodes_per_level`` episodes per level.

    At every step, with probability epsilon the action is uniform in the task's action bounds, else
    it is ``policy_actor.mean_action(obs)`` (any object with that method, e.g. a
    :class:`~uidil.nets.NumpyActor` of a BC policy). Episodes end at termination or the time limit.
    Level k's episodes start from environment seeds derived from ``(seed, k)``; the noise comes
    from ``np.random.default_rng([seed, k])``. Rows are the observations at which each action was
    taken (plus the executed, clipped action with ``use_actions``).
    """
    from uidil.envs.vector import SerialVecEnv

    if episodes_per_level < 1 or not noise_levels:
        raise UidError("D-REX needs at least one noise level and one episode per level")
    bad = [e for e in noise_levels if not 0.0 <= e <= 1.0]
    if bad:
        raise UidError(f"epsilon-greedy noise levels must lie in [0, 1], got {bad}")
    out = DrexRollouts([], [], [], [], [])
    n = episodes_per_level
    venv = SerialVecEnv(task, n, env_kwargs, seed=seed)
    try:
        low, high = venv.low, venv.high
        for k, eps in enumerate(noise_levels):
            rng = np.random.default_rng([seed, k])
            base = int(np.random.SeedSequence([seed, k]).generate_state(1)[0] % (2**31 - n))
            obs = venv.reset(base)
            active = np.ones(n, bool)
            rows: list[list[np.ndarray]] = [[] for _ in range(n)]
            ret = np.zeros(n)
            length = np.zeros(n, np.int64)
            while active.any():
                mean = np.asarray(policy_actor.mean_action(obs), dtype=np.float64).reshape(n, -1)
                rand = rng.uniform(low, high, size=mean.shape)
                explore = rng.random(n) < eps
                act = np.clip(np.where(explore[:, None], rand, mean), low, high)
                res = venv.step(act)
                feats = _features(obs, act, use_actions)
                for e in np.flatnonzero(active):
                    rows[e].append(feats[e])
                ret[active] += res.rewards[active]
                length[active] += 1
                active &= ~(res.terminated | res.truncated)
                obs = res.obs
            for e in range(n):
                out.trajectories.append(np.stack(rows[e]).astype(np.float32))
                out.ranks.append(-float(eps))
                out.noise.append(float(eps))
                out.returns.append(float(ret[e]))
                out.lengths.append(int(length[e]))
    finally:
        venv.close()
    return out


def drex_trajectories(
    policy_actor,
    task: str,
    noise_levels: Sequence[float] = (0.0, 0.25, 0.5, 0.75, 1.0),
    episodes_per_level: int = 5,
    env_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    *,
    use_actions: bool = False,
) -> tuple[list[np.ndarray], list[float]]:
    """D-REX's automatically ranked trajectories: (rows ``[T_k, d]``, rank = -epsilon); no labels read.

    See :func:`drex_rollouts` (which also reports the true returns, for diagnostics). Defaults:
    five levels 0, 0.25, ..., 1 with 5 episodes each (this project's choice; the D-REX authors'
    MuJoCo code uses ``np.arange(0, 1, 0.05)`` with 5 trajectories per level).
    """
    r = drex_rollouts(policy_actor, task, noise_levels, episodes_per_level, env_kwargs, seed, use_actions=use_actions)
    return r.trajectories, r.ranks


# ----------------------------------------------------------------------------- reward for RL


class LearnedReward:
    """The learned reward for the RL stage: ``reward(obs [B, obs_dim], act [B, act_dim]) -> r [B]`` float32.

    Made by :func:`learned_reward_fn` (see there for ``normalise`` and ``clip``). It holds a frozen
    copy of the network, so later training of the network does not change it, and it goes into the
    run's checkpoints (:meth:`state_dict` / :meth:`from_state_dict`): a resumed run, on this machine or
    another, optimises the very reward it started with instead of fitting a new one, which on other
    hardware can come out different (D-REX's ranked rollouts do: docs/methods/d-rex.md).
    """

    def __init__(self, net: RewardNet, normalise: str = "standardise", clip: float = 100.0) -> None:
        if normalise not in ("standardise", "scale", "none"):
            raise UidError(f"normalise must be 'standardise', 'scale' or 'none', got {normalise!r}")
        import copy

        self.net = copy.deepcopy(net).eval()
        for p in self.net.parameters():
            p.requires_grad_(False)
        self.normalise = normalise
        self.clip = float(clip)
        self.mean = float(self.net.reward_mean) if normalise == "standardise" else 0.0
        self.std = float(self.net.reward_std) if normalise != "none" else 1.0

    def __call__(self, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
        net = self.net
        obs = np.asarray(obs, dtype=np.float32)
        x = _features(obs, np.asarray(act, dtype=np.float32), True) if net.use_actions else obs
        if x.shape[-1] != net.in_dim:
            what = f" (observation {net.obs_dim} + action {net.in_dim - net.obs_dim})" if net.use_actions else ""
            raise UidError(f"the learned reward expects rows of size {net.in_dim}{what}, got {x.shape[-1]}")
        with torch.no_grad():
            r = net(torch.as_tensor(x)).numpy().astype(np.float64)
        r = (r - self.mean) / self.std
        if self.normalise != "none" and math.isfinite(self.clip):
            r = np.clip(r, -self.clip, self.clip)
        return r.astype(np.float32)

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to rebuild this reward: the network's shape and weights, the normalisation."""
        net = self.net
        hidden = tuple(int(m.out_features) for m in net.net if isinstance(m, nn.Linear))[:-1]
        return {
            "in_dim": net.in_dim,
            "use_actions": net.use_actions,
            "obs_dim": net.obs_dim,
            "hidden": hidden,
            "weights": {k: v.clone() for k, v in net.state_dict().items()},
            "normalise": self.normalise,
            "clip": self.clip,
        }

    @classmethod
    def from_state_dict(cls, s: dict[str, Any]) -> LearnedReward:
        """The reward :meth:`state_dict` describes (the same outputs, to the bit)."""
        n = int(s["in_dim"])
        net = RewardNet(
            np.zeros(n),
            np.ones(n),
            use_actions=bool(s["use_actions"]),
            obs_dim=int(s["obs_dim"]) if s["use_actions"] else None,
            hidden=tuple(s["hidden"]),
        )
        net.load_state_dict(s["weights"])
        return cls(net, normalise=str(s["normalise"]), clip=float(s["clip"]))


def learned_reward_fn(net: RewardNet, *, normalise: str = "standardise", clip: float = 100.0) -> LearnedReward:
    """The learned reward for the RL stage: ``fn(obs [B, obs_dim], act [B, act_dim]) -> r [B]`` float32
    (a :class:`LearnedReward`, which a run's checkpoints keep).

    ``obs`` is the observation at which ``act`` was taken (the network was trained on those rows);
    ``act`` is read only when the network was built with ``use_actions``. The network is copied,
    so later training of ``net`` does not change ``fn``.

    ``normalise`` uses the fixed statistics :func:`train_reward` stored in the network (predicted
    reward over the training snippets), so the reward does not drift during RL:

    - ``"standardise"`` (default): (r - mean) / std, clipped to +-``clip`` (the D-REX authors' code
      standardises with running statistics and clips at 100).
    - ``"scale"``: r / std, clipped (the T-REX authors' MuJoCo code: running std, no centring).
    - ``"none"``: the raw r_theta(s).

    The Bradley-Terry loss on equal-length snippets is blind to a constant added to r, so the offset
    is arbitrary; with early termination (Hopper, Walker2d, Ant) its sign decides whether living
    longer pays, and the RL stage may want to add a constant (``alive_bonus`` in the authors' code).
    """
    return LearnedReward(net, normalise=normalise, clip=clip)
