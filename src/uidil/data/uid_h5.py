"""The UID authors' HDF5 files imported for a task (``uid demos import --format uid-h5``).

The files (:func:`uidil.data.formats.read_uid_h5`) do not say where an episode hit the time limit; the task
does: an episode that ends at its ``max_episode_steps`` is truncated, a shorter one terminated. This module
sits above :mod:`uidil.envs.registry`, which tells the task's limit and sizes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from uidil.data.demos import Demonstrations
from uidil.data.formats import DEFAULT_MAX_EPISODE_STEPS, PathLike, read_uid_h5, uid_h5_paths
from uidil.envs.registry import check_fits, task_spec
from uidil.errors import UidError


def import_uid_h5(
    paths: PathLike | Sequence[PathLike], task: str | None = None, env_kwargs: dict[str, Any] | None = None
) -> Demonstrations:
    """Import the UID authors' HDF5 files, one source per file (named after the file stem).

    An episode ending (mask 0) at the task's ``max_episode_steps`` (1000 without a task) is marked
    truncated, a shorter one terminated; a file whose last row has mask 1 is cut there (truncated).
    """
    files = uid_h5_paths(paths)
    if env_kwargs and task is None:
        raise UidError("environment keyword arguments need a task (--task)")
    spec = task_spec(task, env_kwargs) if task is not None else None
    max_steps = spec.max_episode_steps if spec is not None else DEFAULT_MAX_EPISODE_STEPS
    demos = read_uid_h5(files, max_steps)
    if spec is not None:
        check_fits(spec, demos.obs_dim, demos.act_dim, what=f"demonstrations in {', '.join(map(str, files))}")
    meta = {
        "importer": {"format": "uid-h5", "files": [str(p.resolve()) for p in files], "max_episode_steps": max_steps},
        "task": task,
        "env_kwargs": dict(env_kwargs or {}),
        "sources": demos.metadata["sources"],
    }
    return replace(demos, task=task, metadata=meta)
