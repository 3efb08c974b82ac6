"""Importing robomimic / robosuite HDF5 datasets (read with h5py; robomimic itself is not needed).

The layout (robomimic's ``docs/datasets/overview``)::

    data/                      attrs: total, env_args (JSON)
        demo_0/                attrs: num_samples
            obs/<key>          [N, ...] one dataset per observation key
            next_obs/<key>     [N, ...] (optional)
            actions            [N, act_dim]
            rewards, dones     [N] (optional)
            states             [N, state_dim] MuJoCo states (not imported)
        demo_1/ ...
    mask/<filter>              names of the demos in a subset, e.g. worse / okay / better

Each demo is one episode. The observation is the chosen ``obs`` keys concatenated in order
(default: every low-dimensional key, i.e. of shape [N] or [N, d], sorted by name; images are left
out). Sources (which demonstrator made a row, a hidden label): the masks named in ``masks``; by
default robomimic's quality masks ``worse``, ``okay``, ``better`` where the file has them, else one
source per file. docs/formats/robomimic.md has the details.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, TypedDict, cast

import h5py
import numpy as np

from uidil.data.demos import Demonstrations
from uidil.data.formats import _open
from uidil.envs.registry import check_fits, task_spec
from uidil.errors import UidError

#: robomimic's masks for its multi-human datasets, by operator quality: the default sources
QUALITY_MASKS = ("worse", "okay", "better")
DEFAULT_MAX_EPISODE_STEPS = 1000

PathLike = str | os.PathLike[str]


def _demo_order(name: str) -> tuple[int, str]:
    match = re.fullmatch(r"demo_(\d+)", name)
    return (int(match.group(1)), name) if match else (10**12, name)


def _names(values: Any) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in np.asarray(values).reshape(-1)]


def low_dim_keys(demo: h5py.Group) -> list[str]:
    """The observation keys of shape [N] or [N, d] in a demo's ``obs`` group, sorted."""
    return sorted(k for k, v in demo["obs"].items() if isinstance(v, h5py.Dataset) and v.ndim in (1, 2))


def _concat(group: h5py.Group, keys: Sequence[str], where: str) -> np.ndarray:
    parts = []
    for key in keys:
        if key not in group:
            raise UidError(
                f"{where} has no observation key {key!r} (it has: {', '.join(sorted(group)) or 'none'}); "
                f"choose keys with --obs-keys"
            )
        value = np.asarray(group[key][()], dtype=np.float64)
        if value.ndim not in (1, 2):
            raise UidError(
                f"{where}: observation key {key!r} has shape {value.shape}; only low-dimensional keys "
                f"([N] or [N, d]) can be concatenated, leave it out of --obs-keys"
            )
        parts.append(value.reshape(value.shape[0], -1))
    lengths = {p.shape[0] for p in parts}
    if len(lengths) != 1:
        raise UidError(f"{where}: observation keys {', '.join(keys)} have different lengths {sorted(lengths)}")
    return np.concatenate(parts, axis=1)


class _DemoArrays(TypedDict):
    obs: np.ndarray
    next_obs: np.ndarray
    next_known: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray | None  # None when the demo has no rewards
    terminated: np.ndarray
    truncated: np.ndarray


def _demo(group: h5py.Group, keys: Sequence[str], where: str, max_steps: int) -> _DemoArrays:
    """One demo as arrays: obs, next_obs, next_known, actions, rewards, terminated, truncated."""
    for need in ("obs", "actions"):
        if need not in group:
            raise UidError(
                f"{where} has no {need!r} (it has: {', '.join(sorted(group)) or 'none'}); is this a robomimic dataset?"
            )
    obs = _concat(group["obs"], keys, f"{where}/obs")
    actions = np.asarray(group["actions"][()], dtype=np.float64)
    n = obs.shape[0]
    if n == 0 or actions.ndim != 2 or actions.shape[0] != n:
        raise UidError(
            f"{where}: actions have shape {actions.shape}, observations {obs.shape}; they need the "
            f"same number of rows (at least one)"
        )
    if "next_obs" in group:
        nxt, known = _concat(group["next_obs"], keys, f"{where}/next_obs"), np.ones(n, bool)
        if nxt.shape != obs.shape:
            raise UidError(f"{where}: next_obs has shape {nxt.shape}, obs {obs.shape}")
    else:  # the next observation is the following row; unknown after the last one
        nxt, known = np.concatenate([obs[1:], obs[-1:]]), np.r_[np.ones(n - 1, bool), False]
    rewards = np.asarray(group["rewards"][()], dtype=np.float64).reshape(-1) if "rewards" in group else None
    if rewards is not None and rewards.shape != (n,):
        raise UidError(f"{where}: rewards have shape {rewards.shape}, expected ({n},)")
    dones = np.asarray(group["dones"][()]).reshape(-1) if "dones" in group else np.zeros(n)
    if dones.shape != (n,):
        raise UidError(f"{where}: dones have shape {dones.shape}, expected ({n},)")
    # the demo is one episode: it truly terminated where its last step is done and it is shorter
    # than the time limit; otherwise the recording (or the limit) cut it
    terminated, truncated = np.zeros(n, bool), np.zeros(n, bool)
    if bool(dones[-1]) and n < max_steps:
        terminated[-1] = True
    else:
        truncated[-1] = True
    return {
        "obs": obs,
        "next_obs": nxt,
        "next_known": known,
        "actions": actions,
        "rewards": rewards,
        "terminated": terminated,
        "truncated": truncated,
    }


def _masks(f: h5py.File, demos: Sequence[str], masks: Sequence[str] | None, path: Path) -> dict[str, str] | None:
    """Demo -> mask name for the chosen masks (default: robomimic's quality masks if present);
    None when no mask is chosen and the file has none of the quality masks."""
    available = sorted(f["mask"]) if "mask" in f else []
    chosen = list(masks) if masks else [m for m in QUALITY_MASKS if m in available]
    if not chosen:
        return None
    missing = [m for m in chosen if m not in available]
    if missing:
        raise UidError(
            f"{path} has no mask {', '.join(map(repr, missing))} (its masks: "
            f"{', '.join(available) or 'none'}); choose from those with --masks"
        )
    owner: dict[str, str] = {}
    for m in chosen:
        for demo in _names(f["mask"][m][()]):
            if demo not in f["data"]:
                raise UidError(
                    f"{path}: mask {m!r} names {demo!r}, which is not a demo in data/ "
                    f"(it has {len(demos)} demos, {demos[0]} ... {demos[-1]}); the file is inconsistent"
                )
            if demo in owner:
                raise UidError(
                    f"{path}: {demo} is in both mask {owner[demo]!r} and {m!r}; choose masks that do not "
                    f"overlap with --masks (e.g. worse,okay,better)"
                )
            owner[demo] = m
    uncovered = [d for d in demos if d not in owner]
    if uncovered:
        raise UidError(
            f"{path}: {len(uncovered)} demo(s) ({', '.join(uncovered[:3])}"
            f"{' ...' if len(uncovered) > 3 else ''}) are in none of the masks {', '.join(chosen)}; "
            f"list masks that cover every demo with --masks"
        )
    return owner


def read_robomimic(
    path: PathLike,
    obs_keys: Sequence[str] | None = None,
    masks: Sequence[str] | None = None,
    max_steps: int = DEFAULT_MAX_EPISODE_STEPS,
    prefix: str | None = None,
) -> Demonstrations:
    """One robomimic file as demonstrations, one source per mask (or one for the file)."""
    path = Path(path)
    with _open(path, "robomimic dataset (.hdf5)") as f:
        if "data" not in f or not isinstance(f["data"], h5py.Group):
            raise UidError(
                f"{path} is not a robomimic dataset: it has no 'data' group (found: "
                f"{', '.join(sorted(f.keys())) or 'nothing'})"
            )
        demos = sorted(f["data"].keys(), key=_demo_order)
        if not demos:
            raise UidError(f"{path}: data/ holds no demos")
        first = f["data"][demos[0]]
        if "obs" not in first:
            raise UidError(f"{path}: data/{demos[0]} has no 'obs' group; is this a robomimic dataset?")
        keys = list(obs_keys) if obs_keys else low_dim_keys(first)
        if not keys:
            raise UidError(f"{path}: data/{demos[0]}/obs has no low-dimensional keys; give --obs-keys")
        owner = _masks(f, demos, masks, path)
        arrays = [_demo(f["data"][d], keys, f"{path}:data/{d}", max_steps) for d in demos]
        env_args = f["data"].attrs.get("env_args")
    stem = prefix if prefix is not None else path.stem
    labels = [owner[d] for d in demos] if owner else [stem] * len(demos)
    names = tuple(dict.fromkeys(labels))
    full = {m: (f"{prefix}/{m}" if prefix else m) for m in names} if owner else {stem: stem}
    index = {m: i for i, m in enumerate(names)}
    demo_rewards = [a["rewards"] for a in arrays]
    rewards = (
        None
        if any(r is None for r in demo_rewards)
        else np.concatenate(cast(list[np.ndarray], demo_rewards))  # no None among them (checked)
    )
    info: dict[str, Any] = {
        "file": str(path.resolve()),
        "obs_keys": keys,
        "env_args": json.loads(env_args) if isinstance(env_args, str | bytes) else None,
    }
    try:
        return Demonstrations(
            observations=np.concatenate([a["obs"] for a in arrays]),
            actions=np.concatenate([a["actions"] for a in arrays]),
            next_observations=np.concatenate([a["next_obs"] for a in arrays]),
            next_known=np.concatenate([a["next_known"] for a in arrays]),
            terminated=np.concatenate([a["terminated"] for a in arrays]),
            truncated=np.concatenate([a["truncated"] for a in arrays]),
            rewards=rewards,
            source=np.concatenate([np.full(len(a["obs"]), index[lab]) for a, lab in zip(arrays, labels)]),
            source_names=tuple(full[m] for m in names),
            metadata={
                "sources": {
                    full[m]: {
                        **info,
                        "mask": m if owner else None,
                        "demos": [d for d, lab in zip(demos, labels) if lab == m],
                    }
                    for m in names
                }
            },
        )
    except UidError as exc:
        raise UidError(f"{path}: {exc}") from None


def import_robomimic(
    paths: PathLike | Sequence[PathLike],
    task: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    obs_keys: Sequence[str] | None = None,
    masks: Sequence[str] | None = None,
) -> Demonstrations:
    """Import robomimic datasets: each demo one episode, one source per mask (robomimic's
    ``worse``/``okay``/``better`` by default, else one per file), observations the ``obs_keys``
    concatenated in order (default: every low-dimensional key, sorted). With several files, sources
    are named ``<file stem>/<mask>``.

    The last step of a demo is terminated where ``dones`` is 1 there and the demo is shorter than
    the task's ``max_episode_steps`` (1000 without a task); otherwise truncated.
    """
    paths = [Path(paths)] if isinstance(paths, str | os.PathLike) else [Path(p) for p in paths]
    if not paths:
        raise UidError("no robomimic files given")
    stems = [p.stem for p in paths]
    if len(set(stems)) != len(stems):
        raise UidError(
            f"two files have the same name {', '.join(sorted({s for s in stems if stems.count(s) > 1}))}; "
            f"their sources would collide: rename one"
        )
    if env_kwargs and task is None:
        raise UidError("environment keyword arguments need a task (--task)")
    spec = task_spec(task, env_kwargs) if task is not None else None
    max_steps = spec.max_episode_steps if spec is not None else DEFAULT_MAX_EPISODE_STEPS
    prefix = len(paths) > 1
    parts = [read_robomimic(p, obs_keys, masks, max_steps, prefix=p.stem if prefix else None) for p in paths]
    dims = {(d.obs_dim, d.act_dim) for d in parts}
    if len(dims) != 1:
        raise UidError(
            f"the files' observation/action sizes differ ({sorted(dims)}); give the same --obs-keys "
            f"layout for all of them"
        )
    demos = parts[0] if len(parts) == 1 else Demonstrations.concatenate(parts)
    keys = parts[0].metadata["sources"][parts[0].source_names[0]]["obs_keys"]
    if spec is not None:
        check_fits(
            spec,
            demos.obs_dim,
            demos.act_dim,
            what=f"demonstrations in {', '.join(map(str, paths))} (observation keys {', '.join(keys)})",
        )
    meta = {
        "importer": {
            "format": "robomimic",
            "files": [str(p.resolve()) for p in paths],
            "max_episode_steps": max_steps,
            "obs_keys": keys,
            "masks": list(masks) if masks else None,
        },
        "task": task,
        "env_kwargs": dict(env_kwargs or {}),
        "sources": demos.metadata["sources"],
    }
    return replace(demos, task=task, metadata=meta)
