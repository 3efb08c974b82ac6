"""Generator learners: GAE by hand, conjugate gradient, Gaussian densities, TRPO's trust region."""

import math

import numpy as np
import pytest
import torch

from uidil.nets import GaussianPolicy, NumpyActor, ValueNet, gaussian_kl, gaussian_log_prob
from uidil.rl import PPO, TRPO, PPOConfig, Rollout, TRPOConfig, compute_gae
from uidil.rl.trpo import conjugate_gradient


def test_gae_by_hand_with_truncation_bootstrap():
    # One env, 3 steps; the episode is truncated (time limit) at t=1 and a new one starts at t=2.
    r = np.array([[1.0], [2.0], [3.0]])
    v = np.array([[0.5], [1.0], [2.0]])
    nv = np.array([[1.0], [4.0], [5.0]])  # V(s_{t+1}); at t=1 the final observation's value is 4
    term = np.zeros((3, 1), bool)
    trunc = np.array([[False], [True], [False]])
    g, lam = 0.9, 0.5
    adv, ret = compute_gae(r, v, nv, term, trunc, g, lam, bootstrap_truncation=True)
    d2 = 3 + 0.9 * 5 - 2.0  # 5.5
    d1 = 2 + 0.9 * 4 - 1.0  # 4.6 (bootstrapped from the final observation)
    d0 = 1 + 0.9 * 1.0 - 0.5  # 1.4
    a1 = d1  # the chain is cut at the episode end
    a0 = d0 + g * lam * a1
    assert adv[:, 0] == pytest.approx([a0, a1, d2], rel=1e-6)
    assert ret[:, 0] == pytest.approx([a0 + 0.5, a1 + 1.0, d2 + 2.0], rel=1e-6)
    # The authors' behaviour: the truncation is terminal, no bootstrap.
    adv2, _ = compute_gae(r, v, nv, term, trunc, g, lam, bootstrap_truncation=False)
    assert adv2[1, 0] == pytest.approx(2 - 1.0)
    # A true termination is never bootstrapped.
    adv3, _ = compute_gae(r, v, nv, trunc, np.zeros_like(trunc), g, lam, bootstrap_truncation=True)
    assert adv3[1, 0] == pytest.approx(2 - 1.0)


def test_conjugate_gradient_solves_spd_system():
    torch.manual_seed(0)
    a = torch.randn(6, 6, dtype=torch.float64)
    A = a @ a.T + 6 * torch.eye(6, dtype=torch.float64)
    b = torch.randn(6, dtype=torch.float64)
    x = conjugate_gradient(lambda v: A @ v, b, iters=20)
    assert torch.allclose(A @ x, b, atol=1e-8)


def test_gaussian_density_and_kl_match_torch():
    torch.manual_seed(0)
    mean, log_std, act = torch.randn(5, 3), torch.randn(3) * 0.3, torch.randn(5, 3)
    dist = torch.distributions.Normal(mean, log_std.exp())
    assert torch.allclose(gaussian_log_prob(mean, log_std, act), dist.log_prob(act).sum(-1), atol=1e-5)
    mean2, log_std2 = torch.randn(5, 3), torch.randn(3) * 0.3
    dist2 = torch.distributions.Normal(mean2, log_std2.exp())
    expected = torch.distributions.kl_divergence(dist, dist2).sum(-1)
    assert torch.allclose(gaussian_kl(mean, log_std, mean2, log_std2), expected, atol=1e-5)


def test_numpy_actor_matches_policy():
    torch.manual_seed(0)
    pol = GaussianPolicy(4, 2, (8, 8), log_std_init=-0.3)
    pol.norm.update(np.random.default_rng(0).normal(2.0, 3.0, (100, 4)))
    obs = np.random.default_rng(1).normal(size=(7, 4)).astype(np.float32)
    actor = NumpyActor(pol)
    with torch.no_grad():
        mean, _ = pol(torch.as_tensor(obs))
    assert np.allclose(actor.mean_action(obs), mean.numpy(), atol=1e-5)
    act, logp = actor.act(obs, np.random.default_rng(0))
    expected = pol.log_prob(torch.as_tensor(obs), torch.as_tensor(act)).detach().numpy()
    assert np.allclose(logp, expected, atol=1e-4)


def bandit_rollout(pol, rng, n=2000):
    """A one-step task: reward = -(a - 0.5)^2 for a 1-D action, observation always 0."""
    obs = np.zeros((n, 1, 1), np.float32)
    act, logp = NumpyActor(pol).act(obs[:, 0], rng)
    rew = -((act[:, 0] - 0.5) ** 2)
    ones = np.ones((n, 1), bool)
    return Rollout(
        obs=obs,
        actions=act[:, None],
        log_probs=logp[:, None],
        next_obs=obs.copy(),
        env_rewards=rew[:, None].astype(np.float32),
        terminated=ones,
        truncated=~ones,
        rewards=rew[:, None].astype(np.float32),
    )


@pytest.mark.parametrize("learner", ["trpo", "ppo"])
def test_learners_improve_a_bandit(learner):
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    pol = GaussianPolicy(1, 1, (16,), obs_norm=False)
    val = ValueNet(1, (16,))
    algo = TRPO(pol, val, TRPOConfig(max_kl=0.05)) if learner == "trpo" else PPO(pol, val, PPOConfig(epochs=5))
    start = float(bandit_rollout(pol, rng).env_rewards.mean())
    for _ in range(15):
        metrics = algo.update(bandit_rollout(pol, rng))
        if learner == "trpo":
            assert metrics["policy/kl"] <= 1.5 * 0.05 + 1e-6  # the trust region holds
    end = float(bandit_rollout(pol, rng).env_rewards.mean())
    assert end > start + 0.2, (start, end)
    assert math.isfinite(metrics["value/loss"])


def test_tanh_mean_policy_and_its_numpy_copy_agree():
    """--policy-mean tanh (the UID authors' tanh_mean=1): the mean is squashed into [-1, 1], and the
    NumPy copy that steps the environments computes the same mean."""
    import numpy as np
    import torch

    from uidil.nets import GaussianPolicy, NumpyActor

    torch.manual_seed(0)
    policy = GaussianPolicy(5, 3, (16,), tanh_mean=True)
    with torch.no_grad():
        policy.mu[-1].weight.mul_(1000.0)  # a large pre-activation, so the squash matters
    obs = np.random.default_rng(0).standard_normal((64, 5)).astype(np.float32) * 3
    with torch.no_grad():
        mean, _ = policy(torch.as_tensor(obs))
    assert float(mean.abs().max()) <= 1.0 and float(mean.abs().max()) > 0.9
    np.testing.assert_allclose(NumpyActor(policy).mean_action(obs), mean.numpy(), rtol=1e-5, atol=1e-6)
    linear = GaussianPolicy(5, 3, (16,))
    linear.load_state_dict(policy.state_dict())
    with torch.no_grad():
        assert float(linear(torch.as_tensor(obs))[0].abs().max()) > 1.5


@pytest.mark.parametrize("learner", ["trpo", "ppo"])
def test_entropy_bonus_keeps_the_policy_wider(learner):
    """--entropy-coef (the UID authors' TRPO adds 1e-4 H[pi]): on the bandit, which rewards a narrow
    policy, the std shrinks less with a bonus than without (same seeds, same batches)."""
    from uidil.nets import gaussian_entropy

    stds = {}
    bonus = 0.5 if learner == "trpo" else 5.0  # Adam moves log std by about lr a step: the bonus must win the sign
    for coef in (0.0, bonus):
        torch.manual_seed(0)
        rng = np.random.default_rng(0)
        pol = GaussianPolicy(1, 1, (16,), obs_norm=False)
        val = ValueNet(1, (16,))
        algo = (
            TRPO(pol, val, TRPOConfig(max_kl=0.05, entropy_coef=coef))
            if learner == "trpo"
            else PPO(pol, val, PPOConfig(epochs=5, entropy_coef=coef))
        )
        for _ in range(10):
            algo.update(bandit_rollout(pol, rng))
        stds[coef] = float(torch.exp(pol.log_std.detach()).mean())
    assert stds[bonus] > stds[0.0] + 0.05, stds
    mean, log_std = pol(torch.zeros(4, 1))
    assert torch.allclose(
        gaussian_entropy(mean, log_std), log_std.expand(4, 1).sum(-1) + 0.5 * math.log(2 * math.pi * math.e)
    )


def test_adam_is_the_per_tensor_update_bit_for_bit():
    """uidil's optimisers (nets.adam: the multi-tensor update) change no result: after many steps of value
    fitting on the training's network the parameters equal those of torch's default per-tensor Adam exactly."""
    from uidil.nets import adam
    from uidil.rl.common import fit_value

    final = []
    for make in (lambda p: adam(p, lr=3e-4), lambda p: torch.optim.Adam(p, lr=3e-4, foreach=False)):
        torch.manual_seed(0)
        value = ValueNet(17, (100, 100))
        start = torch.cat([p.detach().reshape(-1) for p in value.parameters()])
        opt = make(value.parameters())
        g = torch.Generator().manual_seed(1)
        obs, ret = torch.randn(1000, 17), 10 * torch.randn(1000)
        fit_value(value, opt, obs, ret, epochs=10, minibatch=64, generator=g)
        final.append(torch.cat([p.detach().reshape(-1) for p in value.parameters()]))
    assert opt.defaults["foreach"] is False and adam([torch.zeros(1, requires_grad=True)], 1e-3).defaults["foreach"]
    assert (final[0] - start).abs().max() > 1e-3  # the fit moved the parameters
    assert torch.equal(final[0], final[1])


def _trpo_problem(seed: int = 0, kl_std: str = "tied", overlap: bool = True):
    """A TRPO learner on a random 6-D task's batch with a reward: rewards set, bigger than the bandit."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    pol = GaussianPolicy(6, 3, (32, 32), obs_norm=False)
    val = ValueNet(6, (32, 32))
    T, N = 64, 8
    obs = rng.standard_normal((T, N, 6)).astype(np.float32)
    act, logp = NumpyActor(pol).act(obs.reshape(T * N, 6), rng)
    rew = (-((act - obs.reshape(T * N, 6)[:, :3]) ** 2).sum(1)).reshape(T, N).astype(np.float32)
    batch = Rollout(
        obs=obs,
        actions=act.reshape(T, N, 3),
        log_probs=logp.reshape(T, N),
        next_obs=np.roll(obs, -1, axis=0),
        env_rewards=rew,
        terminated=np.zeros((T, N), bool),
        truncated=np.zeros((T, N), bool),
        rewards=rew,
    )
    return TRPO(pol, val, TRPOConfig(max_kl=0.05, kl_std=kl_std, overlap_value_fit=overlap), seed=seed), batch


def _params(algo) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1) for m in (algo.policy, algo.value) for p in m.parameters()])


def test_value_fit_beside_the_policy_step_is_the_one_thread_update_bit_for_bit(monkeypatch):
    """With two torch threads TRPO fits the value function in a second thread beside the policy step: the
    parameters after three updates equal those of the two in sequence on one thread exactly, the fit did run in
    that thread, and torch's thread count is back to two."""
    import threading

    import uidil.rl.trpo as trpo_module

    fit_threads = []
    real_fit = trpo_module.fit_value

    def recording_fit(*args, **kwargs):
        fit_threads.append(threading.current_thread().name)
        return real_fit(*args, **kwargs)

    monkeypatch.setattr(trpo_module, "fit_value", recording_fit)
    before = torch.get_num_threads()
    results = {}
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            algo, batch = _trpo_problem()
            for _ in range(3):
                metrics = algo.update(batch)
            assert torch.get_num_threads() == threads
            results[threads] = (_params(algo), metrics)
    finally:
        torch.set_num_threads(before)
    assert fit_threads == ["MainThread"] * 3 + ["trpo-value-fit"] * 3
    assert torch.equal(results[1][0], results[2][0])
    assert results[1][1] == results[2][1]


def test_an_error_in_the_value_fit_thread_reaches_the_caller(monkeypatch):
    import uidil.rl.trpo as trpo_module

    def failing_fit(*args, **kwargs):
        raise FloatingPointError("value fit failed")

    monkeypatch.setattr(trpo_module, "fit_value", failing_fit)
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        algo, batch = _trpo_problem()
        with pytest.raises(FloatingPointError, match="value fit failed"):
            algo.update(batch)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize("kl_std", ["tied", "full"])
def test_trpo_kl_std_sets_what_the_trust_region_measures(kl_std):
    """--trpo-kl-std: the KL the line search accepts is, with "full", the KL from the old policy (mean and std,
    frozen before the step) to the new one; with "tied" (every earlier result), the old std is the live one, so
    the KL is that of the mean's step at the new std and the std's own change is left out."""
    from uidil.nets import gaussian_kl

    algo, batch = _trpo_problem(kl_std=kl_std)
    obs = torch.as_tensor(batch.flat("obs"))
    with torch.no_grad():
        mean_old, log_std_old = (x.clone() for x in algo.policy(obs))
    metrics = algo.update(batch)
    assert metrics["policy/step_accepted"] == 1.0
    with torch.no_grad():
        mean, log_std = algo.policy(obs)
        full = float(gaussian_kl(mean_old, log_std_old, mean, log_std).mean())
        mean_only = float(gaussian_kl(mean_old, log_std, mean, log_std).mean())
    assert not torch.equal(log_std, log_std_old)  # the std moved, so the two measures differ
    assert abs(full - mean_only) > 1e-4
    expected = full if kl_std == "full" else mean_only
    assert metrics["policy/kl"] == pytest.approx(expected, rel=1e-4, abs=1e-7)
    assert metrics["policy/kl"] <= 1.5 * 0.05 + 1e-6
