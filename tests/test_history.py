"""The observation history (uidil.history, --bc-history): stacked rows by hand, the actor that keeps them, a
clone that needs it to fit, and a trained policy that plays, saves and reloads with it."""

import json

import numpy as np
import pytest
import torch

import uidil
from uidil.algorithms.bc import fit_bc
from uidil.envs.registry import make_env
from uidil.errors import UidError
from uidil.evaluate import evaluate_policy
from uidil.history import HistoryActor, stack_history
from uidil.nets import GaussianPolicy, NumpyActor


def test_stack_history_rows_by_hand_with_each_episode_starting_afresh():
    obs = np.arange(5, dtype=np.float32)[:, None] * np.array([[1.0, 10.0]], np.float32)  # o_t = (t, 10 t)
    rows = stack_history(obs, [(0, 3), (3, 5)], 2)
    assert rows.shape == (5, 6)
    # [o_t, o_t-1, o_t-2], the episode's first observation repeated before it
    np.testing.assert_array_equal(rows[:, ::2], [[0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 3, 3], [4, 3, 3]])
    np.testing.assert_array_equal(rows[:, 1::2], 10 * rows[:, ::2])
    np.testing.assert_array_equal(stack_history(obs, [(0, 5)], 0), obs)  # k = 0: the observations themselves
    with pytest.raises(UidError, match="cover 3 of 5"):
        stack_history(obs, [(0, 3)], 1)
    with pytest.raises(UidError, match=">= 0"):
        stack_history(obs, [(0, 5)], -1)


class Echo:
    """An actor whose action is its input row, to see what the history actor hands on."""

    def mean_action(self, rows):
        return rows


def test_history_actor_shifts_and_starts_afresh_on_demand():
    actor = HistoryActor(Echo(), 2)
    first = actor.mean_action(np.array([[1.0], [5.0]]))
    np.testing.assert_array_equal(first, [[1, 1, 1], [5, 5, 5]])
    np.testing.assert_array_equal(actor.mean_action(np.array([[2.0], [6.0]])), [[2, 1, 1], [6, 5, 5]])
    np.testing.assert_array_equal(actor.mean_action(np.array([[3.0], [7.0]])), [[3, 2, 1], [7, 6, 5]])
    # one copy starts a new episode, the other goes on
    np.testing.assert_array_equal(
        actor.history.push(np.array([[9.0], [8.0]]), np.array([True, False])), [[9, 9, 9], [8, 7, 6]]
    )
    actor.start_episodes()
    np.testing.assert_array_equal(actor.mean_action(np.array([[4.0], [4.0]])), [[4, 4, 4], [4, 4, 4]])
    with pytest.raises(UidError, match="at least one past step"):
        HistoryActor(Echo(), 0)


def test_a_clone_needs_the_history_to_copy_an_action_that_depends_on_the_motion(one_thread):
    """a_t = o_t - o_t-1 (the motion since the last step) on random walks: from o_t alone the best guess is about 0;
    with one past observation a linear clone fits it."""
    rng = np.random.default_rng(0)
    walks = np.cumsum(rng.normal(size=(40, 50, 1)), axis=1).astype(np.float32)  # 40 episodes of 50 steps
    obs = walks.reshape(-1, 1)
    bounds = [(50 * i, 50 * (i + 1)) for i in range(40)]
    hist = stack_history(obs, bounds, 1)
    act = hist[:, :1] - hist[:, 1:]
    errors = {}
    for k, rows in ((0, obs), (1, hist)):
        torch.manual_seed(0)
        pol = GaussianPolicy(rows.shape[1], 1, hidden=(32,), obs_norm=True)
        fit_bc(pol, rows, act, steps=1500, lr=3e-3)
        errors[k] = float(np.mean((NumpyActor(pol).mean_action(rows) - act) ** 2))
    assert errors[1] < 0.05 < 0.5 < errors[0], errors  # the action's variance is about 1 (0.98 here)


@pytest.fixture(scope="module")
def history_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("history") / "run"
    cfg = uidil.TrainConfig.from_preset("fast", method="bc", out=str(out), bc_history=2, eval_episodes=3)
    uidil.train(cfg, uidil.load_demonstrations("halfcheetah-v5-d2"))
    return out


def test_a_history_policy_plays_saves_and_reloads_with_its_history(history_run, tmp_path):
    assert json.loads((history_run / "config.json").read_text())["bc_history"] == 2
    policy = uidil.load_policy(history_run)
    assert policy.history == 2 and policy.obs_dim == 17 and policy.networks[0].obs_dim == 51
    assert "history=2" in repr(policy)
    # evaluation restarts the history with each round of episodes: the same seed, the same returns
    a = evaluate_policy(policy, episodes=3, seed=5)
    np.testing.assert_array_equal(a, evaluate_policy(policy, episodes=3, seed=5))
    # one episode by hand through predict with episode_start equals the policy's own evaluation of one episode
    # (of one: float32 products differ in the last bit with the batch size, and HalfCheetah amplifies that)
    one = evaluate_policy(policy, episodes=1, seed=5)
    env = make_env(policy.task, policy.env_kwargs)  # the fast preset: 200-step episodes
    obs, _ = env.reset(seed=5)
    ret, start, done = 0.0, True, False
    while not done:
        act, _ = policy.predict(obs, episode_start=start)
        obs, r, term, trunc, _ = env.step(act)
        ret, start, done = ret + r, False, term or trunc
    assert ret == pytest.approx(one[0], rel=1e-6)
    # the rows it plays are the stacked ones: the same network on the plain observation repeated 3 times
    o = obs.astype(np.float32)[None]
    policy.start_episodes()
    np.testing.assert_allclose(policy.mean_action(o), NumpyActor(policy.networks[0]).mean_action(np.tile(o, 3)))
    again = uidil.load_policy(policy.save(tmp_path / "p.pt"))
    assert again.history == 2
    np.testing.assert_array_equal(evaluate_policy(again, episodes=3, seed=5), a)


def test_only_the_cloning_methods_read_the_history(tmp_path):
    demos = uidil.load_demonstrations("halfcheetah-v5-d2")
    cfg = uidil.TrainConfig.from_preset("fast", method="gail", out=str(tmp_path / "g"), bc_history=2)
    with pytest.raises(UidError, match="bc.history"):
        uidil.train(cfg, demos)
    cfg = uidil.TrainConfig.from_preset("fast", method="bc", out=str(tmp_path / "b"), bc_history=-1)
    with pytest.raises(UidError, match="bc.history"):
        uidil.train(cfg, demos)
    assert not (tmp_path / "g").exists() and not (tmp_path / "b").exists()
