"""(s, a) pairs as the learners see them, written once for training, scoring and analyses.

- :func:`clip_actions`: the demonstrated actions clipped to the task's action bounds, as the simulator ran
  them; every learner that fits actions (behavioural cloning, the scorers' clones, D-REX's and
  ``--init-policy bc``'s clones) fits those.
- :class:`PairView`: a discriminator's input, the observation columns it reads (``--disc-obs``,
  :func:`obs_columns`) beside the actions, clipped to the bounds or raw (``--disc-actions``); the online
  loop builds its pairs with it, and the ``discriminator`` scorer rebuilds a finished run's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from uidil.errors import UidError


def clip_actions(actions: np.ndarray, low: Any, high: Any) -> np.ndarray:
    """``actions`` [N, A] clipped to the action bounds ``low``, ``high`` ([A] or scalars), as a contiguous float32
    array: what the simulator received, and what the learners fit."""
    return np.ascontiguousarray(np.clip(actions, low, high), dtype=np.float32)


def obs_columns(text: str, obs_dim: int) -> np.ndarray | None:
    """``--disc-obs``: the sorted, distinct observation columns that ``text`` names (Python indices and
    slices, comma-separated: ``0:7,14,-3:``), or None for all of them (empty text)."""
    if not str(text).strip():
        return None
    cols: list[int] = []
    for part in str(text).replace(" ", "").split(","):
        if not part:
            continue
        try:
            bits = [int(b) if b else None for b in part.split(":")]
        except ValueError:
            bits = []
        if not 1 <= len(bits) <= 3 or (len(bits) == 1 and bits[0] is None):
            raise UidError(
                f"--disc-obs expects indices and slices such as 0:7,14 (of {obs_dim} observation columns), got {text!r}"
            )
        if len(bits) > 1:
            cols.extend(range(obs_dim)[slice(*bits)])
            continue
        i = int(bits[0])  # type: ignore[arg-type]
        if not -obs_dim <= i < obs_dim:
            raise UidError(f"--disc-obs {text}: column {i} is outside the {obs_dim} observation columns")
        cols.append(i % obs_dim)
    out = np.array(sorted(set(cols)), dtype=np.int64)
    if out.size == 0:
        raise UidError(f"--disc-obs {text!r} selects no observation column (of {obs_dim})")
    return out


@dataclass(frozen=True)
class PairView:
    """How a discriminator sees an (s, a) pair: ``cols`` [k], the observation columns it reads (None: all), and
    ``bounds`` (low [A], high [A]), float32, the action bounds its actions are clipped to (None: raw actions)."""

    cols: np.ndarray | None = None
    bounds: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def of(cls, cfg: Any, obs_dim: int, low: Any, high: Any) -> PairView:
        """The pairs of ``cfg``'s run (``disc_obs`` of ``obs_dim`` columns; ``disc_actions``: clipped to
        [``low``, ``high``] or raw)."""
        bounds = (np.asarray(low, np.float32), np.asarray(high, np.float32)) if cfg.disc_actions == "clip" else None
        return cls(obs_columns(cfg.disc_obs, obs_dim), bounds)

    def width(self, obs_dim: int) -> int:
        """The observation numbers of a pair (the discriminator's input is these and the actions)."""
        return obs_dim if self.cols is None else len(self.cols)

    def tensor(self, obs: np.ndarray, actions: np.ndarray, device: Any = None) -> torch.Tensor:
        """The pairs ``[B, k + A]`` (float32, on ``device``) of observations ``obs`` [B, O] and ``actions`` [B, A]."""
        if self.bounds is not None:
            actions = np.clip(actions, *self.bounds)
        if self.cols is not None:
            obs = obs[:, self.cols]
        return torch.as_tensor(np.concatenate([obs, actions], 1), dtype=torch.float32, device=device)
