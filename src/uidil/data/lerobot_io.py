"""LeRobot datasets (``pip install -e ".[lerobot]"``: pyarrow only, not the lerobot package).

A LeRobot dataset is a folder::

    meta/info.json             codebase_version, fps, features (dtype, shape, names of each column)
    meta/episodes.jsonl        v2.x: one line per episode (episode_index, tasks, length, ...)
    meta/tasks.jsonl           v2.x: task_index -> task (a language instruction)
    meta/episodes/chunk-XXX/file-XXX.parquet   v3.0: the episodes' metadata as parquet
    meta/tasks.parquet         v3.0: the tasks
    data/chunk-XXX/episode_XXXXXX.parquet      v2.x: one parquet file per episode
    data/chunk-XXX/file-XXX.parquet            v3.0: several episodes per parquet file
    videos/ (or image columns)                 camera frames: not read by uidil

:func:`import_lerobot` reads codebase versions v2.0, v2.1 and v3.0 (whichever ``meta/info.json``
says); :func:`export_lerobot` writes v2.1. Conventions, also in ``docs/formats.md``:

- Frames are rows: ``observation.state`` is the observation, ``action`` the action, grouped into
  episodes by ``episode_index`` and ordered by ``frame_index`` (consecutive within an episode). A
  row's next observation is the following frame's state in its episode; LeRobot stores none after
  an episode's last frame, so there the next observation is unknown (``next_known`` False), as for
  robomimic demos. ``next.reward`` (optional) becomes the rewards, a hidden label for analyses only.
- An episode is **truncated** unless ``next.done`` is true on its last frame (then terminated).
- Image and video features are not read (a note says so); nor are other features.
- **Sources.** An episode's source is its ``uidil_source`` field in the episodes metadata (what
  :func:`export_lerobot` writes), else, with ``source_key``, the episodes-metadata field or the
  per-frame column of that name (e.g. ``task_index``, whose values are named by their task text).
  Without either, the dataset is one source named after its folder: uidil does not guess
  demonstrators from other fields.
- :func:`export_lerobot` also writes ``meta/uidil.json`` (LeRobot ignores it): the source names in
  order, the task and uidil's metadata, so that a round trip keeps observations, actions, rewards,
  episode ends (terminated / truncated) and sources exactly (float32).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import uuid
from pathlib import Path
from typing import Any, cast

import numpy as np

from uidil.data.demos import Demonstrations
from uidil.errors import UidError

PathLike = str | os.PathLike[str]

INSTALL_HINT = 'pip install "pyarrow>=14,<26" (or pip install -e ".[lerobot]" in a clone of uidil)'
READ_VERSIONS = ("v2.0", "v2.1", "v3.0")
WRITE_VERSION = "v2.1"
STATE, ACTION, REWARD, DONE = "observation.state", "action", "next.reward", "next.done"
EPISODE, FRAME = "episode_index", "frame_index"
#: bookkeeping columns of every LeRobot dataset: not reported as ignored
BOOKKEEPING = ("timestamp", "frame_index", "episode_index", "index", "task_index")
SOURCE_FIELD = "uidil_source"  # episodes metadata: the episode's uidil source (export_lerobot)
UIDIL_META = "meta/uidil.json"
FORMAT_NAME = "uidil.lerobot"
FORMAT_VERSION = 1
DEFAULT_FPS = 20
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"


def _pyarrow() -> tuple[Any, Any, Any]:
    """(pyarrow, pyarrow.parquet, pyarrow.compute), or a one-line error saying how to install pyarrow."""
    try:
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.parquet as pq
    except ImportError as exc:
        why = "it is not installed" if isinstance(exc, ModuleNotFoundError) else " ".join(str(exc).split())
        raise UidError(f"LeRobot datasets need pyarrow ({why}): {INSTALL_HINT}") from None
    return pa, pq, pc


# --- reading metadata ------------------------------------------------------------------------------


def _json(path: Path, root: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise UidError(f"cannot read {path}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise UidError(f"{root}: {path.relative_to(root)} is not JSON ({exc})") from None


def _jsonl(path: Path, root: Path) -> list[dict[str, Any]]:
    rows = []
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise UidError(f"cannot read {path}: {exc}") from None
    for i, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            raise UidError(f"{root}: {path.relative_to(root)} line {i} is not JSON ({exc})") from None
        if not isinstance(row, dict):
            raise UidError(f"{root}: {path.relative_to(root)} line {i} is not a JSON object")
        rows.append(row)
    return rows


def _parquet_rows(pq: Any, files: list[Path], root: Path, wanted: set[str] | None = None) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for f in files:
        try:
            names = pq.read_schema(f).names
            table = pq.read_table(f, columns=[c for c in names if wanted is None or c in wanted])
        except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds for a damaged file
            raise UidError(f"{root}: {f.relative_to(root)} is not a readable parquet file ({exc})") from None
        rows += table.to_pylist()
    return rows


def _info(root: Path) -> dict[str, Any]:
    if not root.exists():
        raise UidError(f"LeRobot dataset {root} does not exist")
    if not root.is_dir():
        raise UidError(f"{root} is a file, not a LeRobot dataset folder (the folder holding meta/ and data/)")
    path = root / "meta" / "info.json"
    if not path.is_file():
        raise UidError(f"{root} is not a LeRobot dataset: it has no meta/info.json")
    info = _json(path, root)
    if not isinstance(info, dict) or not isinstance(info.get("features"), dict):
        raise UidError(f"{root}: meta/info.json must be a JSON object with a 'features' object")
    version = info.get("codebase_version")
    if version not in READ_VERSIONS:
        raise UidError(
            f"{root}: unknown LeRobot codebase_version {version!r} in meta/info.json; uidil reads "
            f"{', '.join(READ_VERSIONS)}"
        )
    missing = [k for k in (STATE, ACTION) if k not in info["features"]]
    if missing:
        raise UidError(
            f"{root} has no {' and no '.join(missing)} feature; uidil reads state observations and actions "
            f"(its features: {', '.join(info['features']) or 'none'})"
        )
    return info


def _episodes_meta(pq: Any, root: Path, version: str, wanted: set[str]) -> dict[int, dict[str, Any]]:
    """episode_index -> that episode's metadata fields (empty when the dataset lists none)."""
    if version == "v3.0":
        files = sorted((root / "meta" / "episodes").rglob("*.parquet"))
        rows = _parquet_rows(pq, files, root, wanted | {EPISODE, "length", "tasks"})
    else:
        path = root / "meta" / "episodes.jsonl"
        rows = _jsonl(path, root) if path.is_file() else []
    out: dict[int, dict[str, Any]] = {}
    for row in rows:
        if not isinstance(row.get(EPISODE), int):
            raise UidError(f"{root}: an entry of the episodes metadata has no integer episode_index: {row!r:.120}")
        out[row[EPISODE]] = row
    return out


def _tasks(pq: Any, root: Path, version: str) -> dict[int, str]:
    if version == "v3.0":
        path = root / "meta" / "tasks.parquet"
        rows = _parquet_rows(pq, [path], root) if path.is_file() else []
        text = lambda row: row.get("task", row.get("__index_level_0__"))  # noqa: E731 (pandas index)
    else:
        path = root / "meta" / "tasks.jsonl"
        rows = _jsonl(path, root) if path.is_file() else []
        text = lambda row: row.get("task")  # noqa: E731
    return {int(r["task_index"]): str(text(r)) for r in rows if "task_index" in r and text(r) is not None}


# --- reading frames --------------------------------------------------------------------------------


def _numbers(pa: Any, pc: Any, column: Any, name: str, where: str) -> np.ndarray:
    """A parquet column of numbers or of equal-length lists of numbers as a [n, d] array."""
    arr = column.combine_chunks() if hasattr(column, "combine_chunks") else column
    if arr.null_count:
        raise UidError(f"{where}: column {name} has {arr.null_count} missing (null) value(s)")
    kind = arr.type
    n = len(arr)
    if pa.types.is_list(kind) or pa.types.is_large_list(kind) or pa.types.is_fixed_size_list(kind):
        lengths = np.unique(pc.list_value_length(arr).to_numpy(zero_copy_only=False)) if n else np.array([0])
        if lengths.size != 1:
            raise UidError(f"{where}: the rows of column {name} have different lengths {lengths[:5].tolist()}")
        values = arr.flatten()
        if values.null_count:
            raise UidError(f"{where}: column {name} has {values.null_count} missing (null) value(s)")
        if not (
            pa.types.is_integer(values.type) or pa.types.is_floating(values.type) or pa.types.is_boolean(values.type)
        ):
            raise UidError(f"{where}: column {name} must hold lists of numbers, got {kind}")
        return np.asarray(values.to_numpy(zero_copy_only=False)).reshape(n, int(lengths[0]))
    if pa.types.is_integer(kind) or pa.types.is_floating(kind) or pa.types.is_boolean(kind):
        return np.asarray(arr.to_numpy(zero_copy_only=False)).reshape(n, 1)
    raise UidError(f"{where}: column {name} must hold numbers or lists of numbers, got {kind}")


def _frames(pa: Any, pq: Any, pc: Any, root: Path, extra: str | None, tasks: dict[int, str]) -> dict[str, np.ndarray]:
    """Every data file's frames, concatenated: the columns uidil reads, and ``extra`` (a possible
    source column) as text labels unless it is one of those."""
    files = sorted((root / "data").rglob("*.parquet"))
    if not files:
        raise UidError(f"{root}: no parquet files under data/; is the dataset complete?")
    parts: dict[str, list[np.ndarray]] = {}
    for f in files:
        where = f"{root}: {f.relative_to(root)}"
        try:
            names = pq.read_schema(f).names
        except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds for a damaged file
            raise UidError(f"{where} is not a readable parquet file ({exc})") from None
        missing = [c for c in (STATE, ACTION, EPISODE, FRAME) if c not in names]
        if missing:
            raise UidError(f"{where} has no column {', '.join(missing)} (its columns: {', '.join(names)})")
        wanted = [STATE, ACTION, EPISODE, FRAME] + [c for c in (REWARD, DONE, extra) if c and c in names]
        try:
            table = pq.read_table(f, columns=list(dict.fromkeys(wanted)))
        except Exception as exc:  # noqa: BLE001
            raise UidError(f"{where} is not a readable parquet file ({exc})") from None
        for name in table.column_names:
            column = table.column(name)
            if name == extra and name not in (STATE, ACTION, EPISODE, FRAME, REWARD, DONE):
                named = tasks if name == "task_index" else None
                values = np.array([_label(v, named) for v in column.to_pylist()], dtype=object)
            else:
                values = _numbers(pa, pc, column, name, where)
            parts.setdefault(name, []).append(values)
        for name in (REWARD, DONE, extra):
            if name and name in parts and len(parts[name]) != len(parts[STATE]):
                raise UidError(f"{where} has no column {name} while other data files do")
    for name in (REWARD, DONE):
        if name in parts and any(p.shape[1] != 1 for p in parts[name]):
            raise UidError(f"{root}: column {name} must hold one number per frame")
    dims = {name: {p.shape[1] for p in parts[name]} for name in (STATE, ACTION)}
    for name, sizes in dims.items():
        if len(sizes) != 1:
            raise UidError(f"{root}: {name} has different sizes {sorted(sizes)} in different data files")
    return {name: np.concatenate(p) for name, p in parts.items()}


def _where(episodes: np.ndarray, frames: np.ndarray, row: int) -> str:
    return f"episode {int(episodes[row])}, frame {int(frames[row])}"


def _check_finite(data: dict[str, np.ndarray], root: Path) -> None:
    for name in (STATE, ACTION, REWARD):
        if name not in data:
            continue
        bad = ~np.isfinite(data[name].astype(np.float64))
        if bad.any():
            row, col = (int(v) for v in np.argwhere(bad)[0])
            raise UidError(
                f"{root}: {name} has a non-finite value ({data[name][row, col]}) at "
                f"{_where(data[EPISODE][:, 0], data[FRAME][:, 0], row)}; remove or fix that frame"
            )


def _order(data: dict[str, np.ndarray], root: Path) -> tuple[np.ndarray, np.ndarray]:
    """(row order by episode then frame, [E + 1] episode starts in that order); frames consecutive."""
    for name in (EPISODE, FRAME):
        if data[name].shape[1] != 1 or not np.all(data[name] == np.round(data[name])):
            raise UidError(f"{root}: column {name} must hold one integer per frame")
    ep, fr = data[EPISODE][:, 0].astype(np.int64), data[FRAME][:, 0].astype(np.int64)
    order = np.lexsort((fr, ep))
    ep, fr = ep[order], fr[order]
    starts = np.flatnonzero(np.r_[True, ep[1:] != ep[:-1]])
    bad = np.flatnonzero((fr[1:] != fr[:-1] + 1) & (ep[1:] == ep[:-1]))
    if bad.size:
        e = int(ep[bad[0]])
        frames = fr[ep == e]
        raise UidError(
            f"{root}: frame_index is not consecutive within episode {e} (after frame {int(fr[bad[0]])} comes "
            f"{int(fr[bad[0] + 1])}; the episode's frames run {int(frames.min())}..{int(frames.max())} with "
            f"{frames.size} rows): is a data file missing or duplicated?"
        )
    return order, np.r_[starts, ep.size]


def _check_lengths(meta: dict[int, dict[str, Any]], ids: np.ndarray, lengths: np.ndarray, root: Path) -> None:
    if not meta:
        return
    absent = sorted(set(meta) - set(ids.tolist()))
    unlisted = sorted(set(ids.tolist()) - set(meta))
    if absent or unlisted:
        what = (
            f"episode(s) {absent[:5]} are listed in the episodes metadata but have no frames under data/"
            if absent
            else f"episode(s) {unlisted[:5]} have frames under data/ but are not in the episodes metadata"
        )
        raise UidError(f"{root}: {what}; is the dataset complete?")
    for e, n in zip(ids.tolist(), lengths.tolist()):
        listed = meta[e].get("length")
        if isinstance(listed, int) and listed != n:
            raise UidError(f"{root}: episode {e} has {n} frames under data/ but length {listed} in its metadata")


# --- sources ---------------------------------------------------------------------------------------


def _label(value: Any, tasks: dict[int, str] | None = None) -> str:
    if isinstance(value, list | tuple | np.ndarray):
        return ", ".join(_label(v, tasks) for v in value)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if tasks is not None and isinstance(value, int) and value in tasks:
        return tasks[value]
    return str(value)


def _row_labels(
    key: str | None,
    explicit: bool,
    meta: dict[int, dict[str, Any]],
    data: dict[str, np.ndarray],
    ids: np.ndarray,
    starts: np.ndarray,
    order: np.ndarray,
    tasks: dict[int, str],
    root: Path,
) -> list[str] | None:
    """One source label per row (in episode order), or None for one source per dataset."""
    if key is None:
        return None
    lengths = np.diff(starts)
    if any(key in m for m in meta.values()):
        missing = [int(e) for e in ids if key not in meta.get(int(e), {})]
        if missing:
            raise UidError(
                f"{root}: episode(s) {', '.join(map(str, missing[:10]))}{' ...' if len(missing) > 10 else ''} "
                f"have no {key!r} field in the episodes metadata while {len(ids) - len(missing)} do; label "
                f"every episode, or none (one source per dataset)"
            )
        per_episode = [_label(meta[int(e)][key], tasks if key == "task_index" else None) for e in ids]
        return [lab for lab, n in zip(per_episode, lengths) for _ in range(int(n))]
    if key in data:  # a per-frame column: text labels (_frames), or numbers when it is a column uidil reads
        values = data[key][order]
        return [_label(v) for v in values.reshape(len(values), -1)[:, 0]]
    if not explicit:
        return None
    fields = sorted({k for m in meta.values() for k in m})
    raise UidError(
        f"{root} has no episodes-metadata field or data column {key!r} for --source-key (episode fields: "
        f"{', '.join(fields) or 'none'}; columns read: see meta/info.json features)"
    )


# --- import ----------------------------------------------------------------------------------------


def _check_task(task: str | None, env_kwargs: dict[str, Any], obs_dim: int, act_dim: int, root: Path) -> None:
    from uidil.envs.registry import TASKS, check_fits, task_spec

    if task in TASKS:  # another gymnasium id is kept as a name: uidil cannot build it to check sizes
        check_fits(task_spec(task, env_kwargs), obs_dim, act_dim, what=f"LeRobot dataset {root}")


def import_lerobot(
    path: PathLike,
    *,
    task: str | None = None,
    source_key: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> Demonstrations:
    """Read the LeRobot dataset folder ``path`` (codebase v2.0, v2.1 or v3.0) into uidil.

    ``task``: the uidil task the frames come from (sizes checked when uidil knows it; it must agree
    with the task a uidil export recorded). ``source_key``: the episodes-metadata field or per-frame
    column naming each episode's demonstrator (default: ``uidil_source`` where the episodes carry
    it, else one source named after the folder). Notes on what was not read are in
    ``metadata["importer"]["notes"]``.
    """
    root = Path(path)
    info = _info(root)
    pa, pq, pc = _pyarrow()
    version = str(info["codebase_version"])
    features: dict[str, Any] = info["features"]
    uidil_path = root / UIDIL_META
    extra = _json(uidil_path, root) if uidil_path.is_file() else {}
    if not isinstance(extra, dict):
        raise UidError(f"{root}: {UIDIL_META} must be a JSON object")
    key = source_key or SOURCE_FIELD
    meta_rows = _episodes_meta(pq, root, version, {key})
    tasks = _tasks(pq, root, version)
    data = _frames(pa, pq, pc, root, key, tasks)
    if data[STATE].shape[0] == 0:
        raise UidError(f"{root} has no frames under data/")
    _check_finite(data, root)
    order, starts = _order(data, root)
    ep_sorted = data[EPISODE][order, 0].astype(np.int64)
    ids, lengths = ep_sorted[starts[:-1]], np.diff(starts)
    _check_lengths(meta_rows, ids, lengths, root)
    obs, act = data[STATE][order], data[ACTION][order]
    recorded = extra.get("task") if isinstance(extra.get("task"), str) else None
    if task is not None and recorded is not None and task != recorded:
        raise UidError(f"{root} was exported from task {recorded}, not {task}: drop --task or pass --task {recorded}")
    task = task if task is not None else recorded
    meta: dict[str, Any] = dict(extra["metadata"]) if isinstance(extra.get("metadata"), dict) else {}
    if env_kwargs is None:
        env_kwargs = meta["env_kwargs"] if isinstance(meta.get("env_kwargs"), dict) else {}
    _check_task(task, env_kwargs, obs.shape[1], act.shape[1], root)

    n = obs.shape[0]
    ends = starts[1:] - 1
    end = np.zeros(n, bool)
    end[ends] = True
    notes = []
    terminated = np.zeros(n, bool)
    if DONE in data:
        done = data[DONE][order, 0]
        if not np.isin(done, (0, 1)).all():
            raise UidError(f"{root}: next.done must hold booleans (0/1), got values {np.unique(done)[:5].tolist()}")
        done = done.astype(bool)
        terminated[ends] = done[ends]
        early = np.unique(ep_sorted[done & ~end])
        if early.size:
            notes.append(
                f"next.done is true before the last frame in {early.size} episode(s) (e.g. episode "
                f"{int(early[0])}); only each episode's last frame decides whether it terminated"
            )
    else:
        notes.append("the dataset has no next.done feature: every episode is taken as truncated")
    nxt = obs.copy()
    nxt[:-1][~end[:-1]] = obs[1:][~end[:-1]]  # the following frame's state; unknown after an episode's last

    labels = _row_labels(key, source_key is not None, meta_rows, data, ids, starts, order, tasks, root)
    default = root.resolve().name or "lerobot"
    names: tuple[str, ...]
    if labels is None:
        source, names = np.zeros(n, np.int64), (default,)
    else:
        found = list(dict.fromkeys(labels))
        order_names = (
            [str(s) for s in extra.get("source_names", [])] if isinstance(extra.get("source_names"), list) else []
        )
        names = tuple(order_names if order_names and set(found) <= set(order_names) else found)
        index = {s: i for i, s in enumerate(names)}
        source = np.array([index[s] for s in labels], np.int64)

    images = [k for k, f in features.items() if isinstance(f, dict) and f.get("dtype") in ("image", "video")]
    unread = [k for k in features if k not in images and k not in (STATE, ACTION, REWARD, DONE, *BOOKKEEPING)]
    if images:
        notes.append(f"not read: the image/video feature(s) {', '.join(images)} (uidil reads observation.state only)")
    if unread:
        notes.append(f"not read: the feature(s) {', '.join(unread)}")
    meta["importer"] = {
        "format": "lerobot",
        "path": str(root.resolve()),
        "codebase_version": version,
        "fps": info.get("fps"),
        "robot_type": info.get("robot_type"),
        "tasks": [tasks[i] for i in sorted(tasks)],
        "source_key": key if labels is not None else None,
        "ignored_features": images + unread,
        "notes": notes,
        "before": meta.get("importer"),
    }
    meta["task"], meta["env_kwargs"] = task, dict(env_kwargs)
    meta.setdefault("sources", {})
    for name in names:
        meta["sources"].setdefault(name, {"lerobot_dataset": str(root.resolve())})
    try:
        return Demonstrations(
            observations=obs,
            actions=act,
            next_observations=nxt,
            next_known=~end,
            terminated=terminated,
            truncated=end & ~terminated,
            rewards=data[REWARD][order, 0] if REWARD in data else None,
            source=source,
            source_names=names,
            task=task,
            metadata=meta,
        )
    except UidError as exc:
        raise UidError(f"{root}: {exc}") from None


# --- export ----------------------------------------------------------------------------------------


def resolve_fps(demos: Demonstrations, fps: float | None = None) -> tuple[float, str | None]:
    """The frame rate to write: ``fps``, else the demonstrations' metadata's (``fps``, or the one a
    LeRobot import recorded), else 20; with a note when it is the default."""
    if fps is not None:
        if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
            raise UidError(f"--fps must be a positive number, got {fps!r}")
        return float(fps), None
    found: Any = demos.metadata.get("fps")
    importer = demos.metadata.get("importer")
    while found is None and isinstance(importer, dict):
        found, importer = importer.get("fps"), importer.get("before")
    if isinstance(found, int | float) and not isinstance(found, bool) and math.isfinite(found) and found > 0:
        return float(found), None
    return float(DEFAULT_FPS), (
        f"the demonstrations record no frame rate: wrote fps {DEFAULT_FPS} (timestamps = frame / fps); "
        f"pass --fps to choose it"
    )


def _check_exportable(demos: Demonstrations) -> None:
    """A LeRobot episode is one observation sequence with one source (ours): refuse what it cannot hold."""
    from uidil.data.demos import check_one_sequence_per_episode

    check_one_sequence_per_episode(demos, "LeRobot")


def _target(path: Path, overwrite: bool) -> None:
    if path.exists() and not path.is_dir():
        raise UidError(f"--out {path} is a file; give the LeRobot dataset folder to write")
    if path.is_dir() and any(path.iterdir()):
        if not overwrite:
            raise UidError(f"{path} already exists and is not empty; pass --overwrite to replace it")
        if not (path / "meta" / "info.json").is_file():
            raise UidError(
                f"{path} is not a LeRobot dataset (no meta/info.json): not replacing it with --overwrite; "
                f"choose another --out"
            )


def _feature(dtype: str, dim: int, names: list[str] | None = None) -> dict[str, Any]:
    return {"dtype": dtype, "shape": [dim], "names": names}


def _stats(values: np.ndarray) -> dict[str, list[Any]]:
    v = values.astype(np.float64).reshape(len(values), -1)
    return {
        "min": v.min(axis=0).tolist(),
        "max": v.max(axis=0).tolist(),
        "mean": v.mean(axis=0).tolist(),
        "std": v.std(axis=0).tolist(),
        "count": [len(v)],
    }


def _write(pa: Any, pq: Any, folder: Path, demos: Demonstrations, fps: float) -> None:
    bounds = demos.episode_bounds()
    source = cast(np.ndarray, demos.source)  # Demonstrations.__post_init__ always sets source
    task_text = demos.task or "unknown"
    fps_out: float | int = int(fps) if float(fps).is_integer() else fps
    features = {
        STATE: _feature("float32", demos.obs_dim, [f"state_{i}" for i in range(demos.obs_dim)]),
        ACTION: _feature("float32", demos.act_dim, [f"action_{i}" for i in range(demos.act_dim)]),
        **({REWARD: _feature("float32", 1)} if demos.rewards is not None else {}),
        DONE: _feature("bool", 1),
        "timestamp": _feature("float32", 1),
        FRAME: _feature("int64", 1),
        EPISODE: _feature("int64", 1),
        "index": _feature("int64", 1),
        "task_index": _feature("int64", 1),
    }

    def vectors(values: np.ndarray) -> Any:  # LeRobot: a feature of shape [1] is a scalar column
        flat = np.ascontiguousarray(values, dtype=np.float32)
        if flat.shape[1] == 1:
            return pa.array(flat[:, 0], pa.float32())
        return pa.FixedSizeListArray.from_arrays(pa.array(flat.reshape(-1), pa.float32()), flat.shape[1])

    episodes, stats = [], []
    for i, (a, b) in enumerate(bounds):
        n = b - a
        frame = np.arange(n, dtype=np.int64)
        done = np.zeros(n, bool)
        done[-1] = bool(demos.terminated[b - 1])
        columns: dict[str, np.ndarray] = {
            STATE: demos.observations[a:b],
            ACTION: demos.actions[a:b],
            **({REWARD: demos.rewards[a:b]} if demos.rewards is not None else {}),
            DONE: done,
            "timestamp": (frame / fps).astype(np.float32),
            FRAME: frame,
            EPISODE: np.full(n, i, np.int64),
            "index": np.arange(a, b, dtype=np.int64),
            "task_index": np.zeros(n, np.int64),
        }
        arrays = {k: vectors(v) if k in (STATE, ACTION) else pa.array(v) for k, v in columns.items()}
        file = folder / DATA_PATH.format(episode_chunk=i // CHUNKS_SIZE, episode_index=i)
        file.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.table(arrays), file)
        episodes.append({EPISODE: i, "tasks": [task_text], "length": n, SOURCE_FIELD: demos.source_names[source[a]]})
        stats.append({EPISODE: i, "stats": {k: _stats(v) for k, v in columns.items()}})
    info = {
        "codebase_version": WRITE_VERSION,
        "robot_type": None,
        "total_episodes": len(bounds),
        "total_frames": demos.n,
        "total_tasks": 1,
        "total_videos": 0,
        "total_chunks": (len(bounds) + CHUNKS_SIZE - 1) // CHUNKS_SIZE,
        "chunks_size": CHUNKS_SIZE,
        "fps": fps_out,
        "splits": {"train": f"0:{len(bounds)}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": features,
    }
    uidil = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "source_names": list(demos.source_names),
        "task": demos.task,
        "metadata": demos.metadata,
    }
    lines = lambda rows: "".join(json.dumps(r) + "\n" for r in rows)  # noqa: E731
    meta = folder / "meta"
    meta.mkdir(parents=True, exist_ok=True)
    (meta / "info.json").write_text(json.dumps(info, indent=4) + "\n")
    (meta / "episodes.jsonl").write_text(lines(episodes))
    (meta / "episodes_stats.jsonl").write_text(lines(stats))
    (meta / "tasks.jsonl").write_text(lines([{"task_index": 0, "task": task_text}]))
    (folder / UIDIL_META).write_text(json.dumps(uidil, indent=1) + "\n")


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


def export_lerobot(demos: Demonstrations, path: PathLike, overwrite: bool = False, fps: float | None = None) -> Path:
    """Write ``demos`` as a LeRobot dataset (codebase v2.1) in the folder ``path`` and return it.

    One episode per uidil episode and one parquet file per episode (``observation.state``,
    ``action``, ``next.reward`` when rewards are known, ``next.done`` true on a terminated episode's
    last frame, and LeRobot's bookkeeping columns), ``meta/info.json``, ``meta/episodes.jsonl`` (with
    each episode's source as ``uidil_source``), ``meta/episodes_stats.jsonl``, ``meta/tasks.jsonl``
    (one task: the uidil task name) and ``meta/uidil.json``. ``fps``: see :func:`resolve_fps`. The
    folder is written beside ``path`` and moved there only when complete; an existing non-empty
    folder is replaced only with ``overwrite``, and only when it is a LeRobot dataset.
    """
    pa, pq, _ = _pyarrow()
    final = Path(path)
    _check_exportable(demos)
    rate, _ = resolve_fps(demos, fps)
    _target(final, overwrite)
    tmp = final.parent / f".{final.name}.{uuid.uuid4().hex[:8]}.tmp"
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp.mkdir()
        _write(pa, pq, tmp, demos, rate)
        _replace(tmp, final)
    except OSError as exc:
        raise UidError(f"cannot write LeRobot dataset {final}: {exc.strerror or exc}; choose another --out") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final
