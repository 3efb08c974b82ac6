"""A set of demonstration transitions that checks itself when built.

Rows are transitions in episode order: an episode is a maximal run of rows ending at a row with
``terminated`` or ``truncated``. ``source`` and ``rewards`` are *hidden labels* (which demonstrator
produced a row, and how good it was): they are kept for reports and evaluation only. Training code
must call :meth:`Demonstrations.without_labels` and learn from that copy.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, cast

import numpy as np

from uidil.errors import UidError

UNLABELED = "unlabeled"
#: metadata entries that reveal demonstration quality (file names, noise levels, returns per source)
LABEL_METADATA = ("sources", "quality", "collection", "mixing")


def _floats(name: str, value: Any, ndim: int) -> np.ndarray:
    raw = np.asarray(value)
    if raw.dtype.kind not in "biuf":  # bytes, strings, objects: not numbers (a bool array is 0/1)
        raise UidError(
            f"{name} must be numbers, got an array of {raw.dtype} (e.g. {raw.flat[0]!r:.40})"
            if raw.size
            else f"{name} must be numbers, got an empty array of {raw.dtype}"
        )
    arr = np.ascontiguousarray(raw, dtype=np.float32)
    if arr.ndim != ndim:
        raise UidError(f"{name} must have {ndim} dimension(s), got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        row = int(np.argwhere(bad)[0][0])
        raise UidError(f"{name} has a non-finite value ({arr.flat[np.flatnonzero(bad)[0]]}) at row {row}")
    return arr


def _bools(name: str, value: Any, n: int) -> np.ndarray:
    arr = np.asarray(value)
    if arr.shape != (n,):
        raise UidError(f"{name} must have shape ({n},), got {arr.shape}")
    if arr.dtype != np.bool_:
        if not np.isin(arr, (0, 1)).all():
            raise UidError(f"{name} must hold booleans (0/1), got values {np.unique(arr)[:5]}")
        arr = arr.astype(np.bool_)
    return np.ascontiguousarray(arr)


@dataclass(frozen=True, eq=False)
class Demonstrations:
    """Transitions of one or more demonstrators (N rows; treat the arrays as read-only).

    - ``observations`` [N, obs_dim] float32, ``actions`` [N, act_dim] float32 (as stored, unclipped),
      ``next_observations`` [N, obs_dim] float32.
    - ``next_known`` [N] bool: False where the next observation was not recorded (then
      ``next_observations`` holds a copy of the observation).
    - ``terminated`` [N] bool: the episode truly terminated at this row; ``truncated`` [N] bool: it hit
      a time limit or the data was cut here. Never both; the last row ends an episode.
    - ``rewards`` [N] float32 or None (hidden label); ``source`` [N] int64 index into
      ``source_names`` (hidden label).
    - ``task``: the task name when known; ``metadata``: a JSON-serialisable dict (importer info,
      env kwargs, ``"sources"``: per-source info keyed by source name).
    """

    observations: np.ndarray
    actions: np.ndarray
    next_observations: np.ndarray
    next_known: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    rewards: np.ndarray | None = None
    source: np.ndarray | None = None
    source_names: tuple[str, ...] = (UNLABELED,)
    task: str | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        put = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen)
        obs = _floats("observations", self.observations, 2)
        n = obs.shape[0]
        if n == 0:
            raise UidError("a demonstration set needs at least one transition, got 0")
        put("observations", obs)
        act = _floats("actions", self.actions, 2)
        if act.shape[0] != n:
            raise UidError(f"actions has {act.shape[0]} rows but observations has {n}")
        put("actions", act)
        nxt = _floats("next_observations", self.next_observations, 2)
        if nxt.shape != obs.shape:
            raise UidError(f"next_observations has shape {nxt.shape}, observations {obs.shape}")
        put("next_observations", nxt)
        for name in ("next_known", "terminated", "truncated"):
            put(name, _bools(name, getattr(self, name), n))
        both = np.flatnonzero(self.terminated & self.truncated)
        if both.size:
            raise UidError(f"row {int(both[0])} is both terminated and truncated")
        if not (self.terminated[-1] or self.truncated[-1]):
            raise UidError(f"the last row ({n - 1}) must end an episode (terminated or truncated)")
        if self.rewards is not None:
            rew = _floats("rewards", self.rewards, 1)
            if rew.shape != (n,):
                raise UidError(f"rewards must have shape ({n},), got {rew.shape}")
            put("rewards", rew)
        names = tuple(str(s) for s in self.source_names)
        if not names or len(set(names)) != len(names):
            raise UidError(f"source_names must be non-empty and unique, got {names}")
        put("source_names", names)
        src = np.zeros(n, np.int64) if self.source is None else np.asarray(self.source)
        if src.shape != (n,) or not np.issubdtype(src.dtype, np.integer):
            raise UidError(f"source must be {n} integers, got shape {src.shape} dtype {src.dtype}")
        bad = np.flatnonzero((src < 0) | (src >= len(names)))
        if bad.size:
            raise UidError(
                f"source index {int(src[bad[0]])} at row {int(bad[0])} is out of range for {len(names)} source name(s)"
            )
        put("source", np.ascontiguousarray(src, dtype=np.int64))
        try:
            json.dumps(self.metadata)
        except (TypeError, ValueError) as exc:
            raise UidError(f"metadata must be JSON-serialisable: {exc}") from exc

    @classmethod
    def from_arrays(
        cls,
        observations: Any,
        actions: Any,
        *,
        task: str | None,
        sources: Sequence[Any] | np.ndarray | None = None,
        episode_ends: Sequence[int] | np.ndarray | None = None,
        rewards: Any = None,
        terminated: Sequence[bool] | np.ndarray | None = None,
        metadata: dict[str, Any] | None = None,
    ) -> Demonstrations:
        """A set from plain arrays, rows in episode order.

        - ``observations`` [N, obs_dim], ``actions`` [N, act_dim];
        - ``episode_ends``: the row index of the last transition of each episode (default: one
          episode of all N rows); the next observation of a row is the following row inside its
          episode and unknown at an episode's end;
        - ``sources``: one label per row (any hashable: names or numbers), which demonstrator made
          it; a hidden label, for analyses only (default: one unlabeled source);
        - ``rewards`` [N] (optional, hidden); ``terminated``: one flag per episode, True where it
          truly ended (default: every episode was cut by a time limit);
        - ``task``: the task the demonstrations were recorded on (checked against a run's task).
        """
        obs = _floats("observations", observations, 2)
        n = obs.shape[0]
        if n == 0:
            raise UidError("a demonstration set needs at least one transition, got 0")
        ends = np.asarray([n - 1] if episode_ends is None else episode_ends)
        if ends.ndim != 1 or ends.size == 0 or not np.issubdtype(ends.dtype, np.integer):
            raise UidError(f"episode_ends must be a non-empty list of row indices, got {ends!r}")
        if np.any(np.diff(ends) <= 0) or ends[0] < 0 or ends[-1] != n - 1:
            raise UidError(
                f"episode_ends must increase strictly and end with the last row ({n - 1}), got "
                f"{ends.tolist()[:5]}{'...' if ends.size > 5 else ''} ending at {int(ends[-1])}"
            )
        end = np.zeros(n, bool)
        end[ends] = True
        term_ep = np.zeros(ends.size, bool) if terminated is None else np.asarray(terminated, dtype=bool)
        if term_ep.shape != (ends.size,):
            raise UidError(f"terminated must have one flag per episode ({ends.size}), got shape {term_ep.shape}")
        term = np.zeros(n, bool)
        term[ends] = term_ep
        nxt = obs.copy()
        nxt[:-1][~end[:-1]] = obs[1:][~end[:-1]]
        names: tuple[str, ...] = (UNLABELED,)
        src = None
        if sources is not None:
            labels = np.asarray(sources)
            if labels.shape != (n,):
                raise UidError(f"sources must have one label per row ({n}), got shape {labels.shape}")
            uniq, first, src = np.unique(labels, return_index=True, return_inverse=True)
            order = np.argsort(first)  # sources numbered in order of first appearance
            rank = np.empty_like(order)
            rank[order] = np.arange(order.size)
            names = tuple(str(u) for u in uniq[order])
            src = rank[src.reshape(-1)].astype(np.int64)
        return cls(
            observations=obs,
            actions=actions,
            next_observations=nxt,
            next_known=~end,
            terminated=term,
            truncated=end & ~term,
            rewards=rewards,
            source=src,
            source_names=names,
            task=task,
            metadata=dict(metadata or {}),
        )

    # --- sizes and episodes -------------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of transitions."""
        return int(self.observations.shape[0])

    @property
    def obs_dim(self) -> int:
        return int(self.observations.shape[1])

    @property
    def act_dim(self) -> int:
        return int(self.actions.shape[1])

    @property
    def dones(self) -> np.ndarray:
        """[N] bool: the row ends an episode (terminated or truncated)."""
        return self.terminated | self.truncated

    def episode_bounds(self) -> list[tuple[int, int]]:
        """``(start, stop)`` row ranges of the episodes, in order."""
        stops = np.flatnonzero(self.dones) + 1
        starts = np.concatenate([[0], stops[:-1]])
        return [(int(a), int(b)) for a, b in zip(starts, stops)]

    def episode_sources(self) -> np.ndarray:
        """Source index of each episode (that of its last row); a hidden label."""
        source = cast(np.ndarray, self.source)  # __post_init__ sets it (zeros when None was given)
        return source[np.flatnonzero(self.dones)]

    def episode_returns(self) -> np.ndarray:
        """Sum of rewards of each episode (float64); needs rewards."""
        if self.rewards is None:
            raise UidError("these demonstrations carry no rewards, so episode returns are unknown")
        csum = np.concatenate([[0.0], np.cumsum(self.rewards, dtype=np.float64)])
        return np.array([csum[b] - csum[a] for a, b in self.episode_bounds()])

    # --- subsets and merging ------------------------------------------------------------------

    def select(self, rows: np.ndarray | Sequence[int] | Sequence[bool]) -> Demonstrations:
        """Rows by index or boolean mask. Where a kept row's next row is not kept, the episode is
        marked truncated there (the transition itself, with its next observation, is kept)."""
        rows = np.asarray(rows)
        if rows.dtype == np.bool_:
            if rows.shape != (self.n,):
                raise UidError(f"a selection mask must have shape ({self.n},), got {rows.shape}")
            rows = np.flatnonzero(rows)
        if rows.size == 0:
            raise UidError("the selection is empty; a demonstration set needs at least one transition")
        if rows.ndim != 1 or not np.issubdtype(rows.dtype, np.integer):
            raise UidError(
                f"select expects a 1-D array of row indices or a boolean mask, got {rows.dtype} {rows.shape}"
            )
        if rows.min() < -self.n or rows.max() >= self.n:
            raise UidError(f"row index out of range for {self.n} transitions")
        rows = rows % self.n
        source = cast(np.ndarray, self.source)  # __post_init__ sets it (zeros when None was given)
        cut = np.append(rows[1:] != rows[:-1] + 1, True) & ~self.dones[rows]
        return replace(
            self,
            observations=self.observations[rows],
            actions=self.actions[rows],
            next_observations=self.next_observations[rows],
            next_known=self.next_known[rows],
            terminated=self.terminated[rows],
            truncated=self.truncated[rows] | cut,
            rewards=None if self.rewards is None else self.rewards[rows],
            source=source[rows],
        )

    @classmethod
    def concatenate(cls, parts: Sequence[Demonstrations]) -> Demonstrations:
        """Rows of all parts in order. Source names are merged by name; rewards are kept only if
        every part has them; tasks must agree; metadata keys come from the first part that has
        them, except ``"sources"`` whose entries are merged."""
        parts = list(parts)
        if not parts:
            raise UidError("nothing to concatenate: no demonstration sets given")
        tasks = {p.task for p in parts if p.task is not None}
        if len(tasks) > 1:
            raise UidError(f"cannot concatenate demonstrations of different tasks: {sorted(tasks)}")
        names: list[str] = []
        for p in parts:
            names += [s for s in p.source_names if s not in names]
        index = {s: i for i, s in enumerate(names)}
        source = [np.array([index[s] for s in p.source_names], np.int64)[p.source] for p in parts]
        meta: dict[str, Any] = {}
        for p in parts:
            for key, value in p.metadata.items():
                if key == "sources":
                    meta.setdefault("sources", {}).update(value)
                else:
                    meta.setdefault(key, value)
        cat = lambda attr: np.concatenate([getattr(p, attr) for p in parts])  # noqa: E731
        return cls(
            observations=cat("observations"),
            actions=cat("actions"),
            next_observations=cat("next_observations"),
            next_known=cat("next_known"),
            terminated=cat("terminated"),
            truncated=cat("truncated"),
            rewards=cat("rewards") if all(p.rewards is not None for p in parts) else None,
            source=np.concatenate(source),
            source_names=tuple(names),
            task=tasks.pop() if tasks else None,
            metadata=meta,
        )

    def without_labels(self) -> Demonstrations:  # noqa: D401
        """The copy learners train on: one source ``"unlabeled"``, no rewards, no per-source info."""
        return replace(
            self,
            rewards=None,
            source=np.zeros(self.n, np.int64),
            source_names=(UNLABELED,),
            metadata={k: v for k, v in self.metadata.items() if k not in LABEL_METADATA},
        )

    # --- reports ------------------------------------------------------------------------------

    def source_table(self) -> list[dict[str, Any]]:
        """Per source: name, transitions, episodes, mean/min/max episode return (None without rewards
        or episodes). An episode counts for the source of its last row."""
        ep_src = self.episode_sources()
        returns = self.episode_returns() if self.rewards is not None else None
        source = cast(np.ndarray, self.source)  # __post_init__ sets it (zeros when None was given)
        table = []
        for i, name in enumerate(self.source_names):
            r = None if returns is None else returns[ep_src == i]
            if r is not None and r.size == 0:
                r = None
            table.append(
                {
                    "name": name,
                    "transitions": int((source == i).sum()),
                    "episodes": int((ep_src == i).sum()),
                    "mean_return": float(r.mean()) if r is not None else None,
                    "min_return": float(r.min()) if r is not None else None,
                    "max_return": float(r.max()) if r is not None else None,
                }
            )
        return table

    def __repr__(self) -> str:
        return (
            f"Demonstrations(n={self.n}, obs_dim={self.obs_dim}, act_dim={self.act_dim}, "
            f"episodes={len(self.episode_bounds())}, sources={len(self.source_names)}, task={self.task!r})"
        )


def check_one_sequence_per_episode(demos: Demonstrations, target: str) -> None:
    """Refuse (:class:`UidError`) what a format that stores each episode as one observation sequence with one
    source (Minari, LeRobot: ``target``) cannot hold: a next observation that differs from the following row's
    observation inside an episode, or an episode that mixes sources."""
    inner = np.flatnonzero(~demos.dones & demos.next_known)
    differ = np.flatnonzero((demos.next_observations[inner] != demos.observations[inner + 1]).any(axis=1))
    if differ.size:
        row = int(inner[differ[0]])
        raise UidError(
            f"row {row}'s next observation differs from row {row + 1}'s observation in the same episode; "
            f"a {target} episode holds one observation sequence and cannot keep both: export to uidil's "
            f"HDF5 format or to .npz instead"
        )
    source = cast(np.ndarray, demos.source)  # __post_init__ always sets source
    for a, b in demos.episode_bounds():
        if (source[a:b] != source[a]).any():
            found = sorted({demos.source_names[i] for i in source[a:b]})
            raise UidError(
                f"the episode at rows {a}-{b - 1} mixes sources {found}; a {target} episode keeps one source: "
                f"split the episode (mark a truncation where the source changes) first"
            )
