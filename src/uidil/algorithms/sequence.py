"""Clones that see time: a recurrent clone (robomimic's BC-RNN) and action chunking with temporal ensembling (ACT).

A clone of the current observation alone cannot act on something it saw earlier and no longer sees (a cue shown
at the first step, an operator's commitment to one way round an obstacle). People who learn from a handful of
teleoperated demonstrations use policies that see time; these are two of them, each a Gaussian head as
:class:`uidil.nets.GaussianPolicy` (state-independent log std) fitted by the same negative log-likelihood, so
everything that reads a clone's likelihood or mean action reads these too.

- **rnn** (:class:`RecurrentGaussianPolicy`; Mandlekar et al., *What Matters in Learning from Offline Human
  Demonstrations for Robot Manipulation*, CoRL 2021, robomimic's ``BC_RNN``): an LSTM (one layer per entry of
  ``hidden``) and a linear mean head. Training windows are L = ``seq_len`` consecutive steps of one episode,
  starting at any of its rows and never crossing its end (a window that would is cut there and its missing steps
  masked out of the loss), run from a zero state:

      min_theta  -(1 / sum m) sum_{b, t < L} m_bt w_bt log N(a_bt; mu_theta(s_b0 .. s_bt), diag(sigma)^2)

  While playing, the state is carried from step to step and set to zero at each episode's start and again every
  L steps (robomimic's ``BC_RNN.get_action`` re-initialises it when its step counter is a multiple of its
  ``rnn_horizon``; :class:`RecurrentActor`): the policy then only ever runs from states it was trained from.
- **chunk** (:class:`ChunkGaussianPolicy`; Zhao et al., *Learning Fine-Grained Bimanual Manipulation with
  Low-Cost Hardware*, RSS 2023, ACT without its CVAE and transformer): an MLP from the observation s_t to the next
  k = ``chunk`` actions a_t .. a_t+k-1, targets past the episode's end masked out of the loss (ACT's ``is_pad``):

      min_theta  -(1 / sum m) sum_{b, j < k} m_bj w_bj log N(a_b,t+j; mu_theta(s_bt)_j, diag(sigma)^2)

  While playing it is queried every step, and step t plays the weighted mean of every chunk's prediction for t,
  weights w_i = exp(-m i) with i = 0 the oldest chunk (ACT's temporal ensembling, m = ``decay``;
  :func:`chunk_weights`, :class:`ChunkActor`).

:func:`fit_sequence` trains either with the loop of every clone (:func:`uidil.algorithms.bc.minibatch_fit`: the same
minibatches, early stopping and metrics as :func:`~uidil.algorithms.bc.fit_bc`); :func:`played_means` gives the
mean actions a trained policy plays over whole episodes, what its early stopping measures. Episodes are given as
``starts`` [N] bool, True at each row that begins one (:func:`segment_starts`: also where held-out rows cut one).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from uidil.algorithms.bc import as_pairs, check_budget, check_weights, minibatch_fit
from uidil.config import BC_POLICIES
from uidil.errors import UidError, unknown_name
from uidil.nets import GaussianPolicy, NumpyActor, RunningNorm, gaussian_log_prob, mlp

# ----------------------------------------------------------------------------- networks


class RecurrentGaussianPolicy(nn.Module):
    """a_t ~ N(mu(s_0 .. s_t), diag(exp(log_std))^2): the normaliser, one LSTM layer per entry of ``hidden``,
    a linear mean head (``tanh_mean``: squashed into [-1, 1]), a state-independent log std. ``seq_len`` is
    the length of the training windows and how often the state restarts while playing (robomimic's horizon)."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...] = (100, 100),
        log_std_init: float = 0.0,
        obs_norm: bool = True,
        tanh_mean: bool = False,
        seq_len: int = 10,
    ) -> None:
        super().__init__()
        if not hidden or seq_len < 1:
            raise UidError(f"a recurrent clone needs at least one layer and a window >= 1, got {hidden}, {seq_len}")
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.hidden = tuple(int(h) for h in hidden)
        self.tanh_mean = bool(tanh_mean)
        self.seq_len = int(seq_len)
        self.norm = RunningNorm(obs_dim) if obs_norm else nn.Identity()
        sizes = (self.obs_dim, *self.hidden)
        self.rnn = nn.ModuleList([nn.LSTM(a, b, batch_first=True) for a, b in zip(sizes[:-1], sizes[1:])])
        self.mu = mlp(self.hidden[-1], act_dim, (), out_gain=0.01)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(log_std_init)))

    def forward(
        self, obs: Tensor, state: list[tuple[Tensor, Tensor]] | None = None
    ) -> tuple[Tensor, Tensor, list[tuple[Tensor, Tensor]]]:
        """``obs`` [B, T, O] from ``state`` (per layer (h, c), each [1, B, H]; None: zeros) -> (mean [B, T, A],
        log std [A], the state after the last step)."""
        x = self.norm(obs)
        after = []
        for k, layer in enumerate(self.rnn):
            x, s = layer(x, None if state is None else state[k])
            after.append(s)
        mean = self.mu(x)
        return (torch.tanh(mean) if self.tanh_mean else mean), self.log_std, after


class ChunkGaussianPolicy(nn.Module):
    """(a_t, .., a_t+k-1) ~ N(mu(s_t), diag(exp(log_std))^2) for each of the k = ``chunk`` steps: the normaliser,
    a tanh MLP of ``hidden`` with k * A outputs (``tanh_mean``: squashed into [-1, 1]), one state-independent log
    std shared by the chunk's steps. ``decay`` is ACT's m of the temporal ensembling that plays it."""

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: tuple[int, ...] = (100, 100),
        log_std_init: float = 0.0,
        obs_norm: bool = True,
        tanh_mean: bool = False,
        chunk: int = 10,
        decay: float = 0.01,
    ) -> None:
        super().__init__()
        if chunk < 1 or not decay >= 0:
            raise UidError(f"a chunking clone needs a chunk >= 1 and a decay >= 0, got {chunk}, {decay}")
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.hidden = tuple(int(h) for h in hidden)
        self.tanh_mean = bool(tanh_mean)
        self.chunk, self.decay = int(chunk), float(decay)
        self.norm = RunningNorm(obs_dim) if obs_norm else nn.Identity()
        self.mu = mlp(self.obs_dim, self.chunk * self.act_dim, self.hidden, out_gain=0.01)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(log_std_init)))

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """``obs`` [B, O] -> (means of the next k actions [B, k, A], log std [A])."""
        mean = self.mu(self.norm(obs)).reshape(obs.shape[0], self.chunk, self.act_dim)
        return (torch.tanh(mean) if self.tanh_mean else mean), self.log_std


SequencePolicy = RecurrentGaussianPolicy | ChunkGaussianPolicy
ClonePolicy = GaussianPolicy | RecurrentGaussianPolicy | ChunkGaussianPolicy


def make_clone(
    kind: str,
    obs_dim: int,
    act_dim: int,
    hidden: tuple[int, ...] = (100, 100),
    log_std_init: float = 0.0,
    obs_norm: bool = True,
    tanh_mean: bool = False,
    *,
    seq_len: int = 10,
    chunk: int = 10,
    decay: float = 0.01,
) -> ClonePolicy:
    """A fresh clone of architecture ``kind`` (:data:`uidil.config.BC_POLICIES`); ``seq_len`` is read by ``rnn``,
    ``chunk`` and ``decay`` by ``chunk``."""
    if kind == "rnn":
        return RecurrentGaussianPolicy(obs_dim, act_dim, hidden, log_std_init, obs_norm, tanh_mean, seq_len)
    if kind == "chunk":
        return ChunkGaussianPolicy(obs_dim, act_dim, hidden, log_std_init, obs_norm, tanh_mean, chunk, decay)
    if kind == "mlp":
        return GaussianPolicy(obs_dim, act_dim, hidden, log_std_init, obs_norm, tanh_mean)
    raise unknown_name("clone architecture", str(kind), BC_POLICIES)


def policy_kind(net: nn.Module) -> str:
    """``mlp``, ``rnn`` or ``chunk``: the architecture of a clone."""
    if isinstance(net, RecurrentGaussianPolicy):
        return "rnn"
    if isinstance(net, ChunkGaussianPolicy):
        return "chunk"
    if isinstance(net, GaussianPolicy):
        return "mlp"
    raise UidError(f"not a clone of uidil's: {type(net).__name__}")


def window_of(net: SequencePolicy) -> int:
    """The steps one training example spans: the window (rnn) or the chunk (chunk)."""
    return net.seq_len if isinstance(net, RecurrentGaussianPolicy) else net.chunk


def check_windows(kind: str, window: int, longest: int) -> None:
    """Refuse a window (``rnn``'s ``--bc-seq-len``) or chunk (``--bc-chunk``) longer than the ``longest`` episode
    of the training set: it would train exactly as one of ``longest`` steps (every example a whole episode, the
    rest padding), so the setting would not mean what it says."""
    if kind == "mlp" or window <= longest:
        return
    flag, why = {
        "rnn": ("--bc-seq-len", "every window would be a whole episode, and no episode would restart the state"),
        "chunk": ("--bc-chunk", "the predictions past its end would only ever have padding as targets"),
    }[kind]
    raise UidError(
        f"{flag} {window} is longer than every episode of the training set (the longest has {longest} steps): "
        f"{why}; give {flag} {longest} or less"
    )


# ----------------------------------------------------------------------------- episodes and windows


def segment_starts(rows: np.ndarray, episode_start: np.ndarray) -> np.ndarray:
    """[M] bool for the rows ``rows`` [M] (ascending indices into a set whose episodes begin where
    ``episode_start`` [N] is True): True where a stretch of consecutive rows of one episode begins, at an
    episode's first row and after every gap (rows held out, episodes left out)."""
    r = np.asarray(rows, np.int64)
    out = np.asarray(episode_start, bool)[r].copy()
    if r.size:
        out[0] = True
        out[1:] |= r[1:] != r[:-1] + 1
    return out


def segment_ends(starts: np.ndarray) -> np.ndarray:
    """[N] int: for each row, one past the last row of its stretch (``starts`` [N] bool, True at each first row)."""
    first = _check_starts(starts)
    heads = np.flatnonzero(first)
    stops = np.append(heads[1:], first.size)
    return stops[np.cumsum(first) - 1]


def positions(starts: np.ndarray) -> np.ndarray:
    """[N] int: each row's step within its stretch (0 at its first row)."""
    first = _check_starts(starts)
    heads = np.flatnonzero(first)
    return np.arange(first.size) - heads[np.cumsum(first) - 1]


def window_rows(first: np.ndarray, ends: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
    """(rows [B, length], mask [B, length]) of the windows that begin at rows ``first`` [B]: rows first ..
    first + length - 1, cut at the end of the row's stretch (``ends``, :func:`segment_ends`), where the mask is
    False and the row repeats the stretch's last one (any valid index: those steps are masked out)."""
    f = np.asarray(first, np.int64)
    r = f[:, None] + np.arange(length)[None, :]
    last = np.asarray(ends, np.int64)[f][:, None] - 1
    return np.minimum(r, last), r <= last


def _check_starts(starts: np.ndarray) -> np.ndarray:
    s = np.asarray(starts, bool).reshape(-1)
    if s.size and not s[0]:
        raise UidError("the first row must begin an episode (starts[0] is False)")
    return s


# ----------------------------------------------------------------------------- loss


def masked_nll(mean: Tensor, log_std: Tensor, act: Tensor, mask: Tensor, weights: Tensor | None = None) -> Tensor:
    """-(1 / sum m) sum_{b,t} m_bt w_bt log N(a_bt; mean_bt, diag(exp(log_std))^2) for ``mean``, ``act`` [B, T, A],
    ``log_std`` [A], ``mask`` [B, T] (False: a padded step, no target) and ``weights`` [B, T] (None: 1).

    Padded steps count neither in the sum nor in its normaliser (robomimic pads windows by repeating an episode's
    last frame and keeps those steps in its loss; ACT masks them out, as here). With weights of mean 1 over the
    data it is the Monte-Carlo estimate of E[w (-log pi)] that :func:`~uidil.algorithms.bc.fit_bc` minimises; a
    mask of ones, no weights and T = 1 give :func:`~uidil.algorithms.bc.bc_loss`."""
    m = mask.to(mean.dtype)
    # -log pi(a_bt | ...): the diagonal Gaussian density summed over the action dimensions, [B, T]
    nll = -gaussian_log_prob(mean, log_std, act)
    # each step's weight times its mask: a padded step weighs nothing
    wm = m if weights is None else m * weights.to(mean.dtype)
    # the mean over the valid steps; the clamp only guards a batch without one
    return (wm * nll).sum() / m.sum().clamp_min(1.0)


# ----------------------------------------------------------------------------- temporal ensembling


def chunk_weights(steps: np.ndarray, k: int, decay: float) -> np.ndarray:
    """[B, k]: the weight a chunk made at step t = ``steps`` [B] of its episode gets in the temporal ensemble of
    each step it predicts, t + d for d = 0 .. k-1.

    ACT weighs the chunks covering a step tau by w_i = exp(-m i), i = 0 for the oldest of them. The oldest chunk
    covering tau was made at max(0, tau - k + 1), so the chunk of step t is number i = min(t, k - 1 - d) among
    those of step t + d (counted from the oldest)."""
    i = np.minimum(np.asarray(steps, np.int64)[:, None], k - 1 - np.arange(k)[None, :])
    # w_i = exp(-m i): ACT's exponential weights, i = 0 the oldest prediction
    return np.exp(-float(decay) * i)


def temporal_ensemble(chunks: np.ndarray, starts: np.ndarray, decay: float) -> np.ndarray:
    """[N, A]: the action ACT's temporal ensembling plays at each row of whole stretches ``starts`` [N] from each
    row's chunk ``chunks`` [N, k, A] (what :class:`ChunkActor` plays step by step, computed at once):
    sum_j w_j chunks[t - j, j] / sum_j w_j over the chunks made j = 0 .. min(p, k - 1) steps before, p the row's
    step in its stretch, w_j = exp(-m (min(p, k - 1) - j)) (i = min(p, k - 1) - j counts from the oldest)."""
    c = np.asarray(chunks, np.float64)
    n, k, _ = c.shape
    p = positions(starts)
    num = np.zeros((n, c.shape[2]))
    den = np.zeros(n)
    rows = np.arange(n)
    for j in range(k):
        have = p >= j  # the chunk made j steps before this row belongs to the same stretch
        w = np.exp(-float(decay) * (np.minimum(p[have], k - 1) - j))
        num[have] += w[:, None] * c[rows[have] - j, j]
        den[have] += w
    return num / den[:, None]


# ----------------------------------------------------------------------------- playing


@torch.no_grad()
def played_means(policy: SequencePolicy, obs: np.ndarray | Tensor, starts: np.ndarray) -> np.ndarray:
    """[N, A]: the mean actions ``policy`` plays at every row of the stretches of ``obs`` [N, O] (``starts`` [N]
    bool), each played from its first row: the recurrent clone from a zero state reset every ``seq_len`` steps,
    the chunking one by temporal ensembling; what :class:`RecurrentActor` / :class:`ChunkActor` give step by
    step (tested), for whole data sets at once."""
    o = torch.as_tensor(np.asarray(obs, np.float32))
    first = _check_starts(starts)
    if isinstance(policy, ChunkGaussianPolicy):
        return temporal_ensemble(policy(o)[0].double().numpy(), first, policy.decay)
    # robomimic's rollout: windows of seq_len steps from each stretch's start, each from a zero state
    heads = np.flatnonzero(positions(first) % policy.seq_len == 0)
    rows, mask = window_rows(heads, segment_ends(first), policy.seq_len)
    mean = policy(o[torch.from_numpy(rows)])[0].double().numpy()
    out = np.empty((o.shape[0], policy.act_dim))
    out[rows[mask]] = mean[mask]
    return out


def _frozen(policy: Any) -> Any:
    """A copy of ``policy`` on the CPU for playing: evaluation mode, no gradients (later training leaves it)."""
    return copy.deepcopy(policy).cpu().eval().requires_grad_(False)


class _StepActor:
    """What both run-time actors share: the std of their actions, each row's step in its episode, episode starts."""

    def __init__(self, log_std: Tensor) -> None:
        self.std = np.exp(log_std.detach().cpu().numpy()).astype(np.float32)  # [A], for sampled actions
        self._steps: np.ndarray | None = None  # [B]: each row's steps since its episode began

    def start_episodes(self) -> None:
        """Every row begins a new episode at the next step (the copies were just reset)."""
        self._steps = None

    def restart(self, flags: np.ndarray | None) -> None:
        """The rows flagged in ``flags`` [B] bool begin a new episode at the next step (the others go on)."""
        if flags is not None and self._steps is not None and len(flags) == len(self._steps):
            self._clear(np.asarray(flags, bool))

    def _clear(self, rows: np.ndarray) -> None:
        assert self._steps is not None
        self._steps[rows] = 0

    def _begin(self, batch: int) -> bool:
        """Whether a fresh batch starts here (after :meth:`start_episodes`, or a batch of another size)."""
        if self._steps is None or self._steps.shape[0] != batch:
            self._steps = np.zeros(batch, np.int64)
            return True
        return False


class RecurrentActor(_StepActor):
    """Plays a :class:`RecurrentGaussianPolicy` on a batch of copies, one observation [B, O] per step.

    Each row's LSTM state is carried from step to step and set to zero at its episode's start and again every
    ``seq_len`` steps of the episode, as robomimic's ``BC_RNN.get_action`` does (``_rnn_counter % _rnn_horizon ==
    0``): the clone was trained on windows of ``seq_len`` steps from a zero state, so it only ever runs from states
    it was trained from (carried for a whole 1,000-step episode, the state would drift where no window took it).
    """

    def __init__(self, policy: RecurrentGaussianPolicy) -> None:
        super().__init__(policy.log_std)
        self.policy: RecurrentGaussianPolicy = _frozen(policy)
        self.seq_len = policy.seq_len
        self._state: list[tuple[Tensor, Tensor]] | None = None

    def start_episodes(self) -> None:
        super().start_episodes()
        self._state = None

    @torch.no_grad()
    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        o = torch.as_tensor(np.asarray(obs, np.float32))
        if self._begin(o.shape[0]):
            self._state = None  # zeros
        assert self._steps is not None
        state = self._state
        # robomimic: a zero state at each episode's start and every seq_len steps after it
        fresh = torch.from_numpy(self._steps % self.seq_len == 0)[None, :, None]
        if state is not None and bool(fresh.any()):
            state = [(torch.where(fresh, 0.0, h), torch.where(fresh, 0.0, c)) for h, c in state]
        mean, _, self._state = self.policy(o[:, None], state)
        self._steps += 1
        return mean[:, 0].numpy()


class ChunkActor(_StepActor):
    """Plays a :class:`ChunkGaussianPolicy` on a batch of copies, one observation [B, O] per step, by ACT's
    temporal ensembling: every step asks for a new chunk, and plays the mean of every chunk's prediction for
    that step weighted by :func:`chunk_weights` (exp(-m i), i = 0 the oldest chunk).

    Per row it keeps, for the next k steps, the weighted sum of the predictions made for them so far and the sum
    of their weights: O(B k A) memory, whatever k. A row's episode start forgets both."""

    def __init__(self, policy: ChunkGaussianPolicy) -> None:
        super().__init__(policy.log_std)
        self.policy: ChunkGaussianPolicy = _frozen(policy)
        self.k, self.decay = policy.chunk, policy.decay
        self._sum = np.zeros((0, self.k, policy.act_dim))  # [B, k, A]: sum_chunks w * prediction for step t + d
        self._weight = np.zeros((0, self.k))  # [B, k]: sum_chunks w for step t + d

    def _clear(self, rows: np.ndarray) -> None:
        super()._clear(rows)
        self._sum[rows] = 0.0
        self._weight[rows] = 0.0

    @torch.no_grad()
    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        o = torch.as_tensor(np.asarray(obs, np.float32))
        chunk = self.policy(o)[0].double().numpy()  # [B, k, A]: the predictions for steps t .. t + k - 1
        if self._begin(o.shape[0]):
            self._sum = np.zeros_like(chunk)
            self._weight = np.zeros(chunk.shape[:2])
        assert self._steps is not None
        w = chunk_weights(self._steps, self.k, self.decay)
        self._sum += w[..., None] * chunk
        self._weight += w
        act = self._sum[:, 0] / self._weight[:, 0, None]  # this step's ensemble: the oldest chunk's weight is 1
        # the next step's view: drop this step, open an empty slot for step t + k
        self._sum = np.concatenate([self._sum[:, 1:], np.zeros_like(self._sum[:, :1])], 1)
        self._weight = np.concatenate([self._weight[:, 1:], np.zeros_like(self._weight[:, :1])], 1)
        self._steps += 1
        return act.astype(np.float32)


def actor_for(net: nn.Module) -> Any:
    """The run-time actor of a clone: :class:`~uidil.nets.NumpyActor` (mlp), :class:`RecurrentActor` (rnn) or
    :class:`ChunkActor` (chunk); each has ``mean_action(obs [B, O]) -> [B, A]``, and the sequence ones
    ``start_episodes()`` and ``restart(flags)``."""
    if isinstance(net, RecurrentGaussianPolicy):
        return RecurrentActor(net)
    if isinstance(net, ChunkGaussianPolicy):
        return ChunkActor(net)
    if isinstance(net, GaussianPolicy):
        return NumpyActor(net)
    raise UidError(f"not a clone of uidil's: {type(net).__name__}")


# ----------------------------------------------------------------------------- training


def fit_sequence(
    policy: SequencePolicy,
    obs: np.ndarray,
    act: np.ndarray,
    starts: np.ndarray,
    *,
    steps: int,
    batch_size: int = 256,
    lr: float = 1e-3,
    weights: np.ndarray | None = None,
    seed: int = 0,
    callback: Callable[[int, dict[str, float]], None] | None = None,
    eval_every: int = 0,
    update_norm: bool = True,
    validation: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    obs_noise: float = 0.0,
) -> dict[str, float]:
    """Train a sequence clone in place by Adam on :func:`masked_nll`, as :func:`~uidil.algorithms.bc.fit_bc`
    trains a feed-forward one (the same loop: :func:`~uidil.algorithms.bc.minibatch_fit`).

    - ``obs`` [N, O], ``act`` [N, A] in episode order, ``starts`` [N] bool: True at each row that begins a stretch
      of consecutive steps of one episode (:func:`segment_starts`). No example crosses the end of a stretch.
    - Examples: one per row, its first. ``rnn``: the window of ``seq_len`` steps from that row, run from a zero
      state (as robomimic samples a sequence at every step of every demonstration); ``chunk``: that row's
      observation and the next ``chunk`` actions (as ACT samples a start step). Steps past the stretch's end are
      masked out. Minibatches of ``batch_size`` examples are drawn from a fresh permutation each epoch.
    - ``weights`` [N] (optional): each target step's weight, that of its row, rescaled to mean 1 over the data.
    - ``obs_noise``, ``update_norm``, ``callback``, ``eval_every``: as in ``fit_bc`` (the noise on every
      observation a minibatch holds).
    - ``validation`` = (obs [M, O], act [M, A], starts [M]): held-out stretches; the squared error of the mean
      actions the policy plays along them (:func:`played_means`) stops the training early, as in ``fit_bc``.

    Returns ``fit_bc``'s metrics.
    """
    check_budget(steps, batch_size, obs_noise)
    o_np, a_np = as_pairs(obs, act)
    n = o_np.shape[0]
    first = _check_starts(starts)
    if first.size != n:
        raise UidError(f"starts must have one flag per row ({n}), got {first.size}")
    ends = segment_ends(first)
    w = None if weights is None else torch.as_tensor(check_weights(weights, n), dtype=torch.float32)
    if update_norm and isinstance(norm := getattr(policy, "norm", None), RunningNorm):
        norm.update(o_np)
    o, a = torch.from_numpy(o_np), torch.from_numpy(a_np)
    noise_gen = torch.Generator().manual_seed(int(seed) + 1) if obs_noise > 0 else None
    noise_scale = obs_noise * o.std(0, keepdim=True) if obs_noise > 0 else None
    length = window_of(policy)

    def noisy(ob: Tensor) -> Tensor:
        if noise_scale is None:
            return ob
        return ob + noise_scale * torch.randn(ob.shape, generator=noise_gen)

    def batch_loss(idx: Tensor) -> Tensor:
        rows_np, mask_np = window_rows(idx.numpy(), ends, length)
        rows, mask = torch.from_numpy(rows_np), torch.from_numpy(mask_np)
        if isinstance(policy, RecurrentGaussianPolicy):
            mean, log_std, _ = policy(noisy(o[rows]))  # [B, L, A], each window from a zero state
        else:
            mean, log_std = policy(noisy(o[idx]))  # [B, k, A]: the chunk of the example's first row
        return masked_nll(mean, log_std, a[rows], mask, None if w is None else w[rows])

    val_error: Callable[[], float] | None = None
    if validation is not None:
        vo, va = as_pairs(validation[0], validation[1])
        vs = _check_starts(validation[2])
        if vs.size != vo.shape[0]:
            raise UidError(f"validation starts must have one flag per row ({vo.shape[0]}), got {vs.size}")

        def held_out_error() -> float:
            # the mean actions it plays along the held-out stretches: what the evaluation plays
            return float(((played_means(policy, vo, vs) - va) ** 2).sum(-1).mean())

        val_error = held_out_error

    return minibatch_fit(
        policy,
        n,
        batch_loss,
        steps=steps,
        batch_size=batch_size,
        lr=lr,
        seed=seed,
        val_error=val_error,
        callback=callback,
        eval_every=eval_every,
    )
