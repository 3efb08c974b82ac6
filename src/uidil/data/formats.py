"""Reading and writing demonstrations: uidil's own HDF5 format and the UID authors' files.

Nothing here knows a task (:mod:`uidil.data.uid_h5` imports the UID authors' files for one), so that the
task adapters below :mod:`uidil.envs.registry` can read demonstration files (``robosuite/NutAssemblyRound``'s
start states) without an import circle.

Own format: one HDF5 file with root attributes ``schema = "uidil.demonstrations"``,
``schema_version = 1``, ``metadata`` (JSON text) and ``task`` (absent when unknown), and one dataset
per array of :class:`~uidil.data.demos.Demonstrations` plus ``source_names``. ``uid demos score`` adds
a group ``scores/<scorer>`` with datasets ``transition`` [N] and ``episode`` [E] (analysis columns:
:func:`save_scores`, :func:`load_scores`; :func:`load` does not read them, so learners never do).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from uidil.data.demos import Demonstrations
from uidil.errors import UidError
from uidil.fileio import atomic_path

SCHEMA = "uidil.demonstrations"
SCHEMA_VERSION = 1
ARRAYS = ("observations", "actions", "next_observations", "next_known", "terminated", "truncated", "source")
UID_KEYS = ("expert_states", "expert_actions", "expert_masks", "expert_rewards", "expert_source_path")
DEFAULT_MAX_EPISODE_STEPS = 1000

PathLike = str | os.PathLike[str]


def _write(f: h5py.File, demos: Demonstrations) -> None:
    f.attrs["schema"] = SCHEMA
    f.attrs["schema_version"] = SCHEMA_VERSION
    f.attrs["metadata"] = json.dumps(demos.metadata)
    if demos.task is not None:
        f.attrs["task"] = demos.task
    for name in ARRAYS + (("rewards",) if demos.rewards is not None else ()):
        f.create_dataset(name, data=getattr(demos, name), compression="gzip", shuffle=True)
    f.create_dataset("source_names", data=list(demos.source_names), dtype=h5py.string_dtype())


def save(demos: Demonstrations, path: PathLike, overwrite: bool = False) -> Path:
    """Write ``demos`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise UidError(f"{path} already exists; pass overwrite=True (--overwrite) to replace it")
    if path.is_dir():
        raise UidError(f"{path} is a folder, not a file")
    try:
        with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
            _write(f, demos)
    except OSError as exc:
        raise UidError(f"cannot write {path}: {exc.strerror or exc}; choose another --out") from None
    return path


def _open(path: Path, what: str = "demonstration file") -> h5py.File:
    """Open an HDF5 input for reading, with one clear error for a missing, folder or corrupt one."""
    if not path.exists():
        from uidil.data.shipped import shipped_names

        names = ", ".join(shipped_names())
        raise UidError(f"{what} {path} does not exist (a set shipped with uidil can be named instead: {names})")
    if path.is_dir():
        raise UidError(f"{path} is a folder, not a {what}")
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise UidError(f"{path} is not an HDF5 file or is corrupt ({exc})") from exc


def read_task(path: PathLike) -> str | None:
    """The task a uidil demonstration file was recorded on (None when it does not say, or is not one)."""
    from uidil.data.shipped import resolve

    try:
        with h5py.File(resolve(path), "r") as f:
            if f.attrs.get("schema") != SCHEMA:
                return None
            task = f.attrs.get("task")
    except OSError:
        return None
    return None if task is None else str(task)


def load(path: PathLike) -> Demonstrations:
    """Read a file written by :func:`save`, or a set shipped with the package by its name
    (``halfcheetah-v5-d2``: :mod:`uidil.data.shipped`)."""
    from uidil.data.shipped import resolve

    path = resolve(path)
    with _open(path) as f:
        schema = f.attrs.get("schema")
        if schema != SCHEMA:
            hint = (
                " It looks like a UID authors' file: import it with `uid demos import FILE --format uid-h5 --task TASK --out OUT`."
                if "expert_states" in f
                else ""
            )
            raise UidError(f"{path} is not a uidil demonstration file (schema {schema!r}, expected {SCHEMA!r}).{hint}")
        version = int(f.attrs.get("schema_version", -1))
        if version != SCHEMA_VERSION:
            raise UidError(f"{path} has schema_version {version}; this uidil reads version {SCHEMA_VERSION}")
        missing = [k for k in ARRAYS + ("source_names",) if k not in f]
        if missing:
            raise UidError(f"{path} is missing dataset(s) {', '.join(missing)}")
        try:
            arrays = {k: f[k][()] for k in ARRAYS}
            rewards = f["rewards"][()] if "rewards" in f else None
            names = tuple(s.decode() if isinstance(s, bytes) else str(s) for s in f["source_names"][()])
            metadata = json.loads(f.attrs.get("metadata", "{}"))
            task = f.attrs.get("task")
        except (OSError, KeyError, ValueError) as exc:
            raise UidError(f"{path} is corrupt: {exc}") from exc
    try:
        return Demonstrations(
            **arrays, rewards=rewards, source_names=names, task=None if task is None else str(task), metadata=metadata
        )
    except UidError as exc:
        raise UidError(f"{path}: {exc}") from exc


def _read_uid(path: Path) -> dict[str, Any]:
    with _open(path) as f:
        missing = [k for k in UID_KEYS if k not in f]
        if missing:
            raise UidError(
                f"{path} is not in the UID authors' format: missing key(s) {', '.join(missing)} "
                f"(found: {', '.join(sorted(f.keys())) or 'none'})"
            )
        try:
            data = {k: f[k][()] for k in UID_KEYS}
        except (OSError, ValueError) as exc:
            raise UidError(f"{path} is corrupt: {exc}") from exc
    src = data["expert_source_path"]
    data["expert_source_path"] = src.decode(errors="replace") if isinstance(src, bytes) else str(src)
    return data


def _uid_file(path: Path, max_steps: int) -> Demonstrations:
    d = _read_uid(path)
    states, masks = np.asarray(d["expert_states"]), np.asarray(d["expert_masks"])
    n = states.shape[0] if states.ndim else 0
    if n == 0 or masks.shape != (n,) or not np.isin(masks, (0, 1)).all():
        raise UidError(f"{path}: expert_masks must be {n} values of 0/1 and there must be at least one step")
    ends = masks == 0
    cut = not ends[-1]
    ends[-1] = True
    stops = np.flatnonzero(ends) + 1
    lengths = np.diff(np.concatenate([[0], stops]))
    time_limit = np.zeros(n, bool)
    time_limit[stops - 1] = lengths >= max_steps
    time_limit[-1] |= cut
    info = {"file": str(path.resolve()), "expert_source_path": d["expert_source_path"], "cut_mid_episode": bool(cut)}
    next_obs = np.empty_like(states)
    next_obs[:-1] = states[1:]
    next_obs[ends] = states[ends]
    try:
        return Demonstrations(
            observations=states,
            actions=d["expert_actions"],
            next_observations=next_obs,
            next_known=~ends,
            terminated=ends & ~time_limit,
            truncated=time_limit,
            rewards=d["expert_rewards"],
            source_names=(path.stem,),
            metadata={"sources": {path.stem: info}},
        )
    except UidError as exc:
        raise UidError(f"{path}: {exc}") from exc


def uid_h5_paths(paths: PathLike | Sequence[PathLike]) -> list[Path]:
    """The UID authors' files ``paths`` (one path or several) as a list, refused when empty or when two share a
    file stem (each file is one source, named after its stem)."""
    paths = [Path(paths)] if isinstance(paths, str | os.PathLike) else [Path(p) for p in paths]
    if not paths:
        raise UidError("no demonstration files given")
    stems: dict[str, Path] = {}
    for p in paths:
        if p.stem in stems:
            raise UidError(f"two files give the same source name {p.stem!r}: {stems[p.stem]} and {p}")
        stems[p.stem] = p
    return paths


def read_uid_h5(paths: PathLike | Sequence[PathLike], max_steps: int = DEFAULT_MAX_EPISODE_STEPS) -> Demonstrations:
    """The UID authors' HDF5 files, one source per file (named after the file stem), without a task: an
    episode ending (mask 0) at ``max_steps`` is marked truncated, a shorter one terminated; a file whose last
    row has mask 1 is cut there (truncated). :func:`uidil.data.uid_h5.import_uid_h5` reads them for a task."""
    return Demonstrations.concatenate([_uid_file(p, max_steps) for p in uid_h5_paths(paths)])


def save_scores(
    path: PathLike, scorer: str, transition: np.ndarray, episode: np.ndarray, info: dict[str, Any] | None = None
) -> None:
    """Write (or replace) the group ``scores/<scorer>`` of the uidil file at ``path``: per-transition
    and per-episode scores, with ``info`` as JSON in its ``info`` attribute."""
    demos = load(path)  # checks the file and the sizes
    if np.shape(transition) != (demos.n,) or np.shape(episode) != (len(demos.episode_bounds()),):
        raise UidError(
            f"scores of shapes {np.shape(transition)} / {np.shape(episode)} do not fit {path} "
            f"({demos.n} transitions, {len(demos.episode_bounds())} episodes)"
        )
    with h5py.File(path, "a") as f:
        group = f.require_group("scores")
        if scorer in group:
            del group[scorer]
        g = group.create_group(scorer)
        g.create_dataset("transition", data=np.asarray(transition, np.float64))
        g.create_dataset("episode", data=np.asarray(episode, np.float64))
        g.attrs["info"] = json.dumps(info or {})


def load_scores(path: PathLike) -> dict[str, dict[str, Any]]:
    """The score groups of a uidil file: scorer -> {"transition": [N], "episode": [E], "info": {...}}."""
    with _open(Path(path)) as f:
        if "scores" not in f:
            return {}
        return {
            name: {
                "transition": g["transition"][()],
                "episode": g["episode"][()],
                "info": json.loads(g.attrs.get("info", "{}")),
            }
            for name, g in f["scores"].items()
        }
