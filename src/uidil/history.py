"""A short observation history for policies: the current observation and the K before it, concatenated.

A policy that sees only the current observation cannot tell which way the arm was moving when the
observation holds no velocities (or noisy ones); robot-imitation work commonly gives the policy a few
past frames instead. Rows are ``[o_t, o_{t-1}, ..., o_{t-K}]`` (newest first); before an episode's first
observation the first one repeats, so the first row of an episode is ``[o_0, o_0, ..., o_0]``.

- :func:`stack_history`: the stacked rows of a set of episodes (for training on demonstrations);
- :class:`ObservationHistory`: each copy's last K observations, pushed one step at a time;
- :class:`HistoryActor`: wraps an actor of stacked rows (``mean_action`` on ``[B, (K+1) obs_dim]``) so it
  plays on plain observations, keeping each copy's last K. Whoever runs episodes calls
  :func:`start_episodes` right after resetting the copies (``uidil.envs.vector``'s evaluation and the
  video recorder do), which clears the history.

NumPy only, no torch: the API's :class:`uidil.api.Policy` and the evaluation both use it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from uidil.errors import UidError


def stack_history(obs: np.ndarray, bounds: Sequence[tuple[int, int]], k: int) -> np.ndarray:
    """Rows ``[o_t, o_{t-1}, ..., o_{t-k}]`` [N, (k+1) D] of ``obs`` [N, D] whose episodes are the row ranges
    ``bounds`` [(start, stop), ...] (covering every row); an episode's first observation repeats before it."""
    o = np.asarray(obs, np.float32)
    if o.ndim != 2:
        raise UidError(f"observations must be [N, obs_dim], got shape {o.shape}")
    if k < 0:
        raise UidError(f"the observation history must be >= 0 steps, got {k}")
    if k == 0:
        return o
    n, d = o.shape
    out = np.empty((n, (k + 1) * d), np.float32)
    covered = 0
    for lo, hi in bounds:
        t = np.arange(lo, hi)
        for j in range(k + 1):  # column block j holds o_{t-j}, clamped at the episode's first row
            out[lo:hi, j * d : (j + 1) * d] = o[np.maximum(t - j, lo)]
        covered += hi - lo
    if covered != n:
        raise UidError(f"the episodes cover {covered} of {n} rows")
    return out


class ObservationHistory:
    """Each copy's last ``k`` + 1 observations, newest first: :meth:`push` adds a step and returns the stacked rows."""

    def __init__(self, k: int) -> None:
        if k < 1:
            raise UidError(f"an observation history needs at least one past step, got {k}")
        self.k = int(k)
        self._hist: np.ndarray | None = None  # [B, k+1, D], newest first

    def start_episodes(self) -> None:
        """Forget the history: the next :meth:`push` starts every copy's episode."""
        self._hist = None

    def push(self, obs: np.ndarray, starts: np.ndarray | None = None) -> np.ndarray:
        """Push ``obs`` [B, D] onto the copies' histories and return their stacked rows [B, (k+1) D]; copies
        flagged in ``starts`` [B] bool (and all of them after :meth:`start_episodes`) begin a new episode."""
        o = np.asarray(obs, np.float32)
        if self._hist is None or self._hist.shape[0] != o.shape[0] or self._hist.shape[2] != o.shape[1]:
            self._hist = np.repeat(o[:, None, :], self.k + 1, axis=1)
        else:
            self._hist = np.concatenate([o[:, None, :], self._hist[:, :-1]], axis=1)
            if starts is not None:
                flags = np.asarray(starts, bool)
                self._hist[flags] = o[flags, None, :]  # a new episode: its first observation in every slot
        return self._hist.reshape(o.shape[0], -1)


class HistoryActor:
    """An actor on plain observations [B, D] built from ``inner``, an actor on stacked rows [B, (k+1) D].

    ``mean_action(obs)`` pushes ``obs`` onto an :class:`ObservationHistory` and asks ``inner`` for the stacked
    rows; the first call after :meth:`start_episodes` (or ever) fills the history with ``obs`` itself. ``act``
    (sampled actions, for rollouts) does the same with ``inner.act``.
    """

    def __init__(self, inner: Any, k: int) -> None:
        self.inner = inner
        self.history = ObservationHistory(k)

    def start_episodes(self) -> None:
        self.history.start_episodes()
        start_episodes(self.inner)  # an inner actor with a state of its own (a recurrent or chunking clone)

    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        return self.inner.mean_action(self.history.push(obs))

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        return self.inner.act(self.history.push(obs), rng)


def start_episodes(actor: Any) -> None:
    """Tell ``actor`` that its copies were just reset (a no-op for actors without a history)."""
    hook = getattr(actor, "start_episodes", None)
    if callable(hook):
        hook()
