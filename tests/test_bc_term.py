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


def _toy_file(tmp_path):
    from uidil.data import Demonstrations, save
    from uidil.envs.toy import scripted_demos

    return save(
        Demonstrations.concatenate(
            [scripted_demos(6, 0.0, seed=1, name="expert"), scripted_demos(6, 1.0, seed=2, name="noisy")]
        ),
        tmp_path / "toy.h5",
    )


def _train(tmp_path, name: str, *extra: str):
    from typer.testing import CliRunner

    from uidil.cli import app
    from uidil.envs.toy import TASK_ID

    demos = tmp_path / "toy.h5"
    if not demos.exists():
        _toy_file(tmp_path)
    args = ["train", "--method", "gail", "--task", TASK_ID, "--demos", str(demos), "--preset", "fast",
            "--grad-penalty", "0", "--out", str(tmp_path / name), *extra]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    return tmp_path / name


def _rows(run):
    import json

    return [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]


def test_gail_with_the_term_logs_its_weight_and_resumes_exactly(tmp_path):
    whole = _train(tmp_path, "whole", "--bc-term", "1.0", "--bc-term-decay", "0.9", "--steps", "4000")
    weights = [r["bc_term/weight"] for r in _rows(whole) if "bc_term/weight" in r]
    ks = [np.log(w) / np.log(0.9) for w in weights]  # lambda_0 0.9^k at the row's iteration k
    assert weights and all(k == pytest.approx(round(k), abs=1e-6) for k in ks), ks
    assert all(b < a for a, b in zip(weights, weights[1:], strict=False))  # decaying
    half = _train(tmp_path, "half", "--bc-term", "1.0", "--bc-term-decay", "0.9", "--steps", "2000")
    _train(tmp_path, "half", "--resume", "--steps", "4000")
    drop = ("time", "train/steps_per_second")
    strip = lambda rows: [{k: v for k, v in r.items() if k not in drop} for r in rows]  # noqa: E731
    assert strip(_rows(half)) == strip(_rows(whole))  # the term's minibatch draws resume with the run
    plain = _train(tmp_path, "plain", "--steps", "4000")
    assert strip(_rows(plain)) != strip(_rows(whole)) and not any("bc_term/weight" in r for r in _rows(plain))


def test_the_term_on_a_method_without_demonstrations_is_refused(tmp_path):
    from typer.testing import CliRunner

    from uidil.cli import app
    from uidil.envs.toy import TASK_ID

    out = tmp_path / "rl"
    res = CliRunner().invoke(
        app, ["train", "--method", "rl", "--task", TASK_ID, "--preset", "fast", "--bc-term", "0.5", "--out", str(out)]
    )
    assert res.exit_code == 2 and "--bc-term 0.5 keeps a cloning term" in " ".join(res.output.split()), res.output
    assert not out.exists()
