"""Local Minari datasets (``pip install "uidil[minari]"``): import into, and export from, uidil.

Only local datasets are read: a dataset id is looked up under Minari's root
(``$MINARI_DATASETS_PATH``, else ``~/.minari/datasets``) and nothing is downloaded
(``minari download ID`` fetches a remote one first). Conventions, also in ``docs/formats.md``:

- A Minari episode of T steps has T + 1 observations; row t of uidil gets ``observations[t]`` and,
  as its next observation, ``observations[t + 1]``. Observation and action spaces must be flat
  ``Box`` spaces. A step both terminated and truncated counts as terminated; an episode whose last
  step is neither (data cut mid-episode) is marked truncated there.
- **Sources.** An episode's demonstrator is read from its episode metadata under ``source_key``
  (default ``"source"``: what :func:`export_minari` writes), else from its per-step ``infos``
  under that key (T or T + 1 entries; with T + 1 the first, from ``reset``, is dropped). A dataset
  with no such labels is one source named after the dataset id.
- **Next observation unknown.** uidil rows whose next observation was not recorded (the authors'
  files end episodes so) are written with a copy of the observation and listed, per episode, in the
  episode metadata ``next_unknown`` (step indices), which the importer reads back.
- :func:`export_minari` also stores, in the dataset metadata under ``"uidil"``, what Minari has no
  field for: the source names in order, whether rewards were known (Minari always stores rewards;
  unknown ones are written as 0), the task and uidil's metadata. A round trip keeps every
  transition, next observation where known, end flag, reward and source.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from uidil.data.demos import Demonstrations
from uidil.errors import UidError

INSTALL_HINT = 'pip install -e ".[minari]" in a clone of uidil, or pip install "uidil[minari]"'
UIDIL_KEY = "uidil"  # dataset metadata written by export_minari
SOURCE_KEY = "source"  # episode metadata: the episode's source name
NEXT_UNKNOWN_KEY = "next_unknown"  # episode metadata: steps whose next observation is unknown
FORMAT_NAME = "uidil.minari"
FORMAT_VERSION = 1


def _minari() -> Any:
    try:
        import minari
    except ImportError:
        raise UidError(f"Minari datasets need the minari package: {INSTALL_HINT}") from None
    return minari


# --- finding and opening a dataset ---------------------------------------------------------------


def _parse_id(dataset_id: str) -> tuple[str | None, str, int]:
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        return parse_dataset_id(dataset_id)
    except (ValueError, TypeError):  # TypeError: an id without -vN
        raise UidError(
            f"{dataset_id!r} is not a Minari dataset id: ids look like (namespace/)name-vN, "
            f"e.g. uidil/halfcheetah-d2-v0"
        ) from None


def _local_ids(minari: Any) -> list[str]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a misconfigured neighbour should not fill the message
        try:
            return sorted(minari.list_local_datasets())
        except Exception:  # noqa: BLE001 - the list only decorates an error message
            return []


def _data_path(dataset_id_or_path: str) -> Path:
    """The ``data`` folder of a dataset given by a folder path or a local dataset id."""
    minari = _minari()
    path = Path(dataset_id_or_path).expanduser()
    if path.exists():
        for candidate in (path / "data", path):
            if (candidate / "metadata.json").is_file():
                return candidate
        what = "a file" if path.is_file() else "a folder without data/metadata.json"
        raise UidError(
            f"{path} is {what}, not a Minari dataset: give a dataset's folder (the one holding data/) or its id"
        )
    _parse_id(dataset_id_or_path)
    from minari.storage.datasets_root_dir import get_dataset_path

    data = get_dataset_path(dataset_id_or_path) / "data"
    if not (data / "metadata.json").is_file():
        root = get_dataset_path()
        local = _local_ids(minari)
        listing = f"local datasets: {', '.join(local)}" if local else "there are no local datasets"
        raise UidError(
            f"no local Minari dataset {dataset_id_or_path!r} under {root} (set MINARI_DATASETS_PATH "
            f"to look elsewhere); {listing}. uidil downloads nothing: fetch a remote dataset first "
            f"with `minari download {dataset_id_or_path}`"
        )
    return data


def _open(data: Path) -> Any:
    minari = _minari()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return minari.MinariDataset(str(data))
    except Exception as exc:  # noqa: BLE001 - minari raises many kinds; all mean the same to a user
        raise UidError(f"{data.parent} is not a readable Minari dataset ({type(exc).__name__}: {exc})") from None


def _check_flat(space: Any, what: str, where: str) -> None:
    from gymnasium import spaces

    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise UidError(
            f"{where} has {what} space {space}; uidil reads flat Box observations and actions only "
            f"(flatten dict or image observations, e.g. with gymnasium.wrappers.FlattenObservation, "
            f"before collecting)"
        )


# --- import ----------------------------------------------------------------------------------------


@dataclass
class _Episode:
    observations: np.ndarray  # [T + 1, obs_dim]
    actions: np.ndarray
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    labels: list[str] | None  # per step, or None when the episode carries no source label
    next_unknown: np.ndarray  # step indices


def _text(value: Any) -> str:
    if isinstance(value, bytes | np.bytes_):
        return value.decode(errors="replace")
    if isinstance(value, np.generic):
        value = value.item()
    return str(value)


def _labels(meta: dict[str, Any], infos: dict[str, Any] | None, key: str, steps: int) -> list[str] | None:
    if key in meta:
        return [_text(meta[key])] * steps
    if infos and key in infos:
        values = np.asarray(infos[key])
        if values.ndim != 1 or values.shape[0] not in (steps, steps + 1):
            raise UidError(
                f"infos[{key!r}] must hold one label per step ({steps} or {steps + 1}), got shape {values.shape}"
            )
        return [_text(v) for v in values[-steps:]]
    return None


def _episode(ep: Any, meta: dict[str, Any], key: str, where: str) -> _Episode:
    steps = len(ep.rewards)
    obs = np.asarray(ep.observations)
    if steps == 0:
        raise UidError(f"{where}: episode {ep.id} has no steps")
    if obs.ndim != 2 or obs.shape[0] != steps + 1:
        raise UidError(
            f"{where}: episode {ep.id} has {steps} steps but observations of shape {obs.shape} "
            f"(a Minari episode holds steps + 1 observations)"
        )
    unknown = np.asarray(meta.get(NEXT_UNKNOWN_KEY, []), dtype=np.int64).reshape(-1)
    if unknown.size and (unknown.min() < 0 or unknown.max() >= steps):
        raise UidError(
            f"{where}: episode {ep.id} lists next_unknown steps {unknown.tolist()[:5]} outside 0..{steps - 1}"
        )
    return _Episode(
        obs,
        np.asarray(ep.actions),
        np.asarray(ep.rewards),
        np.asarray(ep.terminations, bool),
        np.asarray(ep.truncations, bool),
        _labels(meta, ep.infos, key, steps),
        unknown,
    )


def _sources(
    episodes: list[_Episode], key: str, explicit: bool, default: str, order: list[str], where: str
) -> tuple[np.ndarray, tuple[str, ...]]:
    missing = [i for i, ep in enumerate(episodes) if ep.labels is None]
    if len(missing) == len(episodes) and not explicit:
        return np.zeros(sum(len(ep.rewards) for ep in episodes), np.int64), (default,)
    if missing:
        raise UidError(
            f"{where}: episode(s) {', '.join(map(str, missing[:10]))}{' ...' if len(missing) > 10 else ''} "
            f"carry no source label under {key!r} (episode metadata or infos) while "
            f"{len(episodes) - len(missing)} do; label every episode, or none (one source per dataset)"
        )
    labels = [s for ep in episodes for s in ep.labels]  # type: ignore[union-attr]
    found = list(dict.fromkeys(labels))
    names = order if set(found) <= set(order) else found
    index = {s: i for i, s in enumerate(names)}
    return np.array([index[s] for s in labels], np.int64), tuple(names)


def _rows(episodes: list[_Episode]) -> dict[str, np.ndarray]:
    """Concatenated uidil rows of the episodes; ``cut``: episodes whose last step did not end."""
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("obs", "act", "next", "known", "term", "trunc", "rew")}
    cut = 0
    for ep in episodes:
        steps = len(ep.rewards)
        term = ep.terminations.copy()
        trunc = ep.truncations & ~term  # gymnasium may report both: the true termination wins
        if not (term[-1] or trunc[-1]):
            trunc[-1], cut = True, cut + 1
        known = np.ones(steps, bool)
        known[ep.next_unknown] = False
        nxt = ep.observations[1:].copy()
        nxt[~known] = ep.observations[:-1][~known]  # uidil's convention: a copy where unknown
        for k, v in zip(parts, (ep.observations[:-1], ep.actions, nxt, known, term, trunc, ep.rewards), strict=True):
            parts[k].append(v)
    out = {k: np.concatenate(v) for k, v in parts.items()}
    out["cut"] = np.array(cut)
    return out


def _task(recorded: str | None, task: str | None, where: str) -> str | None:
    if task is not None and recorded is not None and task != recorded:
        raise UidError(f"{where} was recorded on {recorded}, not {task}: drop --task, or pass --task {recorded}")
    return task if task is not None else recorded


def _check_task(task: str | None, env_kwargs: dict[str, Any], obs_dim: int, act_dim: int, where: str) -> None:
    from uidil.envs.registry import TASKS, check_fits, task_spec

    if task in TASKS:  # another gymnasium id is kept as a name: uidil cannot build it to check sizes
        check_fits(task_spec(task, env_kwargs), obs_dim, act_dim, what=f"demonstrations in {where}")


def import_minari(dataset_id_or_path: str, *, task: str | None = None, source_key: str | None = None) -> Demonstrations:
    """Read a local Minari dataset (by id under Minari's root, or by its folder) into uidil.

    ``task`` is the dataset's environment id when it records one (it must then agree with the
    argument), else the argument. ``source_key`` names the episode metadata or infos key holding each
    episode's source label (default ``"source"``; when given, every episode must carry it).
    """
    data = _data_path(dataset_id_or_path)
    ds = _open(data)
    where = f"Minari dataset {ds.id} ({data.parent})"
    _check_flat(ds.observation_space, "observation", where)
    _check_flat(ds.action_space, "action", where)
    raw = ds.storage.metadata
    extra = raw.get(UIDIL_KEY) if isinstance(raw.get(UIDIL_KEY), dict) else {}
    key = source_key or SOURCE_KEY
    try:
        metas = list(ds.storage.get_episode_metadata(ds.episode_indices))
        episodes = [_episode(ep, meta, key, where) for ep, meta in zip(ds.iterate_episodes(), metas, strict=True)]
    except UidError:
        raise
    except Exception as exc:  # noqa: BLE001 - a damaged file fails inside minari or h5py
        raise UidError(f"{where} is corrupt: {type(exc).__name__}: {exc}") from None
    if not episodes:
        raise UidError(f"{where} has no episodes")
    sources, names = _sources(episodes, key, source_key is not None, ds.id, list(extra.get("source_names", [])), where)
    rows = _rows(episodes)
    env_spec = ds.env_spec
    task = _task(env_spec.id if env_spec is not None else extra.get("task"), task, where)
    meta: dict[str, Any] = dict(extra.get("metadata", {}))
    raw_kwargs = meta.get("env_kwargs")
    env_kwargs: dict[str, Any] = raw_kwargs if isinstance(raw_kwargs, dict) else {}
    _check_task(task, env_kwargs, rows["obs"].shape[1], rows["act"].shape[1], where)
    meta["importer"] = {
        "format": "minari",
        "dataset_id": ds.id,
        "path": str(data.parent.resolve()),
        "minari_version": ds.minari_version,
        "env_spec": None if env_spec is None else {"id": env_spec.id, "kwargs": _jsonable(env_spec.kwargs)},
        "cut_episodes": int(rows["cut"]),
        "before": meta.get("importer"),
    }
    meta["task"], meta["env_kwargs"] = task, env_kwargs
    meta.setdefault("sources", {})
    for name in names:
        meta["sources"].setdefault(name, {"minari_dataset": ds.id})
    try:
        return Demonstrations(
            observations=rows["obs"],
            actions=rows["act"],
            next_observations=rows["next"],
            next_known=rows["known"],
            terminated=rows["term"],
            truncated=rows["trunc"],
            rewards=rows["rew"] if extra.get("rewards", True) else None,
            source=sources,
            source_names=names,
            task=task,
            metadata=meta,
        )
    except UidError as exc:
        raise UidError(f"{where}: {exc}") from exc


def _jsonable(value: Any) -> Any:
    try:
        return json.loads(json.dumps(value))
    except (TypeError, ValueError):
        return repr(value)


# --- export ----------------------------------------------------------------------------------------


def _check_exportable(demos: Demonstrations) -> None:
    """A Minari episode is one observation sequence with one source (ours): refuse what it cannot hold."""
    from uidil.data.demos import check_one_sequence_per_episode

    check_one_sequence_per_episode(demos, "Minari")


def _buffers(demos: Demonstrations) -> tuple[list[Any], list[dict[str, Any]]]:
    from minari.data_collector.episode_buffer import EpisodeBuffer

    rewards = demos.rewards if demos.rewards is not None else np.zeros(demos.n, np.float32)
    source = cast(np.ndarray, demos.source)  # Demonstrations.__post_init__ always sets source
    buffers, metas = [], []
    for i, (a, b) in enumerate(demos.episode_bounds()):
        obs = np.concatenate([demos.observations[a:b], demos.next_observations[b - 1 : b]])
        buffers.append(
            EpisodeBuffer(
                id=i,
                observations=obs,
                actions=demos.actions[a:b],
                rewards=rewards[a:b],
                terminations=demos.terminated[a:b],
                truncations=demos.truncated[a:b],
                infos={},
            )
        )  # an empty group: minari's EpisodeData expects a dict
        meta: dict[str, Any] = {SOURCE_KEY: demos.source_names[source[a]]}
        unknown = np.flatnonzero(~demos.next_known[a:b])
        if unknown.size:
            meta[NEXT_UNKNOWN_KEY] = unknown.astype(np.int64)
        metas.append(meta)
    return buffers, metas


def _spaces(demos: Demonstrations) -> tuple[Any, Any, Any]:
    """(observation space, action space, env spec or None): the task's when uidil can build it."""
    from gymnasium import spaces

    from uidil.envs.registry import TASKS, check_fits, make_env, task_spec

    env_kwargs = demos.metadata.get("env_kwargs") if isinstance(demos.metadata.get("env_kwargs"), dict) else {}
    if demos.task in TASKS:
        check_fits(task_spec(demos.task, env_kwargs), demos.obs_dim, demos.act_dim)
        env = make_env(demos.task, env_kwargs)
        try:
            return env.observation_space, env.action_space, env.spec
        finally:
            env.close()
    box = lambda d: spaces.Box(-np.inf, np.inf, (d,), np.float32)  # noqa: E731
    return box(demos.obs_dim), box(demos.act_dim), None


def _target(dataset_id: str, overwrite: bool) -> Path:
    from minari.storage.datasets_root_dir import get_dataset_path

    final = get_dataset_path(dataset_id)
    if final.exists():
        if not overwrite:
            raise UidError(
                f"a Minari dataset {dataset_id!r} already exists at {final}; pass overwrite=True "
                f"(--overwrite) to replace it, or choose another id or version"
            )
        if not (final / "data" / "metadata.json").is_file():
            raise UidError(
                f"{final} exists but is not a Minari dataset (it may be a namespace holding others); "
                f"not replacing it: choose another dataset id"
            )
    return final


def _ensure_namespace(dataset_id: str) -> None:
    from minari.namespace import create_namespace, list_local_namespaces

    namespace = _parse_id(dataset_id)[0]
    if namespace is not None and namespace not in list_local_namespaces():
        create_namespace(namespace)


def _write(tmp: Path, demos: Demonstrations, dataset_id: str, description: str | None, author: str | None) -> None:
    minari = _minari()
    from minari.dataset.minari_storage import MinariStorage

    obs_space, act_space, env_spec = _spaces(demos)
    buffers, metas = _buffers(demos)
    storage = MinariStorage.new(
        tmp / "data", observation_space=obs_space, action_space=act_space, env_spec=env_spec, data_format="hdf5"
    )
    extra = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "source_names": list(demos.source_names),
        "rewards": demos.rewards is not None,
        "task": demos.task,
        "metadata": demos.metadata,
    }
    info: dict[str, Any] = {
        "dataset_id": dataset_id,
        "minari_version": minari.__version__,
        "algorithm_name": "uidil export",
        UIDIL_KEY: extra,
        "description": description
        or f"uidil demonstrations: {len(demos.source_names)} source(s), {demos.n} transitions",
    }
    if author is not None:
        info["author"] = {author}
    storage.update_metadata(info)
    storage.update_episodes(buffers)
    storage.update_episode_metadata(metas, range(len(metas)))


def export_minari(
    demos: Demonstrations,
    dataset_id: str,
    *,
    overwrite: bool = False,
    description: str | None = None,
    author: str | None = None,
) -> Path:
    """Write ``demos`` as the local Minari dataset ``dataset_id`` (HDF5 storage) and return its folder.

    One Minari episode per uidil episode, its source in the episode metadata ``source``; see the
    module docstring for what else is kept. The dataset is written beside its destination and moved
    there only when complete; an existing dataset is replaced only with ``overwrite``.
    """
    _minari()
    _parse_id(dataset_id)
    _check_exportable(demos)
    final = _target(dataset_id, overwrite)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / f".{final.name}.{uuid.uuid4().hex[:8]}.tmp"  # hidden: Minari lists no dot folders
    try:
        tmp.mkdir()
        _write(tmp, demos, dataset_id, description, author)
        _ensure_namespace(dataset_id)
        _replace(tmp, final)
    except OSError as exc:
        raise UidError(f"cannot write Minari dataset {dataset_id} at {final}: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final


def _replace(tmp: Path, final: Path) -> None:
    if not final.exists():
        os.replace(tmp, final)
        return
    old = final.parent / f".{final.name}.{uuid.uuid4().hex[:8]}.old"
    os.replace(final, old)
    try:
        os.replace(tmp, final)
    except OSError:
        os.replace(old, final)
        raise
    shutil.rmtree(old, ignore_errors=True)
