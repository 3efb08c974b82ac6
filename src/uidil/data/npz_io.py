"""Demonstrations as a plain NumPy ``.npz`` archive (no dependency beyond NumPy).

Keys, one row per transition (N rows); the full description is in ``docs/formats.md``:

- ``obs`` [N, obs_dim] and ``acts`` [N, act_dim] (required, finite numbers);
- episode ends, one of: ``dones`` [N] (0/1, 1 on the last row of an episode), ``episode_ends``
  [E] (exclusive stop index of each episode, increasing, the last equal to N: the cumulative
  episode lengths, as in Diffusion Policy's replay buffers), or ``terminated`` and ``truncated``;
- optional ``terminated`` / ``truncated`` [N] (0/1): how each episode ended. Without them an episode
  as long as the task's ``max_episode_steps`` (1000 without a task) is truncated, a shorter one
  terminated, as for the UID authors' files;
- optional ``rewards`` [N]; ``sources`` [N] (int or str label of each row's demonstrator) and
  ``source_names`` [S] (str: the names that int labels index, or the order of str labels);
- optional ``next_obs`` [N, obs_dim] and ``next_known`` [N] (0/1). Without ``next_obs`` the next
  observation is the next row's within an episode and unknown at an episode's end;
- optional ``task`` (str) and ``metadata`` (JSON text), 0-dimensional.

:func:`export_npz` writes every key, so that :func:`import_npz` gives the same set back.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from uidil.data.demos import UNLABELED, Demonstrations
from uidil.errors import UidError
from uidil.fileio import atomic_path

PathLike = str | os.PathLike[str]
DEFAULT_MAX_EPISODE_STEPS = 1000
KNOWN_KEYS = (
    "obs",
    "acts",
    "dones",
    "episode_ends",
    "terminated",
    "truncated",
    "rewards",
    "sources",
    "source_names",
    "next_obs",
    "next_known",
    "task",
    "metadata",
)


def _read(path: Path) -> dict[str, np.ndarray]:
    if not path.exists():
        raise UidError(f"demonstration file {path} does not exist")
    if path.is_dir():
        raise UidError(f"{path} is a folder, not an .npz file")
    try:
        archive = np.load(path, allow_pickle=False)
        if not isinstance(archive, np.lib.npyio.NpzFile):
            raise UidError(
                f"{path} holds a single array, not an .npz archive of named arrays "
                f"(write one with numpy.savez(path, obs=..., acts=..., dones=...))"
            )
        with archive:
            return {key: archive[key] for key in archive.files}
    except UidError:
        raise
    except ValueError as exc:
        if "Object arrays" in str(exc):
            raise UidError(
                f"{path} holds Python objects (object arrays), which uidil does not load: "
                f"save numbers and strings only (labels as a str or int array)"
            ) from None
        raise UidError(
            f"{path} is corrupt or not an .npz file (neither a zip archive of arrays nor a NumPy file)"
        ) from None
    except (OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        what = "empty" if path.stat().st_size == 0 else "corrupt or not an .npz file"
        raise UidError(f"{path} is {what} ({type(exc).__name__}: {exc})") from None


def _numbers(path: Path, data: dict[str, np.ndarray], key: str, ndim: int, n: int | None) -> np.ndarray:
    arr = data[key]
    if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_):
        raise UidError(f"{path}: {key} must hold numbers, got dtype {arr.dtype}")
    if arr.ndim != ndim:
        raise UidError(f"{path}: {key} must have {ndim} dimension(s), got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise UidError(f"{path}: {key} has {arr.shape[0]} rows but obs has {n}")
    bad = ~np.isfinite(arr.astype(np.float64))
    if bad.any():
        row = int(np.argwhere(bad)[0][0])
        raise UidError(
            f"{path}: {key} has a non-finite value ({arr.flat[np.flatnonzero(bad)[0]]}) at row {row}; "
            f"remove or fix that transition"
        )
    return arr


def _flags(path: Path, data: dict[str, np.ndarray], key: str, n: int) -> np.ndarray:
    arr = _numbers(path, data, key, 1, n)
    if not np.isin(arr, (0, 1)).all():
        raise UidError(f"{path}: {key} must hold 0/1 (or booleans), got values {np.unique(arr)[:5]}")
    return arr.astype(bool)


def _ends(path: Path, data: dict[str, np.ndarray], n: int) -> np.ndarray:
    """[N] bool: the row ends an episode."""
    if "dones" in data:
        dones = _flags(path, data, "dones", n)
    elif "episode_ends" in data:
        stops = _numbers(path, data, "episode_ends", 1, None)
        if stops.size == 0 or not np.issubdtype(stops.dtype, np.integer):
            raise UidError(
                f"{path}: episode_ends must be a non-empty array of integers, got {stops.dtype} {stops.shape}"
            )
        if (np.diff(stops) <= 0).any() or stops[0] <= 0 or stops[-1] != n:
            raise UidError(
                f"{path}: episode_ends must be increasing exclusive stops with the last equal to the "
                f"number of rows {n}, got {stops[:5].tolist()}{' ...' if stops.size > 5 else ''} "
                f"ending in {int(stops[-1])}"
            )
        dones = np.zeros(n, bool)
        dones[stops - 1] = True
    else:
        dones = _flags(path, data, "terminated", n) | _flags(path, data, "truncated", n)
    if not dones[-1]:
        raise UidError(f"{path}: the last row ({n - 1}) must end an episode (dones / episode_ends)")
    return dones


def _how_ended(
    path: Path, data: dict[str, np.ndarray], dones: np.ndarray, max_steps: int
) -> tuple[np.ndarray, np.ndarray]:
    n = dones.size
    if "terminated" in data or "truncated" in data:
        if not ("terminated" in data and "truncated" in data):
            raise UidError(f"{path}: terminated and truncated must be given together")
        term, trunc = _flags(path, data, "terminated", n), _flags(path, data, "truncated", n)
        if ((term | trunc) != dones).any():
            row = int(np.flatnonzero((term | trunc) != dones)[0])
            raise UidError(f"{path}: terminated | truncated disagrees with the episode ends at row {row}")
        return term, trunc
    stops = np.flatnonzero(dones) + 1
    lengths = np.diff(np.concatenate([[0], stops]))
    trunc = np.zeros(n, bool)
    trunc[stops - 1] = lengths >= max_steps
    return dones & ~trunc, trunc


def _sources(path: Path, data: dict[str, np.ndarray], n: int) -> tuple[np.ndarray, tuple[str, ...]]:
    names = None
    if "source_names" in data:
        raw = data["source_names"]
        if raw.ndim != 1 or raw.dtype.kind not in "US":
            raise UidError(f"{path}: source_names must be a 1-D array of strings, got {raw.dtype} {raw.shape}")
        names = tuple(str(s) for s in raw.astype(str))
    if "sources" not in data:
        return np.zeros(n, np.int64), names or (UNLABELED,)
    labels = data["sources"]
    if labels.shape != (n,):
        raise UidError(f"{path}: sources must have shape ({n},) (one label per row), got {labels.shape}")
    if labels.dtype.kind in "US":
        labels = labels.astype(str)
        found = list(dict.fromkeys(labels.tolist()))
        names = names or tuple(found)
        missing = [s for s in found if s not in names]
        if missing:
            raise UidError(f"{path}: sources holds label(s) {missing[:5]} that are not in source_names {list(names)}")
        index = {s: i for i, s in enumerate(names)}
        return np.array([index[s] for s in labels.tolist()], np.int64), names
    if not np.issubdtype(labels.dtype, np.integer):
        raise UidError(f"{path}: sources must hold int or str labels, got dtype {labels.dtype}")
    if names is None:  # int labels without names: each distinct label is a source named after it
        found = np.unique(labels)
        return np.searchsorted(found, labels).astype(np.int64), tuple(str(int(v)) for v in found)
    bad = np.flatnonzero((labels < 0) | (labels >= len(names)))
    if bad.size:
        raise UidError(
            f"{path}: sources label {int(labels[bad[0]])} at row {int(bad[0])} does not index "
            f"source_names ({len(names)} names)"
        )
    return labels.astype(np.int64), names


def _next(path: Path, data: dict[str, np.ndarray], obs: np.ndarray, dones: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if "next_obs" in data:
        nxt = _numbers(path, data, "next_obs", 2, obs.shape[0])
        if nxt.shape != obs.shape:
            raise UidError(f"{path}: next_obs has shape {nxt.shape} but obs has {obs.shape}")
        known = _flags(path, data, "next_known", obs.shape[0]) if "next_known" in data else np.ones(obs.shape[0], bool)
        return np.where(known[:, None], nxt, obs), known
    if "next_known" in data:
        raise UidError(f"{path}: next_known is given without next_obs; add next_obs or drop next_known")
    nxt = obs.copy()
    nxt[:-1] = obs[1:]
    nxt[dones] = obs[dones]
    return nxt, ~dones


def _text(path: Path, data: dict[str, np.ndarray], key: str) -> str | None:
    if key not in data:
        return None
    value = data[key]
    if value.shape != () or value.dtype.kind not in "US":
        raise UidError(f"{path}: {key} must be a single string, got {value.dtype} {value.shape}")
    return str(value)


def import_npz(path: PathLike, *, task: str | None = None) -> Demonstrations:
    """Read an ``.npz`` archive with the keys described in this module's docstring.

    ``task`` names the task the transitions come from (its ``max_episode_steps`` decides which
    episode ends are time limits when the file has no ``terminated`` / ``truncated``); it must agree
    with the file's own ``task`` key when the file has one.
    """
    path = Path(path)
    data = _read(path)
    missing = [k for k in ("obs", "acts") if k not in data]
    if not any(k in data for k in ("dones", "episode_ends")) and not {"terminated", "truncated"} <= data.keys():
        missing.append("dones (or episode_ends)")
    if missing:
        raise UidError(
            f"{path} is missing key(s) {', '.join(missing)}; keys present: "
            f"{', '.join(sorted(data)) or 'none'} (see docs/formats.md for the .npz keys)"
        )
    obs = _numbers(path, data, "obs", 2, None)
    n = obs.shape[0]
    if n == 0:
        raise UidError(f"{path}: obs has no rows; a demonstration set needs at least one transition")
    acts = _numbers(path, data, "acts", 2, n)
    file_task = _text(path, data, "task")
    if task is not None and file_task is not None and task != file_task:
        raise UidError(f"{path} was recorded on task {file_task}, not {task}; drop --task or pass --task {file_task}")
    task = task or file_task
    metadata = _metadata(path, data)
    max_steps = DEFAULT_MAX_EPISODE_STEPS
    if task is not None:
        max_steps = _task_limit(task, metadata.get("env_kwargs"), obs.shape[1], acts.shape[1], path)
    dones = _ends(path, data, n)
    term, trunc = _how_ended(path, data, dones, max_steps)
    nxt, known = _next(path, data, obs, dones)
    rewards = _numbers(path, data, "rewards", 1, n) if "rewards" in data else None
    source, names = _sources(path, data, n)
    unknown = sorted(set(data) - set(KNOWN_KEYS))
    metadata["importer"] = {
        "format": "npz",
        "file": str(path.resolve()),
        "max_episode_steps": max_steps,
        "ignored_keys": unknown,
        "before": metadata.get("importer"),
    }
    metadata["task"] = task
    metadata.setdefault("env_kwargs", {})
    try:
        return Demonstrations(
            observations=obs,
            actions=acts,
            next_observations=nxt,
            next_known=known,
            terminated=term,
            truncated=trunc,
            rewards=rewards,
            source=source,
            source_names=names,
            task=task,
            metadata=metadata,
        )
    except UidError as exc:
        raise UidError(f"{path}: {exc}") from exc


def _metadata(path: Path, data: dict[str, np.ndarray]) -> dict[str, Any]:
    text = _text(path, data, "metadata")
    if text is None:
        return {}
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UidError(f"{path}: metadata is not JSON text ({exc})") from None
    if not isinstance(meta, dict):
        raise UidError(f"{path}: metadata must be a JSON object, got {type(meta).__name__}")
    return meta


def _task_limit(task: str, env_kwargs: Any, obs_dim: int, act_dim: int, path: Path) -> int:
    from uidil.envs.registry import TASKS, check_fits, task_spec

    if task not in TASKS:  # a task uidil cannot build: kept as a name, sizes unchecked
        return DEFAULT_MAX_EPISODE_STEPS
    spec = task_spec(task, env_kwargs if isinstance(env_kwargs, dict) else None)
    check_fits(spec, obs_dim, act_dim, what=f"demonstrations in {path}")
    return spec.max_episode_steps


def export_npz(demos: Demonstrations, path: PathLike, overwrite: bool = False) -> Path:
    """Write ``demos`` to ``path`` (an ``.npz`` archive with every key of this module) atomically."""
    path = Path(path)
    if path.is_dir():
        raise UidError(f"{path} is a folder, not a file; give a file name such as {path / 'demos.npz'}")
    if path.exists() and not overwrite:
        raise UidError(f"{path} already exists; pass overwrite=True (--overwrite) to replace it")
    arrays: dict[str, np.ndarray] = {
        "obs": demos.observations,
        "acts": demos.actions,
        "next_obs": demos.next_observations,
        "next_known": demos.next_known,
        "dones": demos.dones,
        "terminated": demos.terminated,
        "truncated": demos.truncated,
        "sources": np.asarray(demos.source_names)[demos.source],
        "source_names": np.asarray(demos.source_names),
        "metadata": np.asarray(json.dumps(demos.metadata)),
    }
    if demos.rewards is not None:
        arrays["rewards"] = demos.rewards
    if demos.task is not None:
        arrays["task"] = np.asarray(demos.task)
    try:
        with atomic_path(path) as tmp, open(tmp, "wb") as f:  # a file object: savez adds no ".npz"
            np.savez_compressed(f, **arrays)
    except OSError as exc:
        raise UidError(f"cannot write {path}: {exc.strerror or exc}; choose another --out") from None
    return path
