"""Choosing among cloned policies without rewards or labels: the clone whose rollouts' states lie nearest the
best-scoring demonstrations' states (``bc-select``, docs/methods/bc-select.md).

A clone of a few thousand pairs either holds the demonstrators' gait or drifts off it (on Walker2d a clone
of the same data walks, about 4,000, or falls within 300 steps, depending on its seed alone). Which one
it is shows in the states it visits, without any reward: the drifting clone leaves the demonstrations'
states. For each candidate policy pi_c, E rollouts s_0 .. s_{T_e - 1} (mean action) give

    C(pi_c) = (1 / (E H)) sum_e [ sum_{t < T_e} min(d(s_t), d_max) + (H - T_e) d_max ],
    d(s) = min_j || (s - x_j) / sigma ||_2,

the occupancy distance to the reference states x_j (the best-scoring episodes, ``keep_share`` of the set;
sigma the std of every demonstration state, per dimension), with H the task's time limit. An episode that
ends before H has left the demonstrations for good (on HalfCheetah no demonstration ends early; on Walker2d
and Hopper the best-scoring episodes rarely do, though some do: the authors' Walker2d D1 optimal source
falls at step 833, and noisier sources fall more often): its remaining H - T_e steps
sit in an absorbing state no demonstration visits, at the largest distance d_max (the absorbing-state view
of Kostrikov et al., ICLR 2019); d_max is the largest d of any candidate's visited state, so C is in
[0, d_max]. The candidate with the smallest C is chosen (:func:`choose`). No reward, source or label is
read; the rollouts' returns are recorded beside C for analysis only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from uidil.errors import UidError

_CHUNK = 2048
#: the largest distance block (query rows x reference rows) one step of :func:`nearest_distances` holds: 2^25
#: float64 distances, 256 MiB, whatever the number of reference states (a million-transition set's quarter is
#: 250,000 of them)
_BLOCK = 1 << 25


def state_scale(states: np.ndarray) -> np.ndarray:
    """Per-dimension std of the demonstration states ``[N, O]``, floored at 1e-6 (a dimension constant in
    the demonstrations makes any change in it far)."""
    s = np.asarray(states, np.float64)
    if s.ndim != 2 or s.shape[0] == 0:
        raise UidError(f"states must be a non-empty [N, obs_dim] array, got shape {s.shape}")
    return np.maximum(s.std(0), 1e-6)


def nearest_distances(states: np.ndarray, reference: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """d(s) = min_j ||(s - x_j) / scale|| for every row s of ``states`` [M, O] over ``reference`` [R, O]; [M]."""
    s = np.asarray(states, np.float64)
    r = np.asarray(reference, np.float64)
    if s.ndim != 2 or r.ndim != 2 or s.shape[1] != r.shape[1] or r.shape[0] == 0 or scale.shape != (r.shape[1],):
        raise UidError(
            f"states [M, O] and a non-empty reference [R, O] with scale [O] are needed, got "
            f"{s.shape}, {r.shape}, {np.shape(scale)}"
        )
    ref = torch.from_numpy(r / scale)
    out = np.empty(s.shape[0], np.float64)
    rows = max(1, min(_CHUNK, _BLOCK // r.shape[0]))  # memory bounded: rows x R distances at a time
    for lo in range(0, s.shape[0], rows):
        q = torch.from_numpy(s[lo : lo + rows] / scale)
        out[lo : lo + rows] = torch.cdist(q, ref).min(1).values.numpy()
    return out


def occupancy_distance(distances: Sequence[np.ndarray], horizon: int, d_max: float) -> float:
    """C of one candidate: ``distances[e]`` [T_e] the d of episode e's visited states, each capped at
    ``d_max``, and the H - T_e steps the episode did not reach at ``d_max``; the mean over E x H slots."""
    if not distances:
        raise UidError("occupancy_distance needs at least one episode")
    if horizon < 1 or not np.isfinite(d_max) or d_max < 0:
        raise UidError(f"horizon must be >= 1 and d_max finite and >= 0, got {horizon}, {d_max}")
    total = 0.0
    for d in distances:
        t = len(d)
        if t > horizon:
            raise UidError(f"an episode of {t} states is longer than the horizon {horizon}")
        total += float(np.minimum(d, d_max).sum()) + (horizon - t) * d_max
    return total / (len(distances) * horizon)


def choose(criteria: Sequence[float]) -> int:
    """The index of the smallest criterion (the first on ties)."""
    c = np.asarray(criteria, np.float64)
    if c.size == 0 or not np.isfinite(c).all():
        raise UidError(f"the candidates' criteria must be finite and at least one, got {list(c)}")
    return int(np.argmin(c))
