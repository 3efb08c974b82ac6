"""The task registry: which gymnasium environments uidil knows, and how their sizes are read.

A task name is a gymnasium id such as ``HalfCheetah-v5``; ``uidil/...`` tasks are this package's
own, ``robosuite/...`` ones are built by :mod:`uidil.envs.robosuite_nut` (the robosuite extra).
Keyword arguments that gymnasium's constructor accepts can be set from the command line
(``--env-kwarg KEY=VALUE``); they change the observation size in some cases (Ant's contact
forces), so sizes are read off a built environment.
"""

from __future__ import annotations

import ast
import difflib
import functools
import importlib
import json
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

from uidil.errors import UidError

#: Tasks and the keyword arguments uidil passes by default.
#: ``Ant-v4`` is built with contact forces so that its 111-dim observation matches the UID
#: authors' Ant files (gym ``Ant-v2``); ``--env-kwarg use_contact_forces=False`` gives the 27-dim one.
TASKS: dict[str, dict[str, Any]] = {
    "HalfCheetah-v5": {},
    "HalfCheetah-v4": {},
    "Walker2d-v5": {},
    "Walker2d-v4": {},
    "Hopper-v5": {},
    "Hopper-v4": {},
    "Ant-v5": {},
    "Ant-v4": {"use_contact_forces": True},
    # Not paper tasks: small enough for learning tests that run in seconds.
    "Pendulum-v1": {},
    "uidil/PointGoal-v0": {},
    "uidil/CueRecall-v0": {},  # a cue shown at the first step decides the last step's action (sequence clones)
    # RoboSuite Nut Assembly laid out like the VILD/UID human demonstrations (needs the
    # robosuite extra; see uidil.envs.robosuite_nut and docs/tasks/nutassembly.md).
    "robosuite/NutAssemblyRound": {},
}


@dataclass(frozen=True)
class TaskSpec:
    """Sizes of a task as built with the given keyword arguments."""

    name: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    obs_dim: int = 0
    act_dim: int = 0
    action_low: tuple[float, ...] = ()
    action_high: tuple[float, ...] = ()
    max_episode_steps: int = 1000


def parse_env_kwargs(items: list[str] | None) -> dict[str, Any]:
    """Parse ``KEY=VALUE`` strings; values are read as JSON or Python literals, else kept as text."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise UidError(f"--env-kwarg expects KEY=VALUE, got {item!r} (e.g. --env-kwarg ctrl_cost_weight=0.1)")
        value: Any
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            try:
                value = ast.literal_eval(raw)
            except (ValueError, SyntaxError):
                value = raw
        if not_finite(value) or raw.strip().lower().lstrip("+-") in ("nan", "inf", "infinity"):
            raise UidError(
                f"--env-kwarg {key.strip()}={raw}: not a finite number (NaN and infinity are refused: "
                f"they would not survive config.json)"
            )
        out[key.strip()] = value
    return out


def not_finite(value: Any) -> bool:
    """A float that is NaN or infinite, anywhere inside lists, tuples and dicts."""
    if isinstance(value, float):
        return not math.isfinite(value)
    if isinstance(value, (list, tuple)):
        return any(not_finite(v) for v in value)
    if isinstance(value, dict):
        return any(not_finite(v) for v in value.values())
    return False


def gym_id(name: str) -> str:
    """The gymnasium id of a task name; ``module:EnvId`` imports ``module`` first (which registers
    its environments, like rl-zoo's ``--gym-packages``) and gives ``EnvId``."""
    if ":" not in name:
        return name
    module, _, env_id = name.partition(":")
    if not module or not env_id:
        raise UidError(f"task {name!r}: expected module:EnvId, e.g. my_package.envs:MyEnv-v0")
    try:
        importlib.import_module(module)
    except ImportError as exc:
        raise UidError(f"task {name}: cannot import module {module!r} ({exc}); install it, or check the name") from None
    return env_id


def check_task_name(name: str) -> str:
    """Accept uidil's tasks (:data:`TASKS`, with their defaults), any id registered with gymnasium
    (``Humanoid-v5``) and ``module:EnvId``; anything else is refused with the closest names."""
    if name in TASKS:
        return name
    import gymnasium as gym

    env_id = gym_id(name)
    if env_id in gym.registry:
        return name
    known = sorted(set(TASKS) | {i for i in gym.registry if "/" not in i or i.startswith("uidil/")})
    lower = {k.lower(): k for k in known}
    close = [lower[c] for c in difflib.get_close_matches(env_id.lower(), list(lower), n=3, cutoff=0.5)]
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    where = f" (module {name.partition(':')[0]} was imported but registers no {env_id!r})" if ":" in name else ""
    raise UidError(
        f"unknown task {name!r}{where}.{hint} uidil's tasks: {', '.join(sorted(TASKS))}; any id registered "
        f"with gymnasium (e.g. Humanoid-v5) or module:EnvId (the module registers it) works too."
    )


def task_kwargs(name: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    check_task_name(name)
    kw = {**TASKS.get(name, {}), **(overrides or {})}
    limit = kw.get("max_episode_steps")
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit <= 0):
        raise UidError(
            f"max_episode_steps must be a positive integer, got {limit!r} (e.g. --env-kwarg max_episode_steps=500)"
        )
    return kw


def check_steps(name: str, kwargs: dict[str, Any] | None = None) -> None:
    """Build the task and take one step, so that a keyword argument it accepts at construction but
    cannot use (``forward_reward_weight=abc``) fails here, before anything is written."""
    import numpy as np

    env = make_env(name, kwargs)
    try:
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape, dtype=env.action_space.dtype))
    except UidError:
        raise
    except Exception as exc:  # noqa: BLE001 - whatever the task raises, said in one line
        raise UidError(
            f"task {name} fails to step with keyword arguments {kwargs or {}}: {type(exc).__name__}: {exc}"
        ) from None
    finally:
        env.close()


#: simultaneous copies of a task whose every copy holds a heavy simulation (robosuite: about 180 MB each), where
#: an evaluation of many episodes runs them in rounds; other tasks build one copy per episode at once
HEAVY_COPIES = {"robosuite/": 10}


def copies_at_once(name: str, episodes: int) -> int:
    """How many copies of task ``name`` an evaluation of ``episodes`` episodes builds at once."""
    for prefix, cap in HEAVY_COPIES.items():
        if name.startswith(prefix):
            return max(1, min(episodes, cap))
    return episodes


def make_env(name: str, kwargs: dict[str, Any] | None = None, **make_kwargs: Any):
    """Build one gymnasium environment of a registered task (with its TimeLimit wrapper)."""
    import gymnasium as gym

    kw = task_kwargs(name, kwargs)
    if name.startswith("uidil/"):
        from uidil.envs import toy

        toy.register()
    if name.startswith("robosuite/"):
        from uidil.envs import robosuite_nut

        robosuite_nut.require_robosuite()  # without robosuite: one line saying how to install it
        robosuite_nut.register()
    env_id = gym_id(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return gym.make(env_id, disable_env_checker=True, **kw, **make_kwargs)
        except TypeError as exc:
            raise UidError(f"task {name} does not accept these keyword arguments {kw}: {exc}") from exc


def _freeze(kwargs: dict[str, Any]) -> str:
    return json.dumps(kwargs, sort_keys=True, default=str)


@functools.lru_cache(maxsize=64)
def _spec_cached(name: str, frozen: str) -> TaskSpec:
    kwargs = json.loads(frozen)
    env = make_env(name, kwargs)
    try:
        obs_shape = env.observation_space.shape
        act_shape = env.action_space.shape
        if obs_shape is None or len(obs_shape) != 1 or act_shape is None or len(act_shape) != 1:
            raise UidError(f"task {name} must have flat Box observation and action spaces")
        return TaskSpec(
            name=name,
            kwargs=task_kwargs(name, kwargs),
            obs_dim=int(obs_shape[0]),
            act_dim=int(act_shape[0]),
            action_low=tuple(float(x) for x in env.action_space.low),
            action_high=tuple(float(x) for x in env.action_space.high),
            max_episode_steps=int(env.spec.max_episode_steps or 1000),
        )
    finally:
        env.close()


def task_spec(name: str, kwargs: dict[str, Any] | None = None) -> TaskSpec:
    """Sizes and limits of a task (cached per name and keyword arguments)."""
    check_task_name(name)
    return _spec_cached(name, _freeze(task_kwargs(name, kwargs)))


def check_fits(spec: TaskSpec, obs_dim: int, act_dim: int, what: str = "demonstration set") -> None:
    """Refuse data whose observation or action size does not fit the task, naming both sizes."""
    if obs_dim != spec.obs_dim or act_dim != spec.act_dim:
        hint = ""
        if spec.name.startswith("Ant") and obs_dim == 111:
            hint = " (111-dim Ant observations need contact forces: use --task Ant-v4)"
        raise UidError(
            f"{what} does not fit task {spec.name}: it has observation size {obs_dim} and action size "
            f"{act_dim}, the task has observation size {spec.obs_dim} and action size {spec.act_dim}{hint}"
        )
