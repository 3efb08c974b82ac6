"""Snapshots of a running environment, so that a resumed run continues exactly where it stopped.

A MuJoCo task's state is a full copy of its ``MjData`` (not only the integration state: gymnasium
reads quantities such as body positions that ``mj_step`` left from the previous step) and the
generator its resets draw from; other tasks keep theirs in plain attributes (numbers and arrays), copied as they
are. Restoring a snapshot into a freshly made copy of the same task gives the same future steps.
"""

from __future__ import annotations

import copy
import pickle
from typing import Any

import numpy as np


def _physics(env: Any):
    model, data = getattr(env, "model", None), getattr(env, "data", None)
    try:
        import mujoco
    except ImportError:  # pragma: no cover - mujoco is a dependency
        return None
    if isinstance(model, mujoco.MjModel) and isinstance(data, mujoco.MjData):
        return mujoco, model, data
    return None


def get_state(env: Any) -> dict[str, Any]:
    """The state of ``env`` (a bare, unwrapped environment) as plain data."""
    state: dict[str, Any] = {"rng": copy.deepcopy(env.np_random.bit_generator.state)}
    phys = _physics(env)
    if phys is not None:
        state["mujoco"] = pickle.dumps(phys[2])
    else:
        state["attrs"] = {
            k: copy.deepcopy(v)
            for k, v in vars(env).items()
            if isinstance(v, (np.ndarray, int, float, bool, np.generic)) and not k.startswith("__")
        }
    return state


def set_state(env: Any, state: dict[str, Any]) -> None:
    """Put ``env`` (a bare environment of the same task) in the snapshot's state."""
    env.np_random.bit_generator.state = copy.deepcopy(state["rng"])
    if "mujoco" in state:
        mujoco, model, data = _physics(env)
        mujoco.mj_copyData(data, model, pickle.loads(state["mujoco"]))
    else:
        for k, v in state["attrs"].items():
            setattr(env, k, copy.deepcopy(v))


def venv_state(venv: Any, obs: np.ndarray, rng: np.random.Generator) -> dict[str, Any]:
    """The state of a :class:`~uidil.envs.vector.SerialVecEnv` mid-rollout: every copy, the
    running episode returns and lengths, the current observations and the action-noise generator."""
    return {
        "envs": [get_state(e) for e in venv._raw],
        "ret": venv._ret.copy(),
        "len": venv._len.copy(),
        "obs": np.array(obs, copy=True),
        "rng": copy.deepcopy(rng.bit_generator.state),
    }


def set_venv_state(venv: Any, state: dict[str, Any], rng: np.random.Generator) -> np.ndarray:
    """Restore :func:`venv_state` into ``venv`` (same task and size) and ``rng``; returns the observations."""
    if len(state["envs"]) != len(venv._raw):
        raise ValueError(f"snapshot of {len(state['envs'])} environments, this collector has {len(venv._raw)}")
    for e, s in zip(venv._raw, state["envs"]):
        set_state(e, s)
    venv._ret[:] = state["ret"]
    venv._len[:] = state["len"]
    rng.bit_generator.state = copy.deepcopy(state["rng"])
    return np.array(state["obs"], copy=True)
