"""RoboSuite Nut Assembly (round nut) laid out like the VILD/UID human demonstrations.

``robosuite/NutAssemblyRound``: robosuite 1.5's ``NutAssemblyRound`` with a Sawyer arm, adapted to
the ten RoboTurk demonstrations in ``../shared/data/roboturk-nutassembly-round`` (recorded with
robosuite 0.3): joint-velocity control at 100 Hz, the gripper held open, horizon 500, reward
10 x the reach stage of NutAssembly's staged rewards, and the files' 44-value observation.
docs/tasks/nutassembly.md lists every observation index, how it is computed, and how it was
checked against the files.

What is adapted so that robosuite 1.5 gives what the files hold (each measured on the files):

- positions are in robosuite 0.3's world frame, where the robot base stood at (0, 0, 0.913);
  robosuite 1.5 puts it at (-0.56, 0, 0.912);
- the grip site (``eef_pos``, and the distance the reach reward measures) sits 1.15 cm further
  along the gripper axis, where robosuite 0.3's gripper had it;
- the table is 1 mm lower (0.819), so that the resting nut is at z = 0.830 as in the files;
- the round nut is placed at x in [0.465, 0.47] (0.3 frame), y in [-0.225, -0.11], any rotation
  about z, already resting on the table;
- an action of 1 asks each joint for robosuite 0.3's Sawyer velocity-actuator limit
  (:data:`JOINT_VELOCITY_RANGE`), and the arm starts at robosuite 0.3's initial joint angles;
- the joint-velocity controller is robosuite's, with its 1.5.2 crash fixed
  (:func:`joint_velocity_fix`), proportional only, with gains (:data:`KP`) fitted to the files'
  velocity response; there is no air (its drag on placeholder inertias slowed the arm) and link 0
  no longer rubs on the base (a MuJoCo 3.9 contact that held joint 0 still).

Snapshots (:mod:`uidil.envs.snapshot`) save :attr:`NutAssemblyRoundEnv.physics_state`, 344
numbers, and restore the task exactly.

robosuite is imported only when the task is built: without it, building the task raises a
:class:`~uidil.errors.UidError` that says how to install it.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import os
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import h5py
import numpy as np
from gymnasium import spaces

from uidil.data.formats import load, read_uid_h5
from uidil.errors import UidError

TASK_ID = "robosuite/NutAssemblyRound"
HORIZON = 500
CONTROL_FREQ = 100
OBS_DIM = 44
ACT_DIM = 7
INSTALL_HINT = 'pip install -e ".[robosuite]" in a clone of uidil, or pip install "uidil[robosuite]"'
#: robosuite versions the adapter was written and checked against
SUPPORTED = ("1.5.",)

#: robosuite 0.3's Sawyer velocity actuators' ``ctrlrange`` (rad/s): the velocity action 1 asks for
JOINT_VELOCITY_RANGE = (1.74, 1.328, 1.957, 1.957, 3.485, 3.485, 4.545)
#: joint-velocity controller gains (torque per rad/s of velocity error): each joint closes about
#: the share of its velocity error per 10 ms step that the files show (robosuite 0.3's weak
#: velocity servos), fitted in docs/tasks/nutassembly.md
KP = (54.0, 30.0, 44.0, 22.5, 50.0, 6.8, 2.5)
#: what the files show, fitted as v(t+1) - v(t) = share * (JOINT_VELOCITY_RANGE * a(t) - v(t))
FILE_VELOCITY_SHARE = (0.0712, 0.0715, 0.1617, 0.1035, 0.2514, 0.0597, 0.0202)
#: robosuite 0.3's Sawyer initial joint angles (1.5 starts joint 6 at -1.57 instead of 3.3161)
INIT_QPOS = (0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161)
#: where robosuite 0.3 put the robot base: positions are reported in that frame
BASE_POS_V03 = np.array([0.0, 0.0, 0.913])
#: robosuite 0.3's grip site lay this far (m) beyond 1.5's along the grip site's z axis
GRIP_SITE_SHIFT = 0.0115
#: table top height in robosuite 1.5's world (its default 0.82 puts the nut 1 mm above the files')
TABLE_Z = 0.819
#: round-nut placement in robosuite 1.5's world (table centre at x = 0): x in the 0.3 frame is x + 0.56
NUT_X_RANGE = (-0.095, -0.09)
NUT_Y_RANGE = (-0.225, -0.11)
#: the nut body's height above the table top when it rests flat (its plates are 2 cm thick)
NUT_REST_HEIGHT = 0.01
#: gripper command held at every step: fully open (robosuite's -1)
GRIPPER_OPEN = -1.0
#: finger positions the open command drives robosuite 1.5's Rethink gripper to (its actuators' limits)
GRIPPER_OPEN_QPOS = np.array([0.0115, -0.0115])
#: the 0/1 reward stored in the files is 1 where 10 x reach reward >= this (checked on all 5,060 steps)
FILE_REWARD_THRESHOLD = 0.3
REWARDS = ("reach", "binary")
#: where an episode starts: robosuite 0.3's initial pose (``default``) or a demonstration's first state
STARTS = ("default", "demos")
#: the ``start_file`` hint shown when ``start=demos`` lacks one or cannot use it
START_FILE_HINT = (
    "--env-kwarg start_file=PATH, PATH a uidil demonstration file of this task (uid demos import "
    "../shared/data/roboturk-nutassembly-round/*.h5 --format uid-h5 --task robosuite/NutAssemblyRound "
    "--out nut.h5) or the folder of the RoboTurk .h5 files (../shared/data/roboturk-nutassembly-round)"
)


def require_robosuite() -> Any:
    """The robosuite module, or a UidError saying how to install it."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            robosuite = importlib.import_module("robosuite")
    except ImportError as exc:
        raise UidError(f"task {TASK_ID} needs robosuite 1.5 ({exc}): {INSTALL_HINT}") from None
    version = str(getattr(robosuite, "__version__", "unknown"))
    if not version.startswith(SUPPORTED):
        raise UidError(f"task {TASK_ID} needs robosuite 1.5, found {version}: {INSTALL_HINT}")
    return robosuite


def register() -> None:
    """Register the task with gymnasium (robosuite itself is imported only when it is built)."""
    if TASK_ID not in gym.registry:
        gym.register(id=TASK_ID, entry_point="uidil.envs.robosuite_nut:NutAssemblyRoundEnv", max_episode_steps=HORIZON)


# ----------------------------------------------------------------------------- the controller fix


def fixed_joint_velocity_class() -> type:
    """robosuite 1.5.2's ``JointVelocityController`` with its crash fixed.

    Upstream's ``__init__`` stores the ``use_torque_compensation`` flag as
    ``self.torque_compensation``, a read-only property (the gravity-compensation torques), so
    building the controller raises ``AttributeError`` and ``run_controller`` reads one name for
    both. This subclass stores the flag as ``use_torque_compensation`` and adds the property's
    torques when it is set, as upstream pull requests 794/795 do (unreleased). Its
    ``run_controller`` reads the joint state at every substep (see there); the torques are
    upstream's formula.
    """
    from robosuite.controllers.parts.controller import Controller
    from robosuite.controllers.parts.generic.joint_vel import JointVelocityController

    class FixedJointVelocityController(JointVelocityController):
        last_err: np.ndarray  # set by upstream's __init__ (robosuite is untyped), updated here
        saturated: bool

        def __setattr__(self, name: str, value: Any) -> None:
            # the one assignment upstream gets wrong: the flag, not the property
            super().__setattr__("use_torque_compensation" if name == "torque_compensation" else name, value)

        def run_controller(self) -> np.ndarray:
            if self.goal_vel is None:
                self.set_goal(np.zeros(self.joint_dim))
            # the joint state read afresh at every substep: upstream's update() skips itself until
            # the previous call's cleanup, so after the state is set from outside (a reset, a
            # snapshot) its first substep used stale velocities; it also computed Jacobians and the
            # mass matrix that this controller does not use (set_goal still updates them per step)
            self.joint_pos = np.array(self.sim.data.qpos[self.qpos_index])
            self.joint_vel = np.array(self.sim.data.qvel[self.qvel_index])
            if self.interpolator is None:
                self.current_vel = np.array(self.goal_vel)
            elif self.interpolator.order == 1:
                self.current_vel = self.interpolator.get_interpolated_goal()
            # PID on the velocity error, as upstream
            err = self.current_vel - self.joint_vel
            derr = err - self.last_err
            self.last_err = err
            self.derr_buf.push(derr)
            if not self.saturated:  # anti-windup
                self.summed_err += err
            torques = self.kp * err + self.ki * self.summed_err
            if np.any(self.kd):  # the ring buffer's mean costs 7% of a step; this task's kd is 0
                torques = torques + self.kd * self.derr_buf.average
            if self.use_torque_compensation:
                torques = torques + self.torque_compensation  # gravity compensation (the property)
            self.torques = self.clip_torques(torques)
            self.saturated = bool(np.any(self.torques != torques))
            Controller.run_controller(self)
            return self.torques

    return FixedJointVelocityController


_FIXED: type[Any] | None = None


@contextlib.contextmanager
def joint_velocity_fix() -> Iterator[None]:
    """Within this block robosuite builds :func:`fixed_joint_velocity_class` for ``JOINT_VELOCITY``.

    robosuite rebuilds its controllers at every reset, so construction and every reset run in it.
    """
    global _FIXED
    from robosuite.controllers.parts import generic

    if _FIXED is None:
        _FIXED = fixed_joint_velocity_class()
    original = generic.JointVelocityController
    generic.JointVelocityController = _FIXED
    try:
        yield
    finally:
        generic.JointVelocityController = original


def controller_config(kp: float | list[float] | tuple[float, ...] = KP) -> dict[str, Any]:
    """Sawyer's composite controller with a JOINT_VELOCITY arm: action 1 asks joint j for
    ``JOINT_VELOCITY_RANGE[j]`` rad/s (robosuite 0.3's normalisation); ``kp``: one gain per joint,
    or one number that robosuite scales by each joint's torque range (its default is 3)."""
    from robosuite.controllers import load_composite_controller_config, load_part_controller_config

    cfg = load_composite_controller_config(robot="Sawyer")
    arm = load_part_controller_config(default_controller="JOINT_VELOCITY")
    arm.update(
        input_max=1,
        input_min=-1,
        output_max=list(JOINT_VELOCITY_RANGE),
        output_min=[-v for v in JOINT_VELOCITY_RANGE],
        velocity_limits=None,
        interpolation=None,
        kp=list(kp) if isinstance(kp, list | tuple) else kp,
    )
    cfg["body_parts"]["right"].update(arm)
    return cfg


# ----------------------------------------------------------------------------- quaternions


def quat_xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) as robosuite's observations write it, (x, y, z, w)."""
    return np.array([wxyz[1], wxyz[2], wxyz[3], wxyz[0]])


def relative_quat(eef_wxyz: np.ndarray, obj_wxyz: np.ndarray) -> np.ndarray:
    """The object's orientation in the end-effector frame, conj(q_eef) * q_obj, as (x, y, z, w)
    with w >= 0 (robosuite's ``mat2quat`` sign), in float64 (robosuite 1.5 rounds through float32)."""
    w1, x1, y1, z1 = eef_wxyz[0], -eef_wxyz[1], -eef_wxyz[2], -eef_wxyz[3]
    w2, x2, y2, z2 = obj_wxyz
    q = np.array(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ]
    )
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


# ----------------------------------------------------------------------------- start states


def load_start_observations(path: str | os.PathLike[str]) -> tuple[np.ndarray, tuple[str, ...]]:
    """The first observation of every episode in a demonstration set (float64, [episodes, 44]) and
    the name of the source each episode belongs to, for ``start=demos``.

    ``path``: a uidil demonstration file (``uid demos import``), a UID-authors' HDF5 file such as one
    of the RoboTurk files, or a folder of those (every ``*.h5`` in it, in name order: the RoboTurk
    folder gives its ten demonstrations). Episodes are read off the files' episode ends exactly as
    ``uid demos import --format uid-h5`` reads them, so a folder and the file imported from it give
    the same starts (the imported file's observations are float32, the raw files' float64).
    """
    where = Path(path).expanduser()
    if where.is_dir():
        files = sorted(where.glob("*.h5"))
        if not files:
            raise UidError(f"start_file {where} is a folder without .h5 files; give {START_FILE_HINT}")
        demos = read_uid_h5(files)
    elif where.is_file():
        try:
            with h5py.File(where, "r") as f:
                authors = "expert_states" in f
        except OSError as exc:
            raise UidError(f"start_file {where} is not an HDF5 file ({exc}); give {START_FILE_HINT}") from None
        demos = read_uid_h5([where]) if authors else load(where)
    else:
        raise UidError(f"start_file {where} does not exist; give {START_FILE_HINT}")
    if demos.task is not None and demos.task != TASK_ID:
        raise UidError(f"start_file {where} holds demonstrations of {demos.task}, not {TASK_ID}")
    if demos.obs_dim != OBS_DIM:
        raise UidError(
            f"start_file {where} has observations of {demos.obs_dim} values; {TASK_ID}'s have {OBS_DIM} "
            f"(docs/tasks/nutassembly.md lists them)"
        )
    firsts = np.array([demos.observations[a] for a, _ in demos.episode_bounds()], dtype=np.float64)
    norm = firsts[:, 0:7] ** 2 + firsts[:, 7:14] ** 2
    if not np.allclose(norm, 1.0, atol=1e-3):
        raise UidError(
            f"start_file {where}: values 0-13 of its first observations are not the sines and cosines of "
            f"7 joint angles (sin^2 + cos^2 = {norm.min():.3g}..{norm.max():.3g}), so they are not "
            f"{TASK_ID}'s observations"
        )
    names = tuple(demos.source_names[int(i)] for i in demos.episode_sources())
    return firsts, names


# ----------------------------------------------------------------------------- the environment


class NutAssemblyRoundEnv(gym.Env):
    """The task as a gymnasium environment: observation 44 (float64), action 7 (joint velocities
    in [-1, 1]; the gripper command is held open).

    ``reward="reach"`` (default): 10 x NutAssembly's reach-stage reward, in [0, 1];
    ``reward="binary"``: 1 where that is at least 0.3, else 0, which is what the files store.
    ``start="default"``: robosuite 0.3's initial pose with robosuite's noise and a random nut;
    ``start="demos"``: the first state of one of the episodes in ``start_file``
    (:func:`load_start_observations`), drawn from the reset's generator, so a reset seed always
    gives the same one; ``reset``'s info then says which (``start``, its index; ``start_source``).
    ``kp`` is the joint-velocity controller's gain (:data:`KP`). ``fast`` (default): step with
    :meth:`_fast_step`, which computes what robosuite's ``env.step`` computes for this task, bit for
    bit, at about twice its speed; ``fast=False``: robosuite's own ``env.step``.

    ``mj_model`` and ``mj_data`` are MuJoCo's structures. :attr:`physics_state` holds MuJoCo's
    integration state (``mjSTATE_INTEGRATION``, 344 numbers) after every reset and step; assigning
    it puts the simulation in that state. That is what :mod:`uidil.envs.snapshot` saves for this
    task (it copies a task's array attributes and assigns them back), and it is the whole state: a
    pickled ``MjData`` would carry robosuite's 81 MB model (meshes, textures) per environment.
    """

    metadata = {"render_modes": []}

    @property
    def physics_state(self) -> np.ndarray:
        """MuJoCo's integration state as of the last reset or step (time, qpos, qvel, controls,
        applied forces, warm start)."""
        return self.__dict__["physics_state"]

    @physics_state.setter
    def physics_state(self, value: np.ndarray) -> None:
        import mujoco

        state = np.array(value, dtype=np.float64)
        mujoco.mj_setState(self.mj_model, self.mj_data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(self.mj_model, self.mj_data)  # positions, contacts: consistent for reads
        self.__dict__["physics_state"] = state

    def _record_state(self) -> None:
        import mujoco

        mujoco.mj_getState(
            self.mj_model, self.mj_data, self.__dict__["physics_state"], mujoco.mjtState.mjSTATE_INTEGRATION
        )

    def __init__(
        self,
        reward: str = "reach",
        kp: float | list[float] | tuple[float, ...] = KP,
        fast: bool = True,
        start: str = "default",
        start_file: str | os.PathLike[str] | None = None,
    ) -> None:
        if reward not in REWARDS:
            raise UidError(
                f"reward must be one of {', '.join(REWARDS)}, got {reward!r} (e.g. --env-kwarg reward=binary)"
            )
        if isinstance(kp, list | tuple) and len(kp) != ACT_DIM:
            raise UidError(f"kp must be one number or {ACT_DIM} (one per joint), got {len(kp)}")
        if start not in STARTS:
            raise UidError(
                f"start must be one of {', '.join(STARTS)}, got {start!r} "
                f"(e.g. --env-kwarg start=demos --env-kwarg start_file=PATH)"
            )
        if start == "demos" and start_file is None:
            raise UidError(f"start=demos needs the demonstrations' first states: {START_FILE_HINT}")
        if start_file is not None and not isinstance(start_file, str | os.PathLike):
            raise UidError(f"start_file must be a path, got {start_file!r}: {START_FILE_HINT}")
        if start == "default" and start_file is not None:
            raise UidError(
                f"start_file={start_file} is read only with start=demos (--env-kwarg start=demos); "
                f"this task starts from robosuite 0.3's initial pose otherwise"
            )
        firsts, names = load_start_observations(start_file) if start_file is not None else (np.zeros((0, OBS_DIM)), ())
        suite = require_robosuite()
        self.start = start
        self._t, self._first_reach = 0, float("nan")
        #: a tuple, not an array, so that snapshots (which copy array attributes) leave it alone
        self._start_obs = tuple(firsts)
        self._start_names = names
        self.reward_kind = reward
        self.fast = bool(fast)
        self.observation_space = spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (ACT_DIM,), np.float32)
        with joint_velocity_fix(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.rs = suite.make(
                "NutAssemblyRound",
                robots="Sawyer",
                controller_configs=controller_config(kp),
                has_renderer=False,
                has_offscreen_renderer=False,
                use_camera_obs=False,
                use_object_obs=True,
                control_freq=CONTROL_FREQ,
                horizon=HORIZON,
                ignore_done=True,
                hard_reset=False,
                reward_shaping=False,
                table_offset=(0.0, 0.0, TABLE_Z),
                seed=0,
            )
        self._bind()
        self._disable_observables()

    # --- set-up -------------------------------------------------------------------------------

    def _bind(self) -> None:
        """Indices into MuJoCo's arrays, and the grip site moved to robosuite 0.3's place."""
        import mujoco

        rs, robot = self.rs, self.rs.robots[0]
        self.robot = robot
        self.mj_model = rs.sim.model._model
        self.mj_data = rs.sim.data._data
        self._qpos = np.array(robot._ref_joint_pos_indexes)
        self._qvel = np.array(robot._ref_joint_vel_indexes)
        self._grip_qpos = np.array(robot._ref_gripper_joint_pos_indexes["right"])
        self._grip_qvel = np.array(robot._ref_gripper_joint_vel_indexes["right"])
        self._arm_joints = np.array([self.mj_model.joint(j).id for j in robot.robot_model.joints])
        self._site = int(robot.eef_site_id["right"])
        self._hand = self.mj_model.body(robot.robot_model.eef_name["right"]).id
        self._base = self.mj_model.body(robot.robot_model.root_body).id
        self.nut = rs.nuts[rs.nut_id]
        self._nut_body = int(rs.obj_body_id[self.nut.name])
        self._nut_joint = self.mj_model.joint(self.nut.joints[0])
        self._handle = self.mj_model.site(self.nut.important_sites["handle"]).id
        # move the grip site along its own z axis (the gripper's axis); MuJoCo skips site_pos for
        # sites compiled as lying on their body's frame, so that flag is cleared
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, self.mj_model.site_quat[self._site])
        self.mj_model.site_pos[self._site] += rot.reshape(3, 3) @ np.array([0.0, 0.0, GRIP_SITE_SHIFT])
        self.mj_model.site_sameframe[self._site] = 0
        robot.init_qpos = np.array(INIT_QPOS)
        self.__dict__["physics_state"] = np.zeros(
            mujoco.mj_stateSize(self.mj_model, mujoco.mjtState.mjSTATE_INTEGRATION)
        )
        self._unblock_joint0()
        # no air: robosuite's medium (density 1.2, viscosity 2e-5) acts through MuJoCo's
        # inertia-box model on bodies with placeholder inertias (the fingers, the Sawyer's *_2
        # links: 1.7-2.4 m equivalent boxes), 8 N m of drag at joint 0 moving at 0.7 rad/s; without
        # it the arm reaches its commanded velocity, as in the files
        self.mj_model.opt.density = 0.0
        self.mj_model.opt.viscosity = 0.0

    def _unblock_joint0(self) -> None:
        """Stop link 0 from colliding with the robot's own fixed base.

        Link 0's collision sphere rests exactly on the base cylinder (distance 0). MuJoCo 3.9 makes
        a contact there, whose friction holds joint 0 still, and does not filter it as a
        parent-child pair because the base is welded to the world. Giving the two sides different
        ``contype`` bits (both still collide with everything of type 1) removes just those pairs.
        """
        m = self.mj_model
        l0 = m.jnt_bodyid[m.joint(self.robot.robot_model.joints[0]).id]
        fixed = [
            b
            for b in range(m.nbody)
            if m.body_weldid[b] == 0
            and b != 0
            and m.body(b).name.startswith((self.robot.robot_model.naming_prefix, "mount"))
        ]
        for geoms, bit in (
            ([g for g in range(m.ngeom) if m.geom_bodyid[g] == l0], 2),
            ([g for g in range(m.ngeom) if m.geom_bodyid[g] in fixed], 4),
        ):
            for g in geoms:
                if m.geom_contype[g] == 1 and m.geom_conaffinity[g] == 1:
                    m.geom_contype[g] = bit

    def _disable_observables(self) -> None:
        """This adapter computes its observation from the simulation itself (:meth:`observation`);
        robosuite's own observables would cost time at every substep."""
        for name in list(self.rs._observables):
            self.rs.modify_observable(name, "enabled", False)

    # --- gymnasium API -------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        rs = self.rs
        rs.rng = self.np_random  # robosuite's initial-joint noise draws from gymnasium's generator
        with joint_velocity_fix(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rs.reset()
        self._p_only()
        self._place_nut()
        self._open_gripper()
        self._record_state()
        self._t, self._first_reach = 0, float("nan")  # the task metrics of this episode (step's info)
        info: dict[str, Any] = {}
        if self.start == "demos":
            i = int(self.np_random.integers(len(self._start_obs)))
            self.set_from_observation(self._start_obs[i])
            info = {"start": i, "start_source": self._start_names[i]}
        return self.observation(), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(ACT_DIM), -1.0, 1.0)
        if self.fast and self._fast_ready():
            self._fast_step(a)
        else:
            self.rs.step(np.append(a, GRIPPER_OPEN))
        self._record_state()
        reach = 10.0 * self.reach_reward()
        reward = reach if self.reward_kind == "reach" else float(reach >= FILE_REWARD_THRESHOLD)
        self._t += 1
        if reach >= FILE_REWARD_THRESHOLD and math.isnan(self._first_reach):  # the first step within reach
            self._first_reach = float(self._t)
        info = {
            "reach": reach,
            # the episode so far, as task metrics (uidil.envs.vector.task_metrics): whether the grip site has come
            # within reach of the handle (the files' 0/1 reward: 10 x reach >= 0.3), and at which step first
            "task/reached": float(not math.isnan(self._first_reach)),
            "task/first_reach_step": self._first_reach,
        }
        return self.observation(), float(reward), False, False, info

    def close(self) -> None:
        rs = getattr(self, "rs", None)
        if rs is not None:
            rs.close()

    # --- the control loop without robosuite's per-substep Python ----------------------------------

    def _fast_ready(self) -> bool:
        """Whether :meth:`_fast_step` computes what robosuite's step would: the arm's controller is
        this module's P-only velocity servo (:meth:`_p_only`) with no interpolator or velocity
        limits, and the gripper's command is saturated (held open since :meth:`_open_gripper`)."""
        arm = self.robot.part_controllers["right"]
        gripper = self.robot.gripper["right"]
        return (
            _FIXED is not None
            and isinstance(arm, _FIXED)
            and arm.interpolator is None
            and arm.velocity_limits is None
            and not np.any(arm.ki)
            and not np.any(arm.kd)
            and np.array_equal(gripper.current_action, [GRIPPER_OPEN, -GRIPPER_OPEN])
            and self.robot.part_controllers["right_gripper"].interpolator is None
        )

    def _fast_step(self, a: np.ndarray) -> None:
        """One control step as robosuite 1.5's ``env.step`` computes it for this task, without the
        Python bookkeeping it repeats at every substep (Jacobians, mass matrix, action limits, reference
        poses, observables, proprioceptive histories that nothing here reads).

        Per step the arm's goal is the scaled action (``scale_action``, as its ``set_goal``); per
        substep, after ``mj_step1`` (``mj_forward`` without lite physics), torque = kp (goal - qvel) +
        gravity compensation (``qfrc_bias``), clipped to the controller's and then the actuators'
        ranges, as :func:`fixed_joint_velocity_class` and ``FixedBaseRobot.control``; the gripper's
        control is its saturated open command scaled as ``SimpleGripController.run_controller`` does.
        Then the success check, which the reach reward reads. ``tests/test_robosuite_nut.py`` checks
        that it leaves MuJoCo's state bit for bit where ``env.step`` does."""
        import mujoco

        rs, robot, m, d = self.rs, self.robot, self.mj_model, self.mj_data
        arm, grip = robot.part_controllers["right"], robot.part_controllers["right_gripper"]
        goal = arm.scale_action(a)
        arm.goal_vel = goal
        g_act = robot.gripper["right"].format_action(np.array([GRIPPER_OPEN]))
        g_goal = grip.scale_action(g_act) if grip.use_action_scaling else g_act
        g_ctrl = (
            (0.5 * (grip.actuator_max + grip.actuator_min) + 0.5 * (grip.actuator_max - grip.actuator_min) * g_goal)
            if grip.use_action_scaling
            else g_goal
        )
        grip.goal_qvel = g_goal
        acts = robot._ref_actuators_indexes_dict
        arm_idx, grip_idx = acts["right"], acts["right_gripper"]
        lo, hi = m.actuator_ctrlrange[arm_idx, 0], m.actuator_ctrlrange[arm_idx, 1]
        d.ctrl[grip_idx] = np.clip(g_ctrl, m.actuator_ctrlrange[grip_idx, 0], m.actuator_ctrlrange[grip_idx, 1])
        qv = arm.qvel_index
        lite = rs.lite_physics
        for _ in range(int(rs.control_timestep / rs.model_timestep)):  # as upstream computes it
            if lite:
                mujoco.mj_step1(m, d)
            else:
                mujoco.mj_forward(m, d)
            err = goal - d.qvel[qv]
            torques = arm.kp * err  # upstream adds ki * summed_err: ki = 0 here (_fast_ready)
            if arm.use_torque_compensation:
                torques = torques + d.qfrc_bias[qv]
            torques = np.clip(torques, arm.actuator_min, arm.actuator_max)
            d.ctrl[arm_idx] = np.clip(torques, lo, hi)
            if lite:
                mujoco.mj_step2(m, d)
            else:
                mujoco.mj_step(m, d)
        arm.torques = torques
        arm.last_err = err
        rs.timestep += 1
        rs.cur_time += rs.control_timestep
        rs._check_success()  # objects_on_pegs, which reach_reward reads

    # --- state -----------------------------------------------------------------------------------

    def _p_only(self) -> None:
        """Zero the joint-velocity controller's integral and derivative gains (robosuite sets them
        to 0.005 and 0.001 x kp; it rebuilds the controller at every reset). Left is robosuite
        0.3's velocity servo, torque = kp (target - velocity) + gravity compensation, which keeps
        no memory between steps, so that a snapshot of the physics restores the task exactly."""
        arm = self.robot.part_controllers["right"]
        arm.ki = np.zeros_like(arm.kp)
        arm.kd = np.zeros_like(arm.kp)

    def _place_nut(self) -> None:
        """The round nut resting on the table at a uniform position and rotation about z."""
        rng = self.np_random
        x = rng.uniform(*NUT_X_RANGE)
        y = rng.uniform(*NUT_Y_RANGE)
        angle = rng.uniform(0.0, 2.0 * np.pi)
        adr = self._nut_joint.qposadr[0]
        pose = [x, y, TABLE_Z + NUT_REST_HEIGHT, np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)]  # (w, x, y, z)
        self.mj_data.qpos[adr : adr + 7] = pose
        vadr = self._nut_joint.dofadr[0]
        self.mj_data.qvel[vadr : vadr + 6] = 0.0
        self.rs.sim.forward()

    def _open_gripper(self) -> None:
        """Start with the gripper open as the held command leaves it, so it does not move."""
        gripper = self.robot.gripper["right"]
        gripper.current_action = np.array([GRIPPER_OPEN, -GRIPPER_OPEN])  # robosuite's [1, -1] * command
        self.mj_data.qpos[self._grip_qpos] = GRIPPER_OPEN_QPOS
        self.mj_data.qvel[self._grip_qvel] = 0.0
        self.rs.sim.forward()

    def set_from_observation(self, obs: np.ndarray) -> None:
        """Put the arm, gripper and nut where a file's observation says, at rest otherwise.

        Joint angles come from their sin and cos, i.e. modulo 2 pi (:meth:`_joint_angles` picks
        the turn: within the joint's range, and for joint 6, whose range +-4.71 holds two turns past
        +-pi/2, the one whose hand quaternion has the observation's sign). The joint-velocity
        controller's PID memory is cleared.
        """
        obs = np.asarray(obs, dtype=np.float64).reshape(OBS_DIM)
        d, to_v15 = self.mj_data, self.mj_data.xpos[self._base] - BASE_POS_V03
        d.qpos[self._qpos] = self._joint_angles(obs)
        d.qvel[self._qvel] = obs[14:21]
        d.qpos[self._grip_qpos] = obs[21:23]
        d.qvel[self._grip_qvel] = 0.0
        adr, vadr = self._nut_joint.qposadr[0], self._nut_joint.dofadr[0]
        x, y, z, w = obs[33:37]
        d.qpos[adr : adr + 7] = np.r_[obs[30:33] + to_v15, w, x, y, z]
        d.qvel[vadr : vadr + 6] = 0.0
        arm = self.robot.part_controllers["right"]
        arm.summed_err[:] = 0.0
        arm.last_err = np.zeros_like(arm.last_err)
        arm.saturated = False
        self.rs.sim.forward()
        self._record_state()

    def _joint_angles(self, obs: np.ndarray) -> np.ndarray:
        """The arm's joint angles an observation's sin (0-6) and cos (7-13) give, each turned by
        2 pi into its joint's range where atan2's (-pi, pi] lies outside it. Where a second turn
        also fits (joint 6 beyond +-pi/2), the quaternion decides: a turn of 2 pi negates the hand's
        quaternion, and the files' (26-29) follows the true angle (docs/tasks/nutassembly.md), so
        the turn whose forward kinematics gives the observation's sign is the arm's (a state set
        from atan2 alone put file 291's joint 6 at -3.10 instead of 3.19, 1.6 rad from its limit
        where the demonstration turns it by 3.1)."""
        import mujoco

        q = np.arctan2(obs[0:7], obs[7:14])
        lo, hi = self.mj_model.jnt_range[self._arm_joints].T
        q = np.where(q < lo, q + 2 * np.pi, np.where(q > hi, q - 2 * np.pi, q))
        alt = np.where(q - 2 * np.pi >= lo, q - 2 * np.pi, np.where(q + 2 * np.pi <= hi, q + 2 * np.pi, np.nan))
        turnable = np.flatnonzero(np.isfinite(alt))
        if turnable.size == 0 or not np.any(obs[26:30]):
            return q
        d = self.mj_data
        d.qpos[self._qpos] = q
        mujoco.mj_kinematics(self.mj_model, d)
        if float(quat_xyzw(d.xquat[self._hand]) @ obs[26:30]) < 0:
            q[turnable[-1]] = alt[turnable[-1]]  # the wrist's last joint: only joint 6 has two turns
        return q

    def reach_reward(self) -> float:
        """NutAssembly's reach stage (``staged_rewards()[0]``): 0.1 x (1 - tanh(10 d)), d the distance
        from the grip site to the nut's handle; 0 once the nut is on its peg."""
        if self.rs.objects_on_pegs[self.rs.nut_id]:
            return 0.0
        d = np.linalg.norm(self.mj_data.site_xpos[self._handle] - self.mj_data.site_xpos[self._site])
        return float((1.0 - np.tanh(10.0 * d)) * 0.1)

    def observation(self) -> np.ndarray:
        """The 44 values in the files' order (docs/tasks/nutassembly.md)."""
        d = self.mj_data
        q = d.qpos[self._qpos]
        to_v03 = BASE_POS_V03 - d.xpos[self._base]
        eef = d.site_xpos[self._site]
        eef_quat = d.xquat[self._hand]  # the hand body's orientation, as robosuite's eef_quat
        nut = d.xpos[self._nut_body]
        nut_quat = d.xquat[self._nut_body]
        rel_pos = d.xmat[self._hand].reshape(3, 3).T @ (nut - eef)  # nut in the end-effector frame
        return np.concatenate(
            [
                np.sin(q),
                np.cos(q),
                d.qvel[self._qvel],
                d.qpos[self._grip_qpos],
                eef + to_v03,
                quat_xyzw(eef_quat),
                nut + to_v03,
                quat_xyzw(nut_quat),
                rel_pos,
                relative_quat(eef_quat, nut_quat),
            ]
        )


# ----------------------------------------------------------------------------- replaying a file

#: fractions of an episode at which :func:`replay_demonstration` reports the end-effector error
REPLAY_FRACTIONS = (0.25, 0.5, 1.0)


def replay_demonstration(
    env: gym.Env, states: np.ndarray, actions: np.ndarray, rewards: np.ndarray | None = None, name: str = ""
) -> dict[str, Any]:
    """Replay one demonstration open loop and compare it with what it recorded.

    ``env``: this task (wrapped or not; its unwrapped environment is stepped, so no time limit
    cuts a 511-step file). ``states`` [N, 44] are the file's observations, ``actions`` [N, 7] its
    actions as stored (the environment clips them to [-1, 1], as the recording simulator received
    them), ``rewards`` [N] its stored 0/1 rewards (optional). The simulation is reset (seed 0), put
    in ``states[0]`` (:meth:`NutAssemblyRoundEnv.set_from_observation`) and stepped with
    ``actions[0..N-2]``, giving a replayed observation for every stored row. Row t's reward is the
    reach reward at row t's state (that is how the files' 0/1 was made: docs/tasks/nutassembly.md);
    "stored" reach is computed from each stored row's state by the same code.

    Returns one row (floats and ints; distances in metres): ``steps`` (N), ``state_error`` (largest
    absolute difference between ``states[0]`` and the observation after setting it), ``reach_stored``
    / ``reach_replayed`` (mean 10 x reach per row), ``within_file`` (sum of ``rewards``, or None),
    ``within_stored`` / ``within_replayed`` (rows with 10 x reach >= 0.3, the ``reward=binary``
    indicator), ``indicator_agreement`` (share of rows where the two indicators agree),
    ``eef_error_25`` / ``_50`` / ``_100`` (grip-site distance between replay and file at that share of
    the rows), ``eef_error_mean``, ``eef_error_max``, ``eef_error_one_step`` (mean grip-site error
    after one step from each stored row with its action), ``eef_step_stored`` (the file's mean
    grip-site movement per step, for scale), ``first_row_over_5cm`` (first row whose
    grip-site error exceeds 5 cm, or None), ``eef_travel`` (how far the file's grip site gets from
    where it starts, for scale), ``nut_moved`` (largest distance between the replayed and stored nut
    positions), and the per-row arrays ``eef_error``, ``reach_stored_rows`` and
    ``reach_replayed_rows``.
    """
    raw = env.unwrapped
    if not isinstance(raw, NutAssemblyRoundEnv):
        raise UidError(f"replay_demonstration needs {TASK_ID}, got {type(raw).__name__}")
    s = np.asarray(states, dtype=np.float64)
    a = np.asarray(actions, dtype=np.float64)
    n = s.shape[0] if s.ndim == 2 else 0
    if s.shape != (n, OBS_DIM) or a.shape != (n, ACT_DIM) or n < 2:
        raise UidError(
            f"replay_demonstration needs states [N, {OBS_DIM}] and actions [N, {ACT_DIM}] with N >= 2, "
            f"got {s.shape} and {a.shape}"
        )
    raw.reset(seed=0)
    stored = np.empty(n)
    one_step = np.empty(n - 1)
    for t, state in enumerate(s):
        raw.set_from_observation(state)
        stored[t] = 10.0 * raw.reach_reward()
        if t < n - 1:  # one step from the file's own state: the error that the replay accumulates
            one_step[t] = np.linalg.norm(raw.step(a[t])[0][23:26] - s[t + 1, 23:26])
    raw.set_from_observation(s[0])
    replayed_obs = np.empty_like(s)
    replayed = np.empty(n)
    replayed_obs[0] = raw.observation()
    replayed[0] = 10.0 * raw.reach_reward()
    for t in range(n - 1):
        obs, _, _, _, info = raw.step(a[t])
        replayed_obs[t + 1] = obs
        replayed[t + 1] = info["reach"]
    eef = np.linalg.norm(replayed_obs[:, 23:26] - s[:, 23:26], axis=1)
    over = np.flatnonzero(eef > 0.05)
    in_stored, in_replayed = stored >= FILE_REWARD_THRESHOLD, replayed >= FILE_REWARD_THRESHOLD
    row: dict[str, Any] = {
        "name": name,
        "steps": n,
        "state_error": float(np.abs(replayed_obs[0] - s[0]).max()),
        "reach_stored": float(stored.mean()),
        "reach_replayed": float(replayed.mean()),
        "within_file": None if rewards is None else int(np.asarray(rewards).sum()),
        "within_stored": int(in_stored.sum()),
        "within_replayed": int(in_replayed.sum()),
        "indicator_agreement": float((in_stored == in_replayed).mean()),
    }
    for f in REPLAY_FRACTIONS:
        row[f"eef_error_{round(100 * f)}"] = float(eef[int(round(f * (n - 1)))])
    row.update(
        {
            "eef_error_mean": float(eef.mean()),
            "eef_error_one_step": float(one_step.mean()),
            "eef_step_stored": float(np.linalg.norm(np.diff(s[:, 23:26], axis=0), axis=1).mean()),
            "eef_error_max": float(eef.max()),
            "first_row_over_5cm": int(over[0]) if over.size else None,
            "eef_travel": float(np.linalg.norm(s[:, 23:26] - s[0, 23:26], axis=1).max()),
            "nut_moved": float(np.linalg.norm(replayed_obs[:, 30:33] - s[:, 30:33], axis=1).max()),
            "eef_error": eef,
            "reach_stored_rows": stored,
            "reach_replayed_rows": replayed,
        }
    )
    return row
