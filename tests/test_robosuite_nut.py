"""robosuite/NutAssemblyRound: the adapter, its controller fix, and its layout against the ten files.

Tests that need robosuite skip without it (``pip install -e ".[robosuite]"``); those that read
the RoboTurk files skip when ``../shared/data`` is absent. robosuite builds an environment in
about 3 s, so one is built per module and shared.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from uidil.cli import app
from uidil.data import Demonstrations, load, save
from uidil.envs import registry
from uidil.envs.robosuite_nut import (
    FILE_REWARD_THRESHOLD,
    FILE_VELOCITY_SHARE,
    INIT_QPOS,
    JOINT_VELOCITY_RANGE,
    TASK_ID,
    NutAssemblyRoundEnv,
    relative_quat,
)
from uidil.errors import UidError

runner = CliRunner()
HAVE_ROBOSUITE = importlib.util.find_spec("robosuite") is not None
INSTALL = 'robosuite is not installed: pip install -e ".[robosuite]"'
needs_robosuite = pytest.mark.skipif(not HAVE_ROBOSUITE, reason=INSTALL)
FILES_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "roboturk-nutassembly-round"
FILES = sorted(FILES_DIR.glob("*.h5"))
#: the files' returns by demo id (../shared/data/README.md)
RETURNS = {12: 276, 223: 120, 291: 180, 397: 253, 442: 81, 580: 318, 640: 102, 681: 312, 795: 103, 904: 203}


@pytest.fixture(scope="module")
def wrapped():
    if not HAVE_ROBOSUITE:
        pytest.skip(INSTALL)
    env = registry.make_env(TASK_ID)
    yield env
    env.close()


@pytest.fixture
def env(wrapped):
    raw = wrapped.unwrapped
    raw.reset(seed=0)
    return raw


@pytest.fixture(scope="module")
def files() -> list[Path]:
    if len(FILES) != 10:
        pytest.skip(f"the ten RoboTurk files are not in {FILES_DIR}")
    return FILES


def rows(files, every: int = 1):
    for path in files:
        with h5py.File(path, "r") as f:
            states, rewards, actions = f["expert_states"][()], f["expert_rewards"][()], f["expert_actions"][()]
        yield path, states[::every], rewards[::every], actions


# ----------------------------------------------------------------------------- without robosuite


def test_missing_robosuite_is_one_line_saying_how_to_install(tmp_path, monkeypatch):
    demos = tmp_path / "nut.h5"
    n = 4
    save(
        Demonstrations(
            observations=np.zeros((n, 44)),
            actions=np.zeros((n, 7)),
            next_observations=np.zeros((n, 44)),
            next_known=np.ones(n, bool),
            terminated=np.zeros(n, bool),
            truncated=np.arange(n) == n - 1,
        ),
        demos,
    )
    monkeypatch.setitem(sys.modules, "robosuite", None)  # import robosuite now fails
    registry._spec_cached.cache_clear()
    with pytest.raises(UidError, match=r'pip install -e "\.\[robosuite\]"'):
        registry.make_env(TASK_ID)
    out = tmp_path / "run"
    res = runner.invoke(
        app,
        [
            "train",
            "--method",
            "uid-gail",
            "--task",
            TASK_ID,
            "--demos",
            str(demos),
            "--steps",
            "20000",
            "--torch-threads",
            "1",
            "--out",
            str(out),
        ],
    )
    registry._spec_cached.cache_clear()
    assert res.exit_code == 2, res.output
    lines = [line for line in res.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:")
    assert 'pip install -e ".[robosuite]"' in lines[0] and 'pip install "uidil[robosuite]"' in lines[0]
    assert not out.exists()


def test_relative_quat_is_the_object_in_the_eef_frame():
    # eef rotated 90 degrees about z, object 90 + 30: the object is 30 degrees about z in the eef frame
    def about_z(deg: float) -> np.ndarray:
        return np.array([np.cos(np.radians(deg) / 2), 0, 0, np.sin(np.radians(deg) / 2)])

    half = np.radians(15)
    np.testing.assert_allclose(relative_quat(about_z(90), about_z(120)), [0, 0, np.sin(half), np.cos(half)], atol=1e-12)
    # w >= 0 whichever sign the inputs carry (robosuite's mat2quat convention)
    assert relative_quat(-about_z(90), about_z(300))[3] >= 0


# ----------------------------------------------------------------------------- the controller fix


@needs_robosuite
def test_upstream_joint_velocity_controller_still_crashes(env):
    """If this fails, robosuite fixed JOINT_VELOCITY (PRs 794/795): the workaround can go."""
    from robosuite.controllers.parts.generic import JointVelocityController

    arm = env.robot.part_controllers["right"]
    indexes = {"joints": arm.joint_index, "qpos": arm.qpos_index, "qvel": arm.qvel_index}
    with pytest.raises(AttributeError, match="torque_compensation"):
        JointVelocityController(
            sim=env.rs.sim, joint_indexes=indexes, actuator_range=(arm.actuator_min, arm.actuator_max)
        )


@needs_robosuite
def test_adapter_builds_the_fixed_controller_and_it_moves_the_arm(env):
    from robosuite.controllers.parts import generic
    from robosuite.controllers.parts.generic.joint_vel import JointVelocityController

    arm = env.robot.part_controllers["right"]
    assert type(arm).__name__ == "FixedJointVelocityController" and arm.use_torque_compensation is True
    assert generic.JointVelocityController is JointVelocityController  # the swap is undone after building
    q0 = env.mj_data.qpos[env._qpos].copy()
    for _ in range(30):  # zero velocity: gravity compensation holds the arm still
        obs, *_ = env.step(np.zeros(7))
    assert np.abs(env.mj_data.qpos[env._qpos] - q0).max() < 2e-3
    for _ in range(50):  # joint 0 (whose link touched the base before the contact fix) and joint 3
        obs, *_ = env.step(np.array([0.5, 0, 0, -0.5, 0, 0, 0]))
    target = 0.5 * np.array(JOINT_VELOCITY_RANGE)
    assert obs[14] == pytest.approx(target[0], rel=0.1) and obs[17] == pytest.approx(-target[3], rel=0.1)


@needs_robosuite
def test_fast_control_loop_is_robosuites_step_bit_for_bit(env, monkeypatch):
    """The default step skips robosuite's per-substep Python but leaves MuJoCo's state, the
    observation and the reward exactly where robosuite's own ``env.step`` does."""
    slow = NutAssemblyRoundEnv(fast=False)
    try:
        rng = np.random.default_rng(3)
        for seed in (1, 2):
            a, _ = env.reset(seed=seed)
            b, _ = slow.reset(seed=seed)
            assert np.array_equal(a, b) and env._fast_ready()
            for t in range(120):
                if t == 60:  # mid-episode, from a file's kind of observation (the arm moving)
                    env.set_from_observation(a)
                    slow.set_from_observation(a)
                act = rng.uniform(-1.3, 1.3, 7)  # out-of-range actions too: clipped alike
                a, ra, *_, ia = env.step(act)
                b, rb, *_, ib = slow.step(act)
                assert np.array_equal(env.physics_state, slow.physics_state), (seed, t)
                assert np.array_equal(a, b) and ra == rb and ia.keys() == ib.keys()
                assert all(np.array_equal(ia[k], ib[k], equal_nan=True) for k in ia)  # NaN: not reached yet
        assert env.rs.timestep == slow.rs.timestep
        # and it really bypasses robosuite's loop
        monkeypatch.setattr(env.rs, "step", lambda *_: pytest.fail("robosuite's env.step was called"))
        env.step(np.zeros(7))
    finally:
        slow.close()


@needs_robosuite
def test_fast_control_loop_steps_aside_when_the_controller_keeps_memory(env, monkeypatch):
    calls = []
    original = env.rs.step
    monkeypatch.setattr(env.rs, "step", lambda action: calls.append(1) or original(action))
    arm = env.robot.part_controllers["right"]
    arm.ki = np.full_like(arm.kp, 0.01)  # an integral term: robosuite's own loop keeps its memory
    assert not env._fast_ready()
    env.step(np.zeros(7))
    assert calls == [1]
    env.reset(seed=0)  # robosuite rebuilds the controller; this adapter makes it P-only again
    assert env._fast_ready()


# ----------------------------------------------------------------------------- the task


@needs_robosuite
def test_registered_with_flat_spaces_and_a_500_step_limit(wrapped):
    spec = registry.task_spec(TASK_ID)
    assert (spec.obs_dim, spec.act_dim, spec.max_episode_steps) == (44, 7, 500)
    assert spec.action_low == (-1.0,) * 7 and spec.action_high == (1.0,) * 7
    assert wrapped.spec.max_episode_steps == 500 and wrapped.observation_space.shape == (44,)


@needs_robosuite
def test_observation_equals_robosuite_observables(env):
    for _ in range(20):
        env.step(np.full(7, 0.3))
    rs, base = env.rs, env.mj_data.xpos[env._base]
    for name in rs._observables:
        rs.modify_observable(name, "enabled", True)
    try:
        # twice: robosuite's object-to-eef observables read the robot's pose from its observation
        # cache, which one update fills (its own env.step had refreshed it; this adapter's step does not)
        rs._get_observations(force_update=True)
        ob = rs._get_observations(force_update=True)
    finally:
        for name in rs._observables:
            rs.modify_observable(name, "enabled", False)
    shift = np.array([0, 0, 0.913]) - base  # robosuite 0.3's frame: the base at (0, 0, 0.913)
    ref = np.concatenate(
        [
            ob["robot0_joint_pos_sin"],
            ob["robot0_joint_pos_cos"],
            ob["robot0_joint_vel"],
            ob["robot0_gripper_qpos"],
            ob["robot0_eef_pos"] + shift,
            ob["robot0_eef_quat"],
            ob["RoundNut_pos"] + shift,
            ob["RoundNut_quat"],
            ob["RoundNut_to_robot0_eef_pos"],
            ob["RoundNut_to_robot0_eef_quat"],
        ]
    )
    # robosuite rounds the relative quaternion through float32; everything else is identical
    np.testing.assert_allclose(env.observation(), ref, atol=1e-6)


@needs_robosuite
def test_reward_is_ten_times_the_reach_stage(env):
    for k in range(3):
        _, reward, terminated, truncated, info = env.step(np.full(7, 0.2 * (k - 1)))
        assert reward == pytest.approx(10 * env.rs.staged_rewards()[0], abs=1e-12) and 0 < reward <= 1
        assert not terminated and not truncated
    env.reward_kind = "binary"
    try:
        _, reward, *_, info = env.step(np.zeros(7))
        assert reward == float(info["reach"] >= FILE_REWARD_THRESHOLD)
    finally:
        env.reward_kind = "reach"


@needs_robosuite
def test_reset_lays_out_the_scene_like_the_files(env):
    obs, _ = env.reset(seed=5)
    q = np.arctan2(obs[0:7], obs[7:14])
    assert np.abs(np.angle(np.exp(1j * (q - np.array(INIT_QPOS))))).max() < 0.15  # robosuite's 0.02 noise
    assert 0.465 <= obs[30] <= 0.47 and -0.225 <= obs[31] <= -0.11 and obs[32] == pytest.approx(0.830, abs=2e-4)
    np.testing.assert_allclose(obs[21:23], [0.0115, -0.0115], atol=1e-6)
    for _ in range(50):  # the nut rests; the held-open gripper stays put
        nxt, *_ = env.step(np.zeros(7))
    np.testing.assert_allclose(nxt[30:37], obs[30:37], atol=1e-4)
    np.testing.assert_allclose(nxt[21:23], obs[21:23], atol=3e-4)


@needs_robosuite
def test_same_seed_same_episode(env):
    actions = np.random.default_rng(0).uniform(-1, 1, (10, 7))
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=11)
        runs.append(np.array([obs] + [env.step(a)[0] for a in actions]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(env.reset(seed=12)[0], runs[0][0])


@needs_robosuite
def test_snapshot_restores_the_task_exactly(env):
    """What a checkpoint keeps (uidil.envs.snapshot: the physics_state array and the generator) is
    the whole state: the P-only controller has no memory, and reads the joint state afresh."""
    from uidil.envs.snapshot import get_state, set_state

    actions = np.random.default_rng(1).uniform(-1, 1, (20, 7))
    for a in actions[:10]:
        env.step(a)
    state = get_state(env)
    assert "mujoco" not in state and state["attrs"]["physics_state"].size < 1000  # not the 81 MB model
    ref = [env.step(a)[0] for a in actions[10:]]
    env.reset(seed=3)  # another state, controllers rebuilt: as a resumed run's fresh environments
    set_state(env, state)
    np.testing.assert_array_equal([env.step(a)[0] for a in actions[10:]], ref)


@needs_robosuite
def test_collector_workers_build_and_step_the_task():
    from uidil.envs.vector import Collector

    with Collector(TASK_ID, num_envs=2, horizon=5, num_workers=2) as collector:
        batch, _ = collector.collect(RandomActor())
    assert batch["obs"].shape == (5, 2, 44) and batch["actions"].shape == (5, 2, 7)
    assert np.isfinite(batch["env_rewards"]).all() and (batch["obs"][1:] != batch["obs"][:1]).any()


class RandomActor:
    """Uniform actions in [-1, 1] (picklable, for the worker processes)."""

    def act(self, obs, rng):
        return rng.uniform(-1, 1, (len(obs), 7)).astype(np.float32), np.zeros(len(obs), np.float32)


# ----------------------------------------------------------------------------- against the files


@needs_robosuite
def test_files_are_reproduced_from_their_own_states(env, files):
    """Put the simulation in each file row's state: the adapter's observation is that row, and the
    files' 0/1 reward is 10 x reach >= 0.3 at every step."""
    for path, states, rewards, _ in rows(files, every=3):
        mine = []
        for row in states:
            env.set_from_observation(row)
            mine.append(np.r_[env.observation(), 10 * env.reach_reward()])
        mine = np.array(mine)
        obs, reach = mine[:, :44], mine[:, 44]
        # joint sin/cos/velocity, gripper, nut pose: set from the row; eef pose: forward kinematics
        np.testing.assert_allclose(obs[:, :26], states[:, :26], atol=1e-4, err_msg=path.name)
        np.testing.assert_allclose(obs[:, 30:40], states[:, 30:40], atol=1e-4, err_msg=path.name)
        np.testing.assert_allclose(obs[:, 40:44], states[:, 40:44], atol=1e-4, err_msg=path.name)
        # the eef quaternion up to sign (joint 6 is known only modulo 2 pi from sin/cos)
        np.testing.assert_allclose(np.abs((obs[:, 26:30] * states[:, 26:30]).sum(1)), 1.0, atol=1e-6)
        np.testing.assert_array_equal(reach >= FILE_REWARD_THRESHOLD, rewards == 1, err_msg=path.name)


def test_the_files_layout(files):
    """What the files themselves show: sin before cos, 100 Hz, the relative pose in the eef frame."""
    for _, s, _, _ in rows(files):
        np.testing.assert_allclose(s[:, 0:7] ** 2 + s[:, 7:14] ** 2, 1.0, atol=1e-9)
        q = np.unwrap(np.arctan2(s[:, 0:7], s[:, 7:14]), axis=0)  # angle = atan2(obs[0:7], obs[7:14])
        dt = (np.diff(q, axis=0) * s[1:, 14:21]).sum() / (s[1:, 14:21] ** 2).sum()
        assert 0.008 < dt < 0.013  # angle change per step / velocity: 10 ms (100 Hz); > 0, so 0-6 are sin
        from scipy.spatial.transform import Rotation

        eef = Rotation.from_quat(s[:, 26:30])  # scipy reads (x, y, z, w)
        np.testing.assert_allclose(eef.inv().apply(s[:, 30:33] - s[:, 23:26]), s[:, 37:40], atol=1e-6)
        assert (s[:, 43] >= 0).all()  # relative quaternion: w >= 0


@needs_robosuite
def test_velocity_response_matches_the_files(env, files):
    """Each joint closes about the files' share of its velocity error per 10 ms step."""
    x_file, y_file, x_sim, y_sim = [], [], [], []
    for _, s, _, a in rows(files):
        u = np.clip(a, -1, 1) * np.array(JOINT_VELOCITY_RANGE)
        x_file.append(u[:-1] - s[:-1, 14:21])
        y_file.append(s[1:, 14:21] - s[:-1, 14:21])
        for t in range(0, len(s) - 1, 25):
            env.set_from_observation(s[t])
            nxt, *_ = env.step(a[t])
            x_sim.append(u[t] - s[t, 14:21])
            y_sim.append(nxt[14:21] - s[t, 14:21])
    share = lambda x, y: (np.concatenate(x) * np.concatenate(y)).sum(0) / (np.concatenate(x) ** 2).sum(0)  # noqa: E731
    x_sim, y_sim = [np.array(x_sim)], [np.array(y_sim)]
    np.testing.assert_allclose(share(x_file, y_file), FILE_VELOCITY_SHARE, atol=5e-4)
    np.testing.assert_allclose(share(x_sim, y_sim), FILE_VELOCITY_SHARE, rtol=0.4, atol=0.01)


@needs_robosuite
def test_ten_files_import_as_ten_sources(files, tmp_path):
    out = tmp_path / "nut.h5"
    res = runner.invoke(
        app, ["demos", "import", *map(str, files), "--format", "uid-h5", "--task", TASK_ID, "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    demos = load(out)
    assert demos.task == TASK_ID and (demos.obs_dim, demos.act_dim) == (44, 7)
    assert len(demos.source_names) == 10 and demos.n == 5060 and len(demos.episode_bounds()) == 10
    by_id = {int(name.rsplit("ID", 1)[1]): ret for name, ret in zip(demos.source_names, demos.episode_returns())}
    assert by_id == RETURNS
    assert demos.truncated.sum() == 10 and not demos.terminated.any()  # 500-511 steps: the 500-step limit


@needs_robosuite
def test_each_step_reports_whether_and_when_the_episode_first_reached(env, monkeypatch):
    """The task metrics (uidil.envs.vector.task_metrics) of Nut Assembly: whether the grip site has come within
    reach of the handle so far (the files' 0/1 reward: 10 x reach >= 0.3) and at which step it first did."""
    script = iter([0.0, 0.02, 0.05, 0.0, 0.05, 0.0, 0.0, 0.04])  # reach stage values: 10 x >= 0.3 at steps 3, 5
    monkeypatch.setattr(env, "reach_reward", lambda: next(script))
    got = []
    for _ in range(5):
        *_, info = env.step(np.zeros(7))
        got.append((info["task/reached"], info["task/first_reach_step"]))
    assert got[:2] == [(0.0, pytest.approx(np.nan, nan_ok=True))] * 2
    assert got[2:] == [(1.0, 3.0)] * 3  # stays reached, the first time kept
    env.reset(seed=1)  # a new episode starts afresh
    *_, info = env.step(np.zeros(7))
    assert info["task/reached"] == 0.0 and np.isnan(info["task/first_reach_step"])
    *_, info = env.step(np.zeros(7))
    assert (info["task/reached"], info["task/first_reach_step"]) == (0.0, pytest.approx(np.nan, nan_ok=True))
    *_, info = env.step(np.zeros(7))
    assert (info["task/reached"], info["task/first_reach_step"]) == (1.0, 3.0)
