"""T-REX / D-REX: the Bradley-Terry loss, snippet sampling, reward learning on the toy task, D-REX rollouts."""

import math

import numpy as np
import pytest
import torch

from uidil.algorithms.rex import (
    LearnedReward,
    RewardNet,
    bradley_terry_loss,
    drex_rollouts,
    drex_trajectories,
    learned_reward_fn,
    predicted_returns,
    sample_snippet_pairs,
    train_reward,
    trex_trajectories,
)
from uidil.data import Demonstrations
from uidil.envs import toy
from uidil.errors import UidError

# ----------------------------------------------------------------------------- the loss


def test_bradley_terry_loss_by_hand():
    ri = torch.tensor([1.0])
    rj = torch.tensor([2.0])
    # j preferred: -log(e^2 / (e^1 + e^2)) = log(1 + e^-1)
    assert float(bradley_terry_loss(ri, rj, torch.tensor([1.0]))) == pytest.approx(math.log(1 + math.exp(-1)), abs=1e-6)
    # i preferred: -log(e^1 / (e^1 + e^2)) = log(1 + e^1)
    assert float(bradley_terry_loss(ri, rj, torch.tensor([0.0]))) == pytest.approx(math.log(1 + math.e), abs=1e-6)
    # equal returns: log 2 whatever the label; and the batch mean
    assert float(bradley_terry_loss(torch.tensor([3.0]), torch.tensor([3.0]), torch.tensor([1.0]))) == pytest.approx(
        math.log(2), abs=1e-6
    )
    both = bradley_terry_loss(torch.tensor([1.0, 1.0]), torch.tensor([2.0, 2.0]), torch.tensor([1.0, 0.0]))
    assert float(both) == pytest.approx(0.5 * (math.log(1 + math.exp(-1)) + math.log(1 + math.e)), abs=1e-6)
    # large returns stay finite (log-softmax)
    big = bradley_terry_loss(torch.tensor([1000.0]), torch.tensor([-1000.0]), torch.tensor([1.0]))
    assert float(big) == pytest.approx(2000.0)


def test_bradley_terry_gradient_pushes_preferred_up():
    ri = torch.tensor([0.5], requires_grad=True)
    rj = torch.tensor([0.5], requires_grad=True)
    bradley_terry_loss(ri, rj, torch.tensor([1.0])).backward()
    assert rj.grad.item() == pytest.approx(-0.5) and ri.grad.item() == pytest.approx(0.5)


# ----------------------------------------------------------------------------- snippet pairs


def _indexed_trajectories(lengths):
    """Row t of trajectory k is (t, k): a snippet's start and origin can be read off its first row."""
    return [np.stack([np.arange(n), np.full(n, k)], axis=1).astype(np.float32) for k, n in enumerate(lengths)]


def test_sample_snippet_pairs_shapes_rule_labels_and_determinism():
    lengths = [30, 45, 60, 80, 80]
    ranks = [0.0, 1.0, 2.0, 3.0, 3.0]  # the last two tie: never paired
    trajs = _indexed_trajectories(lengths)
    oi, oj, pj = sample_snippet_pairs(trajs, ranks, 400, 20, np.random.default_rng(1))
    assert oi.shape == oj.shape == (400, 20, 2) and pj.shape == (400,)
    assert oi.dtype == np.float32 and set(np.unique(pj)) <= {0.0, 1.0}
    ki, kj = oi[:, 0, 1].astype(int), oj[:, 0, 1].astype(int)
    si, sj = oi[:, 0, 0], oj[:, 0, 0]
    r = np.asarray(ranks)
    assert (r[ki] != r[kj]).all()
    np.testing.assert_array_equal(pj, (r[kj] > r[ki]).astype(np.float32))
    # consecutive rows of one trajectory
    np.testing.assert_array_equal(oi[:, :, 0] - si[:, None], np.tile(np.arange(20), (400, 1)))
    # the better snippet starts no earlier than the worse one
    s_better = np.where(pj == 1, sj, si)
    s_worse = np.where(pj == 1, si, sj)
    assert (s_better >= s_worse).all() and (s_better > s_worse).mean() > 0.5
    # snippets fit in their trajectories; both orders occur
    assert (si + 20 <= np.asarray(lengths)[ki]).all() and (sj + 20 <= np.asarray(lengths)[kj]).all()
    assert 0.3 < pj.mean() < 0.7
    again = sample_snippet_pairs(trajs, ranks, 400, 20, np.random.default_rng(1))
    for a, b in zip((oi, oj, pj), again):
        np.testing.assert_array_equal(a, b)
    other = sample_snippet_pairs(trajs, ranks, 400, 20, np.random.default_rng(2))
    assert not np.array_equal(oi, other[0])


def test_sample_snippet_pairs_short_trajectories_and_errors():
    trajs = _indexed_trajectories([12, 60, 60])
    with pytest.warns(UserWarning, match="12 steps"):
        oi, oj, _ = sample_snippet_pairs(trajs, [0, 1, 2], 50, 20, np.random.default_rng(0))
    assert oi.shape == (50, 12, 2)
    oi, oj, _ = sample_snippet_pairs(trajs, [0, 1, 2], 50, 20, np.random.default_rng(0), short="skip")
    assert oi.shape == (50, 20, 2) and set(oi[:, 0, 1]) | set(oj[:, 0, 1]) == {1.0, 2.0}
    with pytest.raises(UidError, match="different quality"):
        sample_snippet_pairs(trajs, [1, 1, 1], 10, 5, np.random.default_rng(0))
    with pytest.raises(UidError, match="different quality"):
        sample_snippet_pairs(trajs, [0, 1, 1], 10, 20, np.random.default_rng(0), short="skip")
    # a rank gap excludes close pairs (trajectories 0 and 1 are 0.2 apart)
    oi, oj, _ = sample_snippet_pairs(trajs, [0.0, 0.2, 1.0], 200, 5, np.random.default_rng(0), min_rank_gap=0.3)
    assert (np.sort(np.stack([oi[:, 0, 1], oj[:, 0, 1]], 1), 1) != [0, 1]).any(1).all()


# ----------------------------------------------------------------------------- reward learning on the toy task


NOISES = (0.0, 0.5, 1.0, 2.0)


def _toy_set(seed0, episodes, noises=NOISES):
    parts = [toy.scripted_demos(episodes, noise=n, seed=seed0 + k, name=f"noise{n}") for k, n in enumerate(noises)]
    return Demonstrations.concatenate(parts)


def _pairwise_accuracy(pred, true):
    i, j = np.triu_indices(len(true), 1)
    differ = true[i] != true[j]
    return float(((pred[i] > pred[j]) == (true[i] > true[j]))[differ].mean())


def test_trex_learns_a_reward_that_ranks_held_out_trajectories(one_thread):
    torch.manual_seed(0)
    demos = _toy_set(seed0=1, episodes=4)
    trajs, ranks = trex_trajectories(demos)
    assert len(trajs) == 16 and all(t.shape == (50, 2) for t in trajs)
    # rank = the demonstrator's mean return, so less noise ranks higher here
    by_noise = [ranks[4 * k] for k in range(4)]
    assert by_noise == sorted(by_noise, reverse=True) and len(set(ranks)) == 4

    net = RewardNet.for_trajectories(trajs)
    oi, oj, pj = sample_snippet_pairs(trajs, ranks, 1000, 20, np.random.default_rng(0))
    metrics = train_reward(net, oi, oj, pj, iterations=500, lr=1e-3, seed=0)
    assert metrics["loss"] < metrics["initial_loss"] and metrics["accuracy"] > 0.85

    held = _toy_set(seed0=100, episodes=3, noises=(0.0, 0.25, 0.5, 1.0, 1.5, 2.0))
    held_trajs = [held.observations[a:b] for a, b in held.episode_bounds()]
    pred = predicted_returns(net, held_trajs)
    true = held.episode_returns()
    acc = _pairwise_accuracy(pred, true)
    assert acc > 0.8, acc

    # the reward for RL: standardised on the training snippets, deterministic, right shape
    fn = learned_reward_fn(net)
    r = fn(held.observations[:7], held.actions[:7])
    assert r.shape == (7,) and r.dtype == np.float32
    all_rows = np.concatenate([oi, oj]).reshape(-1, 2)
    z = fn(all_rows, np.zeros((len(all_rows), 2)))
    assert abs(z.mean()) < 1e-3 and abs(z.std() - 1) < 1e-2
    raw = learned_reward_fn(net, normalise="none")(held.observations[:7], held.actions[:7])
    np.testing.assert_allclose(r, (raw - metrics["reward_mean"]) / metrics["reward_std"], rtol=1e-4, atol=1e-5)
    # states near the goal get more reward than far ones
    near, far = fn(np.array([[0.0, 0.0]]), np.zeros((1, 2))), fn(np.array([[0.9, -0.9]]), np.zeros((1, 2)))
    assert near[0] > far[0]


def test_trex_trajectories_labels_and_options():
    demos = _toy_set(seed0=3, episodes=2, noises=(0.0, 1.0))
    trajs, ranks = trex_trajectories(demos, by="episode", use_actions=True)
    assert trajs[0].shape == (50, 4)
    np.testing.assert_allclose(ranks, demos.episode_returns())
    with pytest.raises(UidError, match="no rewards"):
        trex_trajectories(demos.without_labels())
    with pytest.raises(UidError, match="two demonstrators"):
        trex_trajectories(toy.scripted_demos(2, noise=0.0, seed=0))
    net = RewardNet.for_trajectories(trajs, use_actions=True, obs_dim=2)
    fn = learned_reward_fn(net, normalise="none")
    assert fn(demos.observations[:3], demos.actions[:3]).shape == (3,)
    with pytest.raises(UidError, match="size 4"):
        fn(demos.observations[:3], demos.actions[:3, :1])


# ----------------------------------------------------------------------------- D-REX


class ScriptedActor:
    def mean_action(self, obs):
        return toy.expert_action(obs)


def test_drex_rollouts_rank_by_noise():
    levels = (0.0, 0.5, 1.0)
    out = drex_rollouts(ScriptedActor(), toy.TASK_ID, noise_levels=levels, episodes_per_level=4, seed=0)
    assert len(out.trajectories) == 12
    assert all(t.shape == (toy.HORIZON, 2) and t.dtype == np.float32 for t in out.trajectories)
    assert out.lengths == [toy.HORIZON] * 12
    assert out.ranks == [-e for e in levels for _ in range(4)] and out.noise == [e for e in levels for _ in range(4)]
    means = [np.mean(out.returns[4 * k : 4 * k + 4]) for k in range(3)]
    assert means[0] > means[1] > means[2], means
    assert means[0] > -5  # the noiseless scripted expert (about -2.5)
    # deterministic for a seed; another seed gives other starts
    trajs, ranks = drex_trajectories(ScriptedActor(), toy.TASK_ID, noise_levels=levels, episodes_per_level=4, seed=0)
    assert ranks == out.ranks and all(np.array_equal(a, b) for a, b in zip(trajs, out.trajectories))
    trajs2, _ = drex_trajectories(ScriptedActor(), toy.TASK_ID, noise_levels=levels, episodes_per_level=4, seed=1)
    assert not np.array_equal(trajs2[0], trajs[0])
    # with actions: executed (clipped) actions, within the bounds
    wa = drex_rollouts(ScriptedActor(), toy.TASK_ID, noise_levels=(1.0,), episodes_per_level=2, use_actions=True)
    assert wa.trajectories[0].shape == (toy.HORIZON, 4) and np.abs(wa.trajectories[0][:, 2:]).max() <= 1.0
    with pytest.raises(UidError, match=r"\[0, 1\]"):
        drex_rollouts(ScriptedActor(), toy.TASK_ID, noise_levels=(1.5,))


# ----------------------------------------------------------------------------- the reward in checkpoints


@pytest.mark.parametrize("normalise", ["standardise", "scale", "none"])
@pytest.mark.parametrize("use_actions", [False, True])
def test_learned_reward_rebuilds_from_its_state_dict_to_the_bit(normalise, use_actions):
    demos = _toy_set(seed0=5, episodes=2, noises=(0.0, 1.0))
    trajs, ranks = trex_trajectories(demos, use_actions=use_actions)
    torch.manual_seed(0)
    net = RewardNet.for_trajectories(trajs, use_actions=use_actions, obs_dim=2 if use_actions else None, hidden=(8, 8))
    oi, oj, pj = sample_snippet_pairs(trajs, ranks, 200, 10, np.random.default_rng(0))
    train_reward(net, oi, oj, pj, iterations=20, seed=0)
    fn = learned_reward_fn(net, normalise=normalise, clip=3.0)
    again = LearnedReward.from_state_dict(fn.state_dict())
    obs, act = demos.observations, demos.actions
    np.testing.assert_array_equal(again(obs, act), fn(obs, act))
    assert again.normalise == normalise and again.clip == 3.0
    # a later change to the network changes neither
    with torch.no_grad():
        for p in net.parameters():
            p.add_(1.0)
    np.testing.assert_array_equal(again(obs, act), fn(obs, act))


def test_a_resumed_trex_run_keeps_its_reward_instead_of_fitting_a_new_one(tmp_path, monkeypatch):
    """The learned reward goes into the checkpoint: resuming (on another machine, where a new fit can
    differ) optimises the reward the run started with, and does not fit again."""
    import json
    from dataclasses import replace

    import uidil.algorithms.reward_learning as reward_learning
    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig, apply_preset
    from uidil.data import save

    path = tmp_path / "toy.h5"
    save(_toy_set(seed0=7, episodes=2, noises=(0.0, 1.0)), path)
    fields = {"rex_pairs": 200, "rex_iterations": 30, "steps": 2000}
    cfg = TrainConfig(method="t-rex", task=toy.TASK_ID, demos=str(path), out=str(tmp_path / "t-rex"), **fields)
    cfg = apply_preset(cfg, "fast", explicit={"task", "demos", "out", *fields})
    train_run(cfg, progress=False)
    out = tmp_path / "t-rex"
    saved = torch.load(out / "checkpoints" / "latest.pt", weights_only=False)
    assert "learned_reward" in saved and saved["prepare_metrics"]["rex/pairs"] == 200
    first = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]

    def refit(*args, **kwargs):
        raise AssertionError("the resumed run fitted its reward again")

    monkeypatch.setattr(reward_learning, "prepare_trex", refit)
    train_run(replace(cfg, steps=3000), resume=True, progress=False)
    resumed = torch.load(out / "checkpoints" / "latest.pt", weights_only=False)
    for k, v in saved["learned_reward"]["weights"].items():
        torch.testing.assert_close(resumed["learned_reward"]["weights"][k], v, rtol=0, atol=0)
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert rows[: len(first)] == first and rows[-1]["step"] == 3000
    assert rows[-1]["rex/loss"] == first[-1]["rex/loss"]  # the setup's metrics come back with the reward
