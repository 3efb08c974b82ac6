"""Scores without labels (uidil.algorithms.scoring), the methods that use them, and `uid demos score`."""

import json

import numpy as np
import pytest
from tests.test_train import uid

from uidil.algorithms.scoring import (
    Scores,
    bc_disagreement,
    bc_likelihood,
    episode_folds,
    episode_weights,
    loo_consistency,
    score,
    spearman,
    top_episodes,
)
from uidil.data import Demonstrations, save
from uidil.errors import UidError


def toy_set(noise=(0.0, 0.3, 0.6, 0.9), episodes_per_source=2, length=100, seed=0) -> Demonstrations:
    """Four demonstrators of one task a = tanh(W s): the first exact, the others with Gaussian action
    noise of growing std; episode returns = minus the squared action error (the known answer)."""
    rng = np.random.default_rng(seed)
    w = rng.normal(size=(3, 2))
    obs, act, src, rew = [], [], [], []
    for k, xi in enumerate(noise):
        for _ in range(episodes_per_source):
            s = rng.uniform(-1, 1, size=(length, 3))
            good = np.tanh(s @ w)
            a = good + xi * rng.normal(size=good.shape)
            obs.append(s), act.append(a), src.append(np.full(length, k)), rew.append(-((a - good) ** 2).sum(1))
    n_ep = len(noise) * episodes_per_source
    return Demonstrations.from_arrays(
        np.concatenate(obs),
        np.concatenate(act),
        task=None,
        episode_ends=[length * (i + 1) - 1 for i in range(n_ep)],
        sources=[f"xi{x}" for x in noise for _ in range(episodes_per_source * length)],
        rewards=np.concatenate(rew),
    )


@pytest.fixture(scope="module")
def toy() -> Demonstrations:
    return toy_set()


def _by_source(demos, scores):
    return [float(scores.transition[demos.source == i].mean()) for i in range(len(demos.source_names))]


@pytest.mark.parametrize("scorer", [bc_likelihood, loo_consistency])
def test_scorers_rank_the_demonstrators_of_a_toy_set_whose_answer_is_known(toy, scorer):
    """Actions with more noise around the same good action are less likely under a clone of the whole
    set (and under a clone of the other episodes): every source's mean score falls with its noise."""
    s = scorer(toy, steps=600, hidden=(32, 32))
    per_source = _by_source(toy, s)
    assert per_source == sorted(per_source, reverse=True), per_source
    assert spearman(s, toy) > 0.9
    # the two best-scoring episodes are the exact demonstrator's
    assert set(np.argsort(-s.episode)[:2]) == {0, 1}


def test_disagreement_is_lowest_where_the_actions_agree():
    """A clean demonstrator in a region of its own against a noisy one in another: the bootstrap
    clones agree on the clean region and disagree on the noisy one."""
    rng = np.random.default_rng(1)
    s_clean = rng.uniform(-1, 0, size=(200, 2))
    s_noisy = rng.uniform(0, 1, size=(200, 2))
    obs = np.concatenate([s_clean, s_noisy])
    act = np.concatenate([np.sin(3 * s_clean), np.sin(3 * s_noisy) + rng.normal(scale=0.8, size=(200, 2))])
    demos = Demonstrations.from_arrays(obs, act, task=None, episode_ends=[199, 399])
    s = bc_disagreement(demos, -np.inf, np.inf, steps=400, hidden=(32, 32), members=4)
    assert s.episode[0] > s.episode[1]
    assert np.all(s.transition <= 0)


def test_scores_are_deterministic_and_never_read_labels(toy):
    a = bc_likelihood(toy, steps=100, hidden=(16, 16), seed=3)
    b = score(toy, "bc-likelihood", steps=100, hidden=(16, 16), seed=3)  # score() drops the labels first
    np.testing.assert_array_equal(a.transition, b.transition)
    c = bc_likelihood(toy, steps=100, hidden=(16, 16), seed=4)
    assert not np.array_equal(a.transition, c.transition)


def test_score_refuses_bad_requests(toy):
    with pytest.raises(UidError, match="bc-likelihood"):
        score(toy, "bc-likelihod")
    with pytest.raises(UidError, match="--run"):
        score(toy, "discriminator")
    with pytest.raises(UidError, match="finite"):
        Scores(np.array([1.0, np.nan]), np.array([0.0]), "x")
    with pytest.raises(UidError, match="per episode"):
        Scores(np.zeros(2), np.zeros(3), "x")


def test_episode_folds_keep_episodes_whole():
    demos = toy_set(episodes_per_source=1, length=10)  # 4 episodes of 10 rows
    fold = episode_folds(demos, 2)
    assert fold.tolist() == [0] * 20 + [1] * 20
    assert len(np.unique(episode_folds(demos, 10))) == 4  # at most one fold per episode
    one = Demonstrations.from_arrays(np.zeros((5, 1)), np.zeros((5, 1)), task=None, episode_ends=[4])
    with pytest.raises(UidError, match="two episodes"):
        episode_folds(one, 5)


def test_top_episodes_keeps_the_best_whole_episodes_in_order():
    # episodes of 10, 30, 20, 40 rows with scores 1, 4, 3, 2
    ends = np.cumsum([10, 30, 20, 40]) - 1
    demos = Demonstrations.from_arrays(np.zeros((100, 1)), np.zeros((100, 1)), task=None, episode_ends=ends)
    s = Scores(np.zeros(100), np.array([1.0, 4.0, 3.0, 2.0]), "x")
    assert top_episodes(demos, s, 0.3).tolist() == list(range(10, 40))  # episode 1 alone: 30%
    assert top_episodes(demos, s, 0.31).tolist() == list(range(10, 60))  # then episode 2
    assert top_episodes(demos, s, 0.01).tolist() == list(range(10, 40))  # at least one episode
    assert top_episodes(demos, s, 1.0).tolist() == list(range(100))
    with pytest.raises(UidError, match="share"):
        top_episodes(demos, s, 0.0)


def test_episode_weights_by_hand():
    demos = Demonstrations.from_arrays(np.zeros((4, 1)), np.zeros((4, 1)), task=None, episode_ends=[1, 3])
    s = Scores(np.zeros(4), np.array([0.0, 2.0]), "x")
    # row scores [0, 0, 2, 2]: std 1, so w = exp((s - 2) / T) = [e^-2/T, e^-2/T, 1, 1], rescaled to mean 1
    w = episode_weights(demos, s, 1.0)
    raw = np.array([np.exp(-2), np.exp(-2), 1, 1])
    np.testing.assert_allclose(w, raw / raw.mean())
    np.testing.assert_allclose(episode_weights(demos, s, 1e6), 1.0, atol=1e-5)  # T -> infinity: all alike
    assert episode_weights(demos, s, 1e-3)[:2].max() < 1e-100  # T -> 0: the best only
    with pytest.raises(UidError, match="temperature"):
        episode_weights(demos, s, 0.0)


def test_uid_demos_score_writes_the_column_and_prints_the_correlation(tmp_path):
    from uidil.data.formats import load, load_scores

    path = tmp_path / "toy.h5"
    save(toy_set(), path)
    res = uid("demos", "score", path, "--out", tmp_path / "scored.h5", "--steps", "300")
    assert res.exit_code == 0, res.output
    assert "Spearman" in res.output and "xi0.0" in res.output
    assert "sources' mean scores with their returns (over the whole file): 1.000" in res.output
    got = load_scores(tmp_path / "scored.h5")["bc-likelihood"]
    assert got["transition"].shape == (800,) and got["episode"].shape == (8,)
    assert got["info"]["spearman_with_returns"] > 0.9
    assert load(tmp_path / "scored.h5").n == 800  # still a demonstration file learners can read
    again = uid("demos", "score", path, "--out", tmp_path / "scored.h5")
    assert again.exit_code == 2 and "--overwrite" in again.output
    typo = uid("demos", "score", path, "--out", tmp_path / "x.h5", "--by", "bc-likelyhood")
    assert typo.exit_code == 2 and "bc-likelihood" in typo.output and not (tmp_path / "x.h5").exists()


def test_discriminator_scores_from_a_run(d2_demos, tmp_path):
    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig
    from uidil.data import load

    train_run(
        TrainConfig.from_preset("fast", method="gail", demos=str(d2_demos), out=str(tmp_path / "g")), progress=False
    )
    demos = load(d2_demos)
    s = score(demos, "discriminator", run=tmp_path / "g")
    assert s.transition.shape == (demos.n,) and s.episode.shape == (len(demos.episode_bounds()),)
    bc = train_run(
        TrainConfig.from_preset("fast", method="bc", demos=str(d2_demos), out=str(tmp_path / "b")), progress=False
    )
    assert bc["steps"] > 0
    with pytest.raises(UidError, match="no discriminator"):
        score(demos, "discriminator", run=tmp_path / "b")


@pytest.mark.parametrize("method", ["bc-filter", "bc-weight", "gail-filter", "gail-weight"])
def test_score_using_methods_train_under_the_fast_preset(d2_demos, tmp_path, method):
    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig

    out = tmp_path / method
    summary = train_run(
        TrainConfig.from_preset("fast", method=method, demos=str(d2_demos), out=str(out)), progress=False
    )
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    key = "score/kept_share" if method.endswith("filter") else "score/weight_ess"
    assert all(0 < r[key] <= 1 for r in rows if key in r) and any(key in r for r in rows)
    assert summary["settings"]["scorer"] == "bc-likelihood"
    if method.startswith("bc"):
        assert summary["settings"]["bc_holdout"] == 0.2  # the method's own default, recorded


def test_gail_filter_weights_only_the_kept_episodes(d2_demos):
    import torch

    from uidil.algorithms.methods import score_weights
    from uidil.config import TrainConfig
    from uidil.data import build_training_set, load

    demos = build_training_set(load(d2_demos), "authors").without_labels()
    cfg = TrainConfig.from_preset("fast", method="gail-filter", keep_share=0.25)
    w, m = score_weights(cfg, demos, torch.zeros(demos.n, 1))
    assert 0.24 <= m["score/kept_share"] <= 0.5
    assert float(w.mean()) == pytest.approx(1.0)
    assert set(np.unique(w.numpy() > 0)) == {True, False}


def test_bc_validation_stops_at_the_best_held_out_error():
    """Cloning 40 noisy pairs overfits; with held-out pairs the policy ends at its best held-out error,
    no worse than the policy trained to the end."""
    import torch

    from uidil.algorithms.bc import fit_bc
    from uidil.nets import GaussianPolicy

    rng = np.random.default_rng(0)
    s = rng.uniform(-1, 1, size=(80, 3)).astype(np.float32)
    a = (np.sin(2 * s[:, :2]) + 0.5 * rng.normal(size=(80, 2))).astype(np.float32)
    err = lambda p: float(((p(torch.from_numpy(s[40:]))[0].detach().numpy() - a[40:]) ** 2).sum(1).mean())  # noqa: E731
    torch.manual_seed(0)
    plain = GaussianPolicy(3, 2, (64, 64), 0.0, True, False)
    fit_bc(plain, s[:40], a[:40], steps=1500, seed=0)
    torch.manual_seed(0)
    early = GaussianPolicy(3, 2, (64, 64), 0.0, True, False)
    info = fit_bc(early, s[:40], a[:40], steps=1500, seed=0, validation=(s[40:], a[40:]))
    assert info["bc/selected_step"] < 1500
    assert err(early) == pytest.approx(info["bc/val_mse"], rel=1e-4)
    assert err(early) < err(plain)


def test_holdout_rows_are_whole_blocks():
    from uidil.algorithms.offline import holdout_rows

    held = holdout_rows(1000, 0.2, seed=0)
    assert held.sum() == 200 and held.reshape(20, 50).all(1).sum() == 4
    assert not holdout_rows(1000, 0.0, seed=0).any()
    assert not holdout_rows(40, 0.5, seed=0).any()  # one block: nothing to hold out
    with pytest.raises(UidError, match="bc-holdout"):
        holdout_rows(100, 1.0, seed=0)


def test_gail_filter_draws_its_discriminator_batches_from_the_kept_pairs_only(d2_demos):
    """A pair of weight 0 is never in a minibatch: the discriminator sees disc_batch kept pairs, as GAIL on
    the kept episodes would."""
    import torch

    from uidil.algorithms.adversarial import AdversarialImitation
    from uidil.algorithms.methods import get_method
    from uidil.config import TrainConfig
    from uidil.data import build_training_set, load

    demos = build_training_set(load(d2_demos), "authors").without_labels()
    cfg = TrainConfig.from_preset("fast", method="gail-filter", disc_updates=3, disc_batch=64)
    disc_input = lambda o, a: torch.as_tensor(np.concatenate([o, a], 1), dtype=torch.float32)  # noqa: E731
    adv = AdversarialImitation(cfg, get_method("gail-filter"), None, demos, disc_input, np.random.default_rng(0))
    kept = set(torch.nonzero(adv.weights > 0).squeeze(-1).tolist())
    assert 0 < len(kept) < demos.n
    seen = []
    objective = adv.objective
    adv.objective = lambda disc, x_demo, x_agent, w, extra: (
        seen.append(w),
        objective(disc, x_demo, x_agent, w, extra),
    )[1]
    adv.update_discriminator(disc_input(demos.observations[:32], demos.actions[:32]))
    assert len(seen) == 3 and all(bool((w > 0).all()) for w in seen)


def test_bc_ensemble_trains_distinct_clones_and_plays_their_mean(d2_demos, tmp_path):
    import torch

    from uidil.algorithms.run import train_run
    from uidil.api import load_policy
    from uidil.config import TrainConfig
    from uidil.nets import NumpyActor

    out = tmp_path / "e"
    train_run(
        TrainConfig.from_preset("fast", method="bc", bc_ensemble=3, demos=str(d2_demos), out=str(out)), progress=False
    )
    state = torch.load(out / "checkpoints" / "latest.pt", weights_only=False)
    assert len(state["ensemble"]) == 3
    first = [t for t in state["ensemble"][0].values()][0]
    assert not torch.equal(first, [t for t in state["ensemble"][1].values()][0])  # own seeds
    policy = load_policy(out)
    obs = np.random.default_rng(0).normal(size=(5, policy.obs_dim)).astype(np.float32)
    means = np.mean([NumpyActor(p).mean_action(obs) for p in policy.networks], axis=0)
    np.testing.assert_allclose(policy.predict(obs)[0], means, rtol=1e-5, atol=1e-6)


def test_the_progress_display_does_not_change_the_scores(d2_demos):
    from uidil.algorithms.scoring import reporting, score
    from uidil.data import load

    demos = load(d2_demos)
    plain = score(demos, "bc-likelihood", steps=250, seed=3)
    heard: list[int] = []
    with reporting(heard.append):
        shown = score(demos, "bc-likelihood", steps=250, seed=3)
    assert np.array_equal(plain.episode, shown.episode) and np.array_equal(plain.transition, shown.transition)
    assert heard == [100 * k for k in range(1, len(heard) + 1)] and len(heard) == 5 * 2  # 5 clones x 2 reports
