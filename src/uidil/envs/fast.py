"""Direct stepping of gymnasium's MuJoCo tasks, without gymnasium's per-step Python.

gymnasium's ``HalfCheetah-v5`` and ``Walker2d-v5`` spend about a quarter of each step outside
MuJoCo: ``do_simulation``'s shape check, ``_get_obs``, ``_get_rew``, the ``info`` dict, property
look-ups. :class:`DirectStepper` steps the same environments' own ``model``/``data`` with
``mujoco.mj_step(..., nstep=frame_skip)`` and ``mj_rnePostConstraint`` (exactly what gymnasium's
``_step_mujoco_simulation`` calls), then computes the observations, rewards and terminations of all
copies at once with NumPy, with the same float64 arithmetic in the same order as gymnasium's code,
so the results are bit-identical (``tests/test_envs.py`` checks it over thousands of steps with
resets). Resets still go through gymnasium (``env.reset()``), so its random initial states and
seeding are untouched.

Only what is reproduced here takes this path: the exact gymnasium classes below, gymnasium 1.x, no
rendering, and keyword arguments from :data:`SUPPORTED_KWARGS` (their values are read off the
built environment). Anything else (another task or version, an ``xml_file``, a ``frame_skip``, a
render mode, ...) returns ``None`` from :func:`direct_stepper` and the caller steps gymnasium.
Set ``UIDIL_DIRECT_STEP=0`` in the environment to force gymnasium everywhere.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

#: Keyword arguments (as passed to ``gym.make``) whose effect :class:`DirectStepper` reproduces.
SUPPORTED_KWARGS: dict[str, frozenset[str]] = {
    "HalfCheetah-v5": frozenset(
        {
            "forward_reward_weight",
            "ctrl_cost_weight",
            "reset_noise_scale",
            "exclude_current_positions_from_observation",
            "max_episode_steps",
        }
    ),
    "Walker2d-v5": frozenset(
        {
            "forward_reward_weight",
            "ctrl_cost_weight",
            "healthy_reward",
            "terminate_when_unhealthy",
            "healthy_z_range",
            "healthy_angle_range",
            "reset_noise_scale",
            "exclude_current_positions_from_observation",
            "max_episode_steps",
        }
    ),
}


def enabled() -> bool:
    """Whether direct stepping may be used (``UIDIL_DIRECT_STEP=0`` turns it off)."""
    return os.environ.get("UIDIL_DIRECT_STEP", "1").strip().lower() not in ("0", "false", "no", "off")


def _env_class(task: str):
    if task == "HalfCheetah-v5":
        from gymnasium.envs.mujoco.half_cheetah_v5 import HalfCheetahEnv

        return HalfCheetahEnv
    if task == "Walker2d-v5":
        from gymnasium.envs.mujoco.walker2d_v5 import Walker2dEnv

        return Walker2dEnv
    return None


def supported(task: str, kwargs: dict[str, Any] | None, raw_envs: list) -> bool:
    """Whether :class:`DirectStepper` reproduces ``task`` built with ``kwargs`` (``raw_envs``: unwrapped)."""
    if task not in SUPPORTED_KWARGS or not raw_envs:
        return False
    if set(kwargs or {}) - SUPPORTED_KWARGS[task]:
        return False
    try:
        import gymnasium
        import mujoco  # noqa: F401
    except ImportError:  # pragma: no cover - gymnasium's MuJoCo tasks need both
        return False
    if not gymnasium.__version__.startswith("1."):
        return False
    cls = _env_class(task)
    if cls is None:
        return False
    for env in raw_envs:
        # exact class (a subclass may override step), no rendering, the default frame skip and model
        if type(env) is not cls or getattr(env, "render_mode", None) is not None:
            return False
        if getattr(env, "frame_skip", None) != (5 if task == "HalfCheetah-v5" else 4):
            return False
        if env.model.nu != env.action_space.shape[0]:
            return False
    return True


class DirectStepper:
    """Steps ``raw_envs`` (unwrapped gymnasium MuJoCo environments of one task) in place."""

    def __init__(self, task: str, raw_envs: list) -> None:
        import mujoco

        self._mj_step = mujoco.mj_step
        self._mj_rne = mujoco.mj_rnePostConstraint
        self.task = task
        self.envs = raw_envs
        e0 = raw_envs[0]
        self.n = len(raw_envs)
        self.nq, self.nv = e0.model.nq, e0.model.nv
        self.frame_skip = int(e0.frame_skip)
        self.models = [e.model for e in raw_envs]
        self.datas = [e.data for e in raw_envs]
        # views into each copy's MjData (valid as long as the data lives; gymnasium's resets write
        # into the same arrays)
        self._ctrl = [d.ctrl for d in self.datas]
        self._qpos = [d.qpos for d in self.datas]
        self._qvel = [d.qvel for d in self.datas]
        # gymnasium's dt property: model.opt.timestep * frame_skip, per copy
        self.dt = np.array([e.model.opt.timestep * e.frame_skip for e in raw_envs], np.float64)
        self.forward_w = np.array([e._forward_reward_weight for e in raw_envs], np.float64)
        self.ctrl_w = np.array([e._ctrl_cost_weight for e in raw_envs], np.float64)
        self.skip = 1 if e0._exclude_current_positions_from_observation else 0
        if any((1 if e._exclude_current_positions_from_observation else 0) != self.skip for e in raw_envs):
            raise ValueError("every copy must have the same observation layout")
        self.walker = task.startswith("Walker2d")
        if self.walker:
            self.healthy_w = np.array([e._healthy_reward for e in raw_envs], np.float64)
            self.terminate = np.array([bool(e._terminate_when_unhealthy) for e in raw_envs])
            self.z_lo = np.array([e._healthy_z_range[0] for e in raw_envs], np.float64)
            self.z_hi = np.array([e._healthy_z_range[1] for e in raw_envs], np.float64)
            self.a_lo = np.array([e._healthy_angle_range[0] for e in raw_envs], np.float64)
            self.a_hi = np.array([e._healthy_angle_range[1] for e in raw_envs], np.float64)
        self.obs_dim = self.nq - self.skip + self.nv
        self._qpos_all = np.empty((self.n, self.nq), np.float64)
        self._qvel_all = np.empty((self.n, self.nv), np.float64)
        self._x_before = np.empty(self.n, np.float64)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of every copy with ``actions`` ``[n, act_dim]`` (float64, already clipped).

        Returns float64 observations ``[n, obs_dim]``, float64 rewards ``[n]`` and the terminated
        flags ``[n]``, each equal to what gymnasium's ``env.step`` returns for that copy.
        """
        mj_step, mj_rne, fs = self._mj_step, self._mj_rne, self.frame_skip
        qpos_all, qvel_all, x_before = self._qpos_all, self._qvel_all, self._x_before
        for i in range(self.n):
            qpos = self._qpos[i]
            x_before[i] = qpos[0]
            self._ctrl[i][:] = actions[i]
            mj_step(self.models[i], self.datas[i], nstep=fs)
            mj_rne(self.models[i], self.datas[i])
            qpos_all[i] = qpos
            qvel_all[i] = self._qvel[i]
        # _get_rew: forward_reward_weight * (x_after - x_before) / dt - ctrl_cost_weight * sum(a^2)
        x_velocity = (qpos_all[:, 0] - x_before) / self.dt
        forward = self.forward_w * x_velocity
        ctrl_cost = self.ctrl_w * np.sum(np.square(actions), axis=1)
        vel = qvel_all
        if self.walker:
            z, angle = qpos_all[:, 1], qpos_all[:, 2]
            healthy = (self.z_lo < z) & (z < self.z_hi) & (self.a_lo < angle) & (angle < self.a_hi)
            reward = (forward + healthy * self.healthy_w) - ctrl_cost
            terminated = ~healthy & self.terminate
            vel = np.clip(qvel_all, -10, 10)
        else:
            reward = forward - ctrl_cost
            terminated = np.zeros(self.n, bool)
        obs = np.concatenate((qpos_all[:, self.skip :], vel), axis=1)
        return obs, reward, terminated


def direct_stepper(task: str, kwargs: dict[str, Any] | None, raw_envs: list) -> DirectStepper | None:
    """A :class:`DirectStepper` for these environments, or ``None`` where gymnasium must step them."""
    if not enabled() or not supported(task, kwargs, raw_envs):
        return None
    return DirectStepper(task, raw_envs)
