"""BC and BCND (uidil.algorithms.bc): the loss and weights by hand, and two small learning tests."""

import math

import numpy as np
import pytest
import torch

from uidil.algorithms.bc import EnsemblePolicy, bc_loss, bcnd_weights, fit_bc, fit_bcnd
from uidil.data import Demonstrations
from uidil.envs.toy import TASK_ID, scripted_demos
from uidil.envs.vector import SerialVecEnv, run_episodes
from uidil.errors import UidError
from uidil.nets import GaussianPolicy, NumpyActor

HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)


def const_policy(mean, std, obs_dim: int = 1) -> GaussianPolicy:
    """A policy whose action distribution is N(mean, std^2) whatever the observation."""
    mean = np.atleast_1d(np.asarray(mean, np.float32))
    pol = GaussianPolicy(obs_dim, len(mean), hidden=(), obs_norm=False)
    with torch.no_grad():
        pol.mu[0].weight.zero_()
        pol.mu[0].bias.copy_(torch.as_tensor(mean))
        pol.log_std.copy_(torch.log(torch.as_tensor(np.atleast_1d(std), dtype=torch.float32)))
    return pol


def nll_of(*args, **kwargs) -> float:
    with torch.no_grad():
        return float(bc_loss(*args, **kwargs))


def normal_pdf(x, mu, sigma):
    return math.exp(-0.5 * ((x - mu) / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))


# ----------------------------------------------------------------------------- bc_loss


def test_bc_loss_is_the_gaussian_negative_log_likelihood():
    pol = const_policy(0.3, 0.5)
    obs = torch.tensor([[1.0], [-2.0], [7.0]])
    act = torch.tensor([[0.5], [-1.0], [2.0]])
    # by hand: nll = 0.5 ((a - mu) / sigma)^2 + log sigma + 0.5 log 2 pi
    nll = [0.5 * ((a - 0.3) / 0.5) ** 2 + math.log(0.5) + HALF_LOG_2PI for a in (0.5, -1.0, 2.0)]
    # = [0.08, 3.38, 5.78] + (-0.6931 + 0.9189)
    assert nll == pytest.approx([0.3058, 3.6058, 6.0058], abs=1e-4)
    assert nll_of(pol, obs, act) == pytest.approx(sum(nll) / 3, rel=1e-5)


def test_bc_loss_sums_over_action_dimensions():
    pol = const_policy([0.0, 1.0], [1.0, 2.0])
    act = torch.tensor([[1.0, 1.0]])
    nll = (0.5 * 1.0 + 0.0 + HALF_LOG_2PI) + (0.0 + math.log(2.0) + HALF_LOG_2PI)
    assert nll_of(pol, torch.zeros(1, 1), act) == pytest.approx(nll, rel=1e-6)


def test_weights_one_zero_give_the_first_sample_alone():
    pol = const_policy(0.3, 0.5)
    obs, act = torch.zeros(2, 1), torch.tensor([[0.5], [-1.0]])
    first = nll_of(pol, obs[:1], act[:1])
    assert nll_of(pol, obs, act, torch.tensor([1.0, 0.0])) == pytest.approx(first, rel=1e-6)
    # the scale of the weights does not matter for the weighted mean ...
    assert nll_of(pol, obs, act, torch.tensor([5.0, 0.0])) == pytest.approx(first, rel=1e-6)
    # ... while normalize=False is the plain mean of w * nll
    assert nll_of(pol, obs, act, torch.tensor([1.0, 0.0]), normalize=False) == pytest.approx(first / 2)
    # equal weights are plain BC
    assert nll_of(pol, obs, act, torch.tensor([3.0, 3.0])) == pytest.approx(nll_of(pol, obs, act))


# ----------------------------------------------------------------------------- bcnd_weights


def test_bcnd_weights_by_hand():
    pols = [const_policy(0.0, 1.0), const_policy(1.0, 0.5)]
    obs = np.zeros((2, 1), np.float32)
    act = np.array([[0.0], [2.0]], np.float32)
    # R(s, a) = mean over the two policies of pi_k(a|s), the likelihood
    r0 = 0.5 * (normal_pdf(0.0, 0.0, 1.0) + normal_pdf(0.0, 1.0, 0.5))  # 0.5 (0.39894 + 0.10798)
    r1 = 0.5 * (normal_pdf(2.0, 0.0, 1.0) + normal_pdf(2.0, 1.0, 0.5))  # 0.5 (0.05399 + 0.10798)
    assert (r0, r1) == pytest.approx((0.25346, 0.08099), abs=1e-5)
    w = bcnd_weights(pols, obs, act)
    # normalised to mean 1 over the samples
    assert w == pytest.approx([r0 / ((r0 + r1) / 2), r1 / ((r0 + r1) / 2)], rel=1e-5)
    assert w.mean() == pytest.approx(1.0)
    # a single sample: its weight is 1 whatever its likelihood
    assert bcnd_weights(pols, obs[1:], act[1:]) == pytest.approx([1.0])


def test_bcnd_weights_survive_likelihoods_below_the_float_range():
    # log pi = -800 - c and -840.5 - c: exp() of either is 0 in float64, the ratio is not
    pols = [const_policy(0.0, 1.0)]
    w = bcnd_weights(pols, np.zeros((2, 1), np.float32), np.array([[40.0], [41.0]], np.float32))
    assert np.isfinite(w).all()
    assert w == pytest.approx([2 / (1 + math.exp(-40.5)), 2 * math.exp(-40.5) / (1 + math.exp(-40.5))], rel=1e-4)


def test_ensemble_policy_averages_means_and_mixes_densities():
    pols = [const_policy([0.0, 1.0], [1.0, 1.0], obs_dim=2), const_policy([2.0, -1.0], [0.5, 0.5], obs_dim=2)]
    ens = EnsemblePolicy(pols)
    obs = np.random.default_rng(0).standard_normal((4, 2)).astype(np.float32)
    assert ens.mean_action(obs) == pytest.approx(np.tile([1.0, 0.0], (4, 1)), abs=1e-6)
    act = torch.tensor([[0.5, 0.5]])
    o = torch.zeros(1, 2)
    expected = math.log(0.5 * sum(math.exp(p.log_prob(o, act).item()) for p in pols))
    assert ens.log_prob(o, act).item() == pytest.approx(expected, rel=1e-5)


# ----------------------------------------------------------------------------- fit_bc


def test_fit_bc_fits_the_normaliser_and_calls_back():
    rng = np.random.default_rng(0)
    obs = (rng.standard_normal((300, 2)) * [3.0, 0.1] + [5.0, -1.0]).astype(np.float32)
    act = rng.standard_normal((300, 2)).astype(np.float32)
    pol = GaussianPolicy(2, 2, (8,))
    calls = []
    out = fit_bc(pol, obs, act, steps=20, batch_size=64, eval_every=5, callback=lambda s, m: calls.append((s, m)))
    assert pol.norm.mean.numpy() == pytest.approx(obs.mean(0), abs=1e-4)
    assert np.sqrt(pol.norm.var.numpy()) == pytest.approx(obs.std(0), rel=1e-3)
    assert [s for s, _ in calls] == [5, 10, 15, 20]
    assert all(np.isfinite(m["bc/loss"]) for _, m in calls)
    assert out["bc/loss"] == calls[-1][1]["bc/loss"] and out["bc/steps"] == 20
    with pytest.raises(UidError, match="weights must have shape"):
        fit_bc(pol, obs, act, steps=1, weights=np.ones(3))
    with pytest.raises(UidError, match="all zero"):
        fit_bc(pol, obs, act, steps=1, weights=np.zeros(300))


def test_obs_noise_fits_the_action_also_near_the_states_and_leaves_minibatches_alone():
    """--bc-obs-noise: noise of k column stds on the observations of a = 2 s dilutes a linear clone's slope to
    2 / (1 + k^2) (the regression of a on the noisy s); 0 is the plain fit, bit for bit; a negative value is refused."""
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((2000, 1)).astype(np.float32) * 3.0
    act = 2.0 * obs
    slopes = {}
    for noise in (0.0, 1.0):
        torch.manual_seed(0)
        pol = GaussianPolicy(1, 1, hidden=(), obs_norm=False)
        fit_bc(pol, obs, act, steps=3000, batch_size=256, lr=1e-2, obs_noise=noise)
        slopes[noise] = float(pol.mu[0].weight.detach())
        if noise == 0.0:
            torch.manual_seed(0)
            plain = GaussianPolicy(1, 1, hidden=(), obs_norm=False)
            fit_bc(plain, obs, act, steps=3000, batch_size=256, lr=1e-2)
            assert all(torch.equal(a, b) for a, b in zip(pol.parameters(), plain.parameters(), strict=True))
    assert slopes[0.0] == pytest.approx(2.0, abs=0.05)
    assert slopes[1.0] == pytest.approx(1.0, abs=0.15)
    with pytest.raises(UidError, match="obs_noise must be >= 0"):
        fit_bc(GaussianPolicy(1, 1, hidden=()), obs, act, steps=1, obs_noise=-0.1)


def test_bc_learns_point_goal_from_expert_demos():
    demos = scripted_demos(20, noise=0.0, seed=0).without_labels()
    torch.manual_seed(0)
    pol = GaussianPolicy(demos.obs_dim, demos.act_dim, (32, 32))
    venv = SerialVecEnv(TASK_ID, 10, seed=0)
    untrained = run_episodes(venv, NumpyActor(pol), seed=123)[0].mean()
    fit_bc(pol, demos.observations, demos.actions, steps=500)
    returns, lengths = run_episodes(venv, NumpyActor(pol), seed=123)
    assert untrained < -30  # about -40 to -45
    assert (lengths == 50).all()
    assert returns.mean() > -15  # the expert scores about -2.5


# ----------------------------------------------------------------------------- fit_bcnd


def test_bcnd_weights_expert_pairs_above_noisy_ones():
    expert = scripted_demos(10, noise=0.0, seed=1, name="expert")
    noisy = scripted_demos(30, noise=1.0, seed=2, name="noisy")
    mix = Demonstrations.concatenate([expert, noisy])
    is_expert = mix.source == mix.source_names.index("expert")  # hidden label: for the assertions only
    train = mix.without_labels()
    ratios = []

    def record(m, members, metrics):
        w = bcnd_weights(members, train.observations, train.actions)
        ratios.append(w[is_expert].mean() / w[~is_expert].mean())

    members, info = fit_bcnd(
        lambda: GaussianPolicy(2, 2, (32, 32)),
        train.observations,
        train.actions,
        ensemble=3,
        iterations=3,
        steps_per_iteration=300,
        seed=0,
        callback=record,
    )
    w = info["weights"]
    assert len(members) == 3 and w.shape == (train.n,) and w.mean() == pytest.approx(1.0)
    assert [h["round"] for h in info["history"]] == [1.0, 2.0, 3.0]
    assert info["history"][0]["bcnd/weight_ess"] == 1.0 > info["history"][-1]["bcnd/weight_ess"]
    # the final ensemble finds the expert's pairs much more plausible than the noisy ones
    # (mean weight about 2.8x with these settings, seeds 0-3)
    assert w[is_expert].mean() > 2.0 * w[~is_expert].mean()
    # and the rounds sharpen the contrast beyond what plain BC (round 1) gives (about 2.3x)
    assert ratios[-1] > ratios[0]
    # the ensemble's mean action solves the task (BC on this mixture does too: the noise is zero-mean)
    returns, _ = run_episodes(SerialVecEnv(TASK_ID, 10, seed=0), EnsemblePolicy(members), seed=123)
    assert returns.mean() > -15


def test_evaluation_in_rounds_gives_each_episode_its_seed(monkeypatch):
    """A task whose copies are heavy (robosuite) is evaluated a few copies at a time, never one per episode at once
    (200 robosuite copies took 21 GB); every episode keeps its seed, so the returns are those of one big round (to
    float rounding: the policy's matrix products may round differently for another number of rows)."""
    from uidil.envs import registry
    from uidil.envs.vector import run_episodes_in_rounds

    torch.manual_seed(0)
    actor = NumpyActor(GaussianPolicy(2, 2, (8,)))
    venv = SerialVecEnv(TASK_ID, 7, seed=0)
    one = run_episodes(venv, actor, seed=50)
    venv.close()
    venv.close()  # a second close does nothing (an offline run closes its evaluation copies before the final rounds)
    assert venv.envs == []
    built: list[int] = []
    real = SerialVecEnv.__init__

    def counting(self, task, n, *a, **k):
        built.append(n)
        real(self, task, n, *a, **k)

    monkeypatch.setattr(SerialVecEnv, "__init__", counting)
    assert registry.copies_at_once(TASK_ID, 7) == 7 and registry.copies_at_once("robosuite/NutAssemblyRound", 200) == 10
    light = run_episodes_in_rounds(TASK_ID, 7, None, actor, 50)
    monkeypatch.setitem(registry.HEAVY_COPIES, TASK_ID, 3)
    heavy = run_episodes_in_rounds(TASK_ID, 7, None, actor, 50)
    assert built == [7, 3, 3, 1]
    assert np.array_equal(light[0], one[0]) and np.array_equal(light[1], one[1])  # light tasks: one round, as before
    assert np.allclose(heavy[0], one[0], rtol=1e-7, atol=1e-6) and np.array_equal(heavy[1], one[1])
    assert not np.allclose(run_episodes_in_rounds(TASK_ID, 7, None, actor, 51)[0], one[0])  # the seeds matter


# ----------------------------------------------------------------------------- COBC


def test_cobc_schedule_and_small_loss_rows_by_hand():
    from uidil.algorithms.bc import cobc_remember_rate, small_loss_rows

    # 40 steps per epoch, forget rate 0.4 reached linearly over 10 epochs: epoch e keeps 1 - 0.04 e
    assert cobc_remember_rate(0, 40, 0.4) == 1.0
    assert cobc_remember_rate(39, 40, 0.4) == 1.0
    assert cobc_remember_rate(40, 40, 0.4) == pytest.approx(0.96)
    assert cobc_remember_rate(200, 40, 0.4) == pytest.approx(0.8)
    assert cobc_remember_rate(400, 40, 0.4) == pytest.approx(0.6)
    assert cobc_remember_rate(10_000, 40, 0.4) == pytest.approx(0.6)
    errors = torch.tensor([0.5, 0.1, 0.9, 0.3, 0.2])
    assert small_loss_rows(errors, 0.6).tolist() == [1, 4, 3]
    assert small_loss_rows(errors, 0.0).tolist() == [1]  # never an empty step


def test_cobc_ignores_a_minority_of_contradicting_pairs_that_bc_averages_in():
    """70% of the pairs say a = s, 30% say a = -s: BC's least squares fits the average slope 0.4; the two
    co-teaching clones hand each other the pairs they fit best, so both end on the majority's slope 1."""
    from uidil.algorithms.bc import fit_cobc

    rng = np.random.default_rng(0)
    obs = rng.uniform(-1, 1, (2000, 1)).astype(np.float32)
    act = np.where((rng.random(2000) < 0.3)[:, None], -obs, obs).astype(np.float32)

    def slope(p):
        with torch.no_grad():
            m = p(torch.tensor([[0.0], [1.0]]))[0]
        return float(m[1] - m[0])

    torch.manual_seed(0)
    f, g, b = (GaussianPolicy(1, 1, hidden=(), obs_norm=False) for _ in range(3))
    info = fit_cobc((f, g), obs, act, steps=2000, seed=0)
    fit_bc(b, obs, act, steps=2000, seed=0)
    assert slope(f) == pytest.approx(1.0, abs=0.05) and slope(g) == pytest.approx(1.0, abs=0.05)
    assert slope(b) == pytest.approx(0.4, abs=0.05)
    assert info["cobc/remember"] == pytest.approx(0.6)
    with pytest.raises(UidError, match="forget rate"):
        fit_cobc((f, g), obs, act, steps=1, forget_rate=1.0)


def test_cobc_early_stopping_keeps_the_best_held_out_clones():
    from uidil.algorithms.bc import fit_cobc

    rng = np.random.default_rng(1)
    obs = rng.uniform(-1, 1, (600, 1)).astype(np.float32)
    act = obs.copy()
    torch.manual_seed(0)
    f, g = (GaussianPolicy(1, 1, hidden=(), obs_norm=False) for _ in range(2))
    seen = []
    info = fit_cobc(
        (f, g),
        obs,
        act,
        steps=300,
        seed=0,
        validation=(obs[:100], act[:100] + 5.0),
        callback=lambda s, m: seen.append(s),
        eval_every=100,
    )
    # every step moves the clones away from a held-out set shifted by 5: the best is the first measurement
    assert info["bc/selected_step"] == 6.0 and seen == [100, 200]
