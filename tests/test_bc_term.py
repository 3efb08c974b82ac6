"""The BC term kept in an RL learner's policy objective (issue 38 item 4, DAPG's lambda_0 lambda_1^k): the
learners move the policy toward the demonstrations' actions by it, and without it (or at weight 0) they are
exactly as before."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uidil.errors import UidError
from uidil.nets import GaussianPolicy, ValueNet, gaussian_log_prob
from uidil.rl.bc_term import BCTerm, bc_objective, bc_weight
from uidil.rl.common import Rollout
from uidil.rl.ppo import PPO, PPOConfig
from uidil.rl.trpo import TRPO, TRPOConfig


def test_the_weight_decays_geometrically_and_the_objective_is_the_mean_log_likelihood():
    assert bc_weight(0, 0.1, 0.95) == pytest.approx(0.1)
    assert bc_weight(10, 0.1, 0.95) == pytest.approx(0.1 * 0.95**10)
    mean, log_std, act = torch.zeros(4, 2), torch.zeros(2), torch.ones(4, 2)
    assert float(bc_objective(mean, log_std, act, 2.0)) == pytest.approx(
        2 * float(gaussian_log_prob(mean, log_std, act).mean())
    )
    pol = GaussianPolicy(3, 2, (8,))
    with pytest.raises(UidError, match="decay in"):
        BCTerm(pol, np.zeros((5, 3)), np.zeros((5, 2)), 0.1, 0.0)
    with pytest.raises(UidError, match="demonstration pairs"):
        BCTerm(pol, np.zeros((0, 3)), np.zeros((0, 2)), 0.1, 0.9)
    assert BCTerm(pol, np.zeros((5, 3)), np.zeros((5, 2)), 0.0, 0.9)(0) is None  # weight 0: no term at all


def _batch(n: int, rng: np.random.Generator) -> Rollout:
    """A rollout of n steps of one environment whose advantages carry no signal (zero rewards)."""
    obs = rng.normal(size=(n, 1, 3)).astype(np.float32)
    return Rollout(
        obs=obs,
        actions=rng.normal(size=(n, 1, 2)).astype(np.float32),
        log_probs=np.zeros((n, 1), np.float32),
        next_obs=obs.copy(),
        env_rewards=np.zeros((n, 1), np.float32),
        terminated=np.zeros((n, 1), bool),
        truncated=np.zeros((n, 1), bool),
        rewards=np.zeros((n, 1), np.float32),
    )


@pytest.mark.parametrize("learner", ["trpo", "ppo"])
def test_the_term_pulls_the_policy_toward_the_demonstrations(learner):
    rng = np.random.default_rng(0)
    demo_obs = rng.normal(size=(256, 3)).astype(np.float32)
    demo_act = np.tanh(demo_obs[:, :2] * 2.0).astype(np.float32)  # a target the untrained policy does not fit

    def fit(weight: float) -> tuple[float, GaussianPolicy]:
        torch.manual_seed(0)
        pol, val = GaussianPolicy(3, 2, (16,)), ValueNet(3, (16,))
        algo = (
            TRPO(pol, val, TRPOConfig())
            if learner == "trpo"
            else PPO(pol, val, PPOConfig(epochs=10, minibatch=50, lr=1e-3))
        )
        term = BCTerm(pol, demo_obs, demo_act, weight, 0.99, batch=128, seed=0)
        batches = np.random.default_rng(1)
        for k in range(15):
            batch = _batch(200, batches)
            if learner == "ppo":  # PPO's ratio needs the rollout's own log-probabilities
                with torch.no_grad():
                    batch.log_probs[:] = pol.log_prob(
                        torch.as_tensor(batch.obs[:, 0]), torch.as_tensor(batch.actions[:, 0])
                    ).numpy()[:, None]
            algo.update(batch, term(k))
        with torch.no_grad():
            mean, log_std = pol(torch.as_tensor(demo_obs))
            return float(((mean - torch.as_tensor(demo_act)) ** 2).mean()), pol

    without, pol0 = fit(0.0)
    with_term, _ = fit(1.0)
    assert with_term < 0.5 * without, (with_term, without)


def test_without_the_term_trpo_is_bit_for_bit_as_before():
    rng = np.random.default_rng(3)
    batch = _batch(300, rng)
    out = []
    for aux in (None, "zero"):
        torch.manual_seed(0)
        pol, val = GaussianPolicy(3, 2, (16,)), ValueNet(3, (16,))
        algo = TRPO(pol, val, TRPOConfig())
        term = BCTerm(pol, np.zeros((4, 3)), np.zeros((4, 2)), 0.0, 0.9)(0) if aux else None  # weight 0: None
        algo.update(batch, term)
        out.append(torch.cat([p.detach().reshape(-1) for p in pol.parameters()]))
    assert torch.equal(out[0], out[1])
