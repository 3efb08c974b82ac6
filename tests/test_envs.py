"""Task registry, vectorised stepping and rollout collection."""

import numpy as np
import pytest

from uidil.envs import check_fits, parse_env_kwargs, task_spec
from uidil.envs.toy import TASK_ID
from uidil.envs.vector import Collector, SerialVecEnv
from uidil.errors import UidError
from uidil.nets import GaussianPolicy, NumpyActor


def test_task_sizes_and_kwargs():
    assert (task_spec("HalfCheetah-v5").obs_dim, task_spec("HalfCheetah-v5").act_dim) == (17, 6)
    assert task_spec("Ant-v4").obs_dim == 111  # contact forces on by default, as in the authors' files
    assert task_spec("Ant-v4", {"use_contact_forces": False}).obs_dim == 27
    assert task_spec("HalfCheetah-v5", {"max_episode_steps": 50}).max_episode_steps == 50
    assert parse_env_kwargs(["a=1", "b=true", "c=0.5", "d=hello", "e=[1, 2]"]) == {
        "a": 1,
        "b": True,
        "c": 0.5,
        "d": "hello",
        "e": [1, 2],
    }
    with pytest.raises(UidError, match="KEY=VALUE"):
        parse_env_kwargs(["oops"])


def test_unknown_task_lists_close_names():
    with pytest.raises(UidError, match="HalfCheetah-v5"):
        task_spec("HalfCheetah-v9")
    with pytest.raises(UidError, match="does not accept"):
        task_spec("HalfCheetah-v5", {"no_such_kwarg": 1})


def test_check_fits_names_both_sizes():
    with pytest.raises(UidError, match=r"observation size 11 .* observation size 17"):
        check_fits(task_spec("HalfCheetah-v5"), 11, 6)


def test_serial_vec_env_autoreset_and_final_obs():
    venv = SerialVecEnv("HalfCheetah-v5", 2, {"max_episode_steps": 5}, seed=3)
    obs = venv.reset()
    for t in range(5):
        res = venv.step(np.zeros((2, 6)) + 5.0)  # out-of-range actions are clipped before stepping
        if t < 4:
            assert not res.truncated.any() and np.allclose(res.obs, res.final_obs)
    assert res.truncated.all() and not res.terminated.any()
    assert len(res.episodes) == 2 and all(length == 5 for _, _, length in res.episodes)
    assert not np.allclose(res.obs, res.final_obs)  # the new episode's first observation
    # control cost charged on clipped actions: 0.1 * 6 * 1^2 per step at most
    venv.close()
    assert obs.shape == (2, 17)


def test_collector_workers_equal_in_process():
    """One worker process produces exactly the rollout and evaluations of the in-process collector."""
    pol = GaussianPolicy(2, 2, (8,))
    actor = NumpyActor(pol)
    outs = []
    for workers in (0, 1):
        with Collector(TASK_ID, 3, 20, eval_episodes=2, seed=5, num_workers=workers) as col:
            a, ep_a = col.collect(actor)
            b, _ = col.collect(actor)
            ev = col.evaluate(actor)
        outs.append((a, b, ev, ep_a))
    (a0, b0, ev0, _), (a1, b1, ev1, _) = outs
    for k in a0:
        assert np.array_equal(a0[k], a1[k]) and np.array_equal(b0[k], b1[k]), k
    assert np.allclose(ev0[0], ev1[0])
    assert not np.array_equal(a0["obs"], b0["obs"])  # the second rollout continues the first


def test_collector_two_workers_split_envs():
    actor = NumpyActor(GaussianPolicy(2, 2, (8,)))
    with Collector(TASK_ID, 4, 60, eval_episodes=3, seed=0, num_workers=2) as col:
        arrays, episodes = col.collect(actor)
        returns, lengths = col.evaluate(actor)
    assert arrays["obs"].shape == (60, 4, 2)
    assert sorted(i for i, _, _ in episodes) == [0, 1, 2, 3]  # every copy ended one 50-step episode
    assert (arrays["truncated"].sum(0) == 1).all()
    assert returns.shape == (3,) and (lengths == 50).all()
    # next_obs is the following observation inside an episode
    t = 10
    assert np.allclose(arrays["next_obs"][t], arrays["obs"][t + 1])


# ----------------------------------------------------------------------------- direct MuJoCo stepping

FAST_TASKS = ("HalfCheetah-v5", "Walker2d-v5")


def _compare_vec_envs(task, kwargs, steps, n=4, seed=7, scale=1.0):
    """Step a directly stepped SerialVecEnv and a gymnasium-stepped one with the same seeds and actions."""
    fast = SerialVecEnv(task, n, kwargs, seed=seed)
    slow = SerialVecEnv(task, n, kwargs, seed=seed, direct=False)
    assert fast.direct and not slow.direct
    rng = np.random.default_rng(seed)
    o_f, o_s = fast.reset(), slow.reset()
    assert np.array_equal(o_f, o_s)
    ends = {"terminated": 0, "truncated": 0}
    episodes = []
    for t in range(steps):
        # beyond the action bounds sometimes: both clip the same way
        act = scale * rng.standard_normal((n, fast.act_dim))
        a, b = fast.step(act), slow.step(act)
        for field in ("obs", "final_obs", "rewards", "terminated", "truncated"):
            x, y = getattr(a, field), getattr(b, field)
            assert x.dtype == y.dtype and np.array_equal(x, y), (task, t, field)
        assert a.episodes == b.episodes, (task, t)  # (index, return, length): returns equal exactly
        ends["terminated"] += int(a.terminated.sum())
        ends["truncated"] += int(a.truncated.sum())
        episodes.extend(a.episodes)
    assert np.array_equal(fast._ret, slow._ret) and np.array_equal(fast._len, slow._len)
    fast.close()
    slow.close()
    return ends, episodes


@pytest.mark.parametrize("task", FAST_TASKS)
def test_direct_stepping_equals_gymnasium(task):
    """Observations, rewards, flags and episode returns bit-identical to gymnasium over thousands of
    steps with resets: time limits (both tasks) and falls (Walker2d)."""
    ends, episodes = _compare_vec_envs(task, {"max_episode_steps": 300}, 1500)
    assert len(episodes) >= 4 * 4
    assert ends["terminated"] > 0 if task == "Walker2d-v5" else ends["truncated"] > 0
    if task == "Walker2d-v5":  # random actions fall within 300 steps; a shorter limit also truncates
        ends, _ = _compare_vec_envs(task, {"max_episode_steps": 25}, 1000, seed=3, scale=0.5)
        assert ends["truncated"] > 0 and ends["terminated"] > 0
    # the default time limit (1,000 steps), smaller actions: longer Walker2d episodes
    ends, _ = _compare_vec_envs(task, None, 1200, n=2, seed=1, scale=0.3)
    assert ends["truncated"] + ends["terminated"] > 0


@pytest.mark.parametrize(
    "task, kwargs",
    [
        (
            "HalfCheetah-v5",
            {
                "forward_reward_weight": 2.0,
                "ctrl_cost_weight": 0.3,
                "reset_noise_scale": 0.2,
                "exclude_current_positions_from_observation": False,
                "max_episode_steps": 100,
            },
        ),
        (
            "Walker2d-v5",
            {
                "healthy_reward": 0.5,
                "healthy_z_range": [0.9, 2.0],
                "healthy_angle_range": (-0.5, 0.5),
                "ctrl_cost_weight": 0.01,
                "forward_reward_weight": 1.5,
                "max_episode_steps": 200,
            },
        ),
        (
            "Walker2d-v5",
            {
                "terminate_when_unhealthy": False,
                "exclude_current_positions_from_observation": False,
                "max_episode_steps": 150,
            },
        ),
    ],
)
def test_direct_stepping_equals_gymnasium_with_kwargs(task, kwargs):
    ends, _ = _compare_vec_envs(task, kwargs, 600, n=3, seed=11)
    assert ends["truncated"] + ends["terminated"] > 0
    if kwargs.get("terminate_when_unhealthy") is False:
        assert ends["terminated"] == 0


@pytest.mark.parametrize("task", FAST_TASKS)
def test_direct_stepper_equals_raw_env_step_float64(task):
    """Before uidil's float32 casts: the stepper's float64 results equal gymnasium's ``env.step``."""
    from uidil.envs.fast import direct_stepper
    from uidil.envs.registry import make_env

    n = 3
    envs_f = [make_env(task) for _ in range(n)]
    envs_s = [make_env(task) for _ in range(n)]
    raw_s = [e.unwrapped for e in envs_s]
    stepper = direct_stepper(task, {}, [e.unwrapped for e in envs_f])
    assert stepper is not None
    for i in range(n):
        o1, o2 = envs_f[i].reset(seed=i)[0], envs_s[i].reset(seed=i)[0]
        assert np.array_equal(o1, o2)
    rng = np.random.default_rng(0)
    low, high = envs_f[0].action_space.low, envs_f[0].action_space.high
    resets = 0
    for t in range(2000):
        act = np.clip(rng.standard_normal((n, len(low))), low, high)
        obs, rew, term = stepper.step(act)
        for i in range(n):
            o, r, te, tr, _ = raw_s[i].step(act[i])
            assert obs.dtype == o.dtype and np.array_equal(obs[i], o), (t, i)
            assert rew[i] == r and bool(term[i]) == te and not tr, (t, i)
            if te or t % 500 == 499:
                resets += 1
                assert np.array_equal(envs_f[i].reset()[0], envs_s[i].reset()[0])
    assert resets > 0
    for e in envs_f + envs_s:
        e.close()


def test_direct_stepping_falls_back_to_gymnasium(monkeypatch):
    """Other tasks, unusual keyword arguments and UIDIL_DIRECT_STEP=0 step through gymnasium."""
    assert SerialVecEnv("HalfCheetah-v5", 1).direct and SerialVecEnv("Walker2d-v5", 1).direct
    assert SerialVecEnv("HalfCheetah-v5", 1, {"max_episode_steps": 50}).direct
    for task, kwargs in [
        ("Hopper-v5", None),
        ("HalfCheetah-v4", None),
        ("Walker2d-v4", None),
        (TASK_ID, None),
        ("HalfCheetah-v5", {"frame_skip": 2}),
        ("Walker2d-v5", {"frame_skip": 8}),
        ("HalfCheetah-v5", {"render_mode": "rgb_array"}),
    ]:
        assert not SerialVecEnv(task, 1, kwargs).direct, (task, kwargs)
    assert not SerialVecEnv("HalfCheetah-v5", 1, direct=False).direct
    monkeypatch.setenv("UIDIL_DIRECT_STEP", "0")
    assert not SerialVecEnv("Walker2d-v5", 1).direct
    # a subclass may change step(): not reproduced
    from gymnasium.envs.mujoco.half_cheetah_v5 import HalfCheetahEnv

    from uidil.envs.fast import supported

    class Changed(HalfCheetahEnv):
        pass

    env = Changed()
    assert not supported("HalfCheetah-v5", {}, [env])
    env.close()


def test_collector_direct_equals_gymnasium_in_workers():
    """Rollouts and evaluations from worker processes do not depend on who steps MuJoCo."""
    pol = GaussianPolicy(17, 6, (8,))
    actor = NumpyActor(pol)
    outs = []
    for direct in (True, False):
        with Collector(
            "HalfCheetah-v5",
            4,
            30,
            eval_episodes=2,
            env_kwargs={"max_episode_steps": 40},
            seed=2,
            num_workers=2,
            direct=direct,
        ) as col:
            a, ep_a = col.collect(actor)
            b, ep_b = col.collect(actor)
            ev = col.evaluate(actor)
        outs.append((a, b, ev, ep_a + ep_b))
    (a0, b0, ev0, ep0), (a1, b1, ev1, ep1) = outs
    for k in a0:
        assert np.array_equal(a0[k], a1[k]) and np.array_equal(b0[k], b1[k]), k
    assert np.array_equal(ev0[0], ev1[0]) and np.array_equal(ev0[1], ev1[1])
    assert ep0 == ep1 and len(ep0) == 4


def test_direct_stepping_resumes_from_a_snapshot():
    """A snapshot (uidil.envs.snapshot) restored into fresh, directly stepped copies continues exactly."""
    from uidil.envs.snapshot import set_venv_state, venv_state

    rng = np.random.default_rng(4)
    acts = np.clip(0.5 * rng.standard_normal((260, 3, 6)), -1, 1)
    a = SerialVecEnv("Walker2d-v5", 3, {"max_episode_steps": 60}, seed=9)
    a.reset()
    for t in range(130):
        a.step(acts[t])
    noise = np.random.default_rng(0)
    state = venv_state(a, np.zeros((3, 17), np.float32), noise)
    b = SerialVecEnv("Walker2d-v5", 3, {"max_episode_steps": 60}, seed=123)  # other seeds: overwritten
    b.reset()
    b.step(acts[0])
    set_venv_state(b, state, np.random.default_rng(1))
    assert a.direct and b.direct
    for t in range(130, 260):
        x, y = a.step(acts[t]), b.step(acts[t])
        assert np.array_equal(x.obs, y.obs) and np.array_equal(x.rewards, y.rewards), t
        assert x.episodes == y.episodes and np.array_equal(x.terminated, y.terminated), t
