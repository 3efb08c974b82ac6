"""2IWIL / IC-GAIL pieces: losses and the semi-conf risk against values worked out by hand, the
confidence labels, and the semi-supervised confidence classifier on a separable toy."""

import math

import numpy as np
import pytest
import torch

from uidil.algorithms.confidence import (
    confidence_weights,
    fit_confidence_classifier,
    importance_weights,
    label_confidence,
    semi_conf_risk,
)
from uidil.data import Demonstrations
from uidil.envs.toy import scripted_demos
from uidil.errors import UidError
from uidil.objectives import gail_loss
from uidil.objectives.icgail import icgail_loss, icgail_prior, icgail_reward, iwgail_loss


def sig(z: float) -> float:
    return 1 / (1 + math.exp(-z))


def ell(z: float) -> float:
    """logistic loss l(z) = log(1 + exp(-z))"""
    return math.log(1 + math.exp(-z))


DEMO = torch.tensor([0.0, 2.0])  # D = 0.5, 0.8808
AGENT = torch.tensor([-1.0, 1.0, 0.0])  # D = 0.2689, 0.7311, 0.5
# -E_theta[log(1 - D)] on AGENT
AGENT_NLL = -(math.log(1 - sig(-1.0)) + math.log(1 - sig(1.0)) + math.log(0.5)) / 3


# --- 2IWIL: importance-weighted GAIL ----------------------------------------------------------


def test_iwgail_loss_by_hand():
    w = torch.tensor([1.0, 2.0])
    nll = [-math.log(0.5), -math.log(sig(2.0))]  # -log D on DEMO
    loss, m = iwgail_loss(DEMO, AGENT, w)
    demo = (1.0 * nll[0] + 2.0 * nll[1]) / 3.0  # -sum(w log D) / sum(w)
    assert m["demo_term"] == pytest.approx(demo, rel=1e-6)
    assert m["agent_term"] == pytest.approx(AGENT_NLL, rel=1e-6)
    assert float(loss) == pytest.approx(demo + AGENT_NLL, rel=1e-6)
    loss_raw, m_raw = iwgail_loss(DEMO, AGENT, w, normalize=False)
    assert m_raw["demo_term"] == pytest.approx((1.0 * nll[0] + 2.0 * nll[1]) / 2.0, rel=1e-6)  # mean(w * -log D)
    # no weights: plain GAIL
    plain, _ = iwgail_loss(DEMO, AGENT)
    assert float(plain) == pytest.approx(float(gail_loss()(DEMO, AGENT)[0]), rel=1e-6)
    with pytest.raises(UidError):
        iwgail_loss(DEMO, AGENT, torch.tensor([-1.0, 1.0]))


def test_importance_weights_are_confidence_over_its_mean():
    w = importance_weights(np.array([0.2, 0.6, 1.0]))
    np.testing.assert_allclose(w, [0.2 / 0.6, 1.0, 1.0 / 0.6])  # mean confidence 0.6
    with pytest.raises(UidError):
        importance_weights(np.zeros(3))


# --- IC-GAIL ----------------------------------------------------------------------------------


def test_icgail_loss_by_hand():
    z_conf, r = torch.tensor([0.5, -1.0]), torch.tensor([0.8, 0.2])
    demo = -(math.log(0.5) + math.log(sig(2.0))) / 2  # -E_p[log D] on DEMO
    conf = ((1 - 0.8) * -math.log(1 - sig(0.5)) + (1 - 0.2) * -math.log(1 - sig(-1.0))) / 2  # -E_q[(1-r) log(1-D)]
    loss, m = icgail_loss(z_conf, r, DEMO, AGENT, prior=0.6)
    assert m["demo_term"] == pytest.approx(demo, rel=1e-6)
    assert m["agent_term"] == pytest.approx(0.6 * AGENT_NLL, rel=1e-6)
    assert m["conf_term"] == pytest.approx(conf, rel=1e-6)
    assert float(loss) == pytest.approx(demo + 0.6 * AGENT_NLL + conf, rel=1e-6)
    # the authors' renormalisation: prior 0.7 with mean confidence 0.5 scales the (1 - r) term by 0.3 / 0.5
    loss2, m2 = icgail_loss(z_conf, r, DEMO, AGENT, prior=0.7, conf_mean=0.5)
    assert m2["conf_term"] == pytest.approx(0.6 * conf, rel=1e-6)
    assert float(loss2) == pytest.approx(demo + 0.7 * AGENT_NLL + 0.6 * conf, rel=1e-6)
    with pytest.raises(UidError):
        icgail_loss(z_conf, r, DEMO, AGENT, prior=1.5)
    with pytest.raises(UidError):
        icgail_loss(z_conf, torch.tensor([1.2, 0.0]), DEMO, AGENT, prior=0.5)


def test_icgail_prior_and_reward():
    assert icgail_prior(np.array([0.8, 0.2])) == pytest.approx(0.5)
    assert icgail_prior(np.array([0.8, 0.2]), lower_bound=0.7) == pytest.approx(0.7)
    assert icgail_prior(np.array([1.0, 0.8]), lower_bound=0.7) == pytest.approx(0.9)
    # -log(1 - D)
    np.testing.assert_allclose(
        icgail_reward(torch.tensor([0.0, 2.0])).numpy(), [-math.log(0.5), -math.log(1 - sig(2.0))], rtol=1e-6
    )


# --- the semi-conf risk -----------------------------------------------------------------------


Z_L, R_L, Z_U, BETA = torch.tensor([0.0, 2.0]), torch.tensor([0.9, 0.3]), torch.tensor([-1.0, 1.0, 0.0]), 0.6


def test_semi_conf_risk_negative_side_by_hand():
    # E_c[r l(g)] + E_c[(1 - beta - r) l(-g)] + beta E_u[l(-g)]
    pos = (0.9 * ell(0.0) + 0.3 * ell(2.0)) / 2
    neg = ((1 - BETA - 0.9) * ell(-0.0) + (1 - BETA - 0.3) * ell(-2.0)) / 2 + BETA * (
        ell(1.0) + ell(-1.0) + ell(0.0)
    ) / 3
    assert neg > 0  # so the non-negative correction is inactive here
    for nonneg in (True, False):
        risk = semi_conf_risk(Z_L, R_L, Z_U, BETA, nonnegative=nonneg)
        assert float(risk) == pytest.approx(pos + neg, rel=1e-6)


def test_semi_conf_risk_positive_side_by_hand():
    # E_c[(r - beta) l(g)] + beta E_u[l(g)] + E_c[(1 - r) l(-g)]
    pos = ((0.9 - BETA) * ell(0.0) + (0.3 - BETA) * ell(2.0)) / 2 + BETA * (ell(-1.0) + ell(1.0) + ell(0.0)) / 3
    neg = ((1 - 0.9) * ell(-0.0) + (1 - 0.3) * ell(-2.0)) / 2
    risk = semi_conf_risk(Z_L, R_L, Z_U, BETA, unlabelled_side="positive")
    assert float(risk) == pytest.approx(pos + neg, rel=1e-6)


def test_semi_conf_risk_nonnegative_clamps_a_negative_class_risk():
    z_l, r, z_u = torch.tensor([3.0, 3.0]), torch.tensor([1.0, 1.0]), torch.tensor([-3.0, -3.0])
    pos = ell(3.0)  # E_c[r l(g)]
    neg = (1 - 0.5 - 1.0) * ell(-3.0) + 0.5 * ell(3.0)  # < 0 on this sample
    assert neg < 0
    assert float(semi_conf_risk(z_l, r, z_u, 0.5, nonnegative=False)) == pytest.approx(pos + neg, rel=1e-6)
    assert float(semi_conf_risk(z_l, r, z_u, 0.5)) == pytest.approx(pos, rel=1e-6)


@pytest.mark.parametrize("side", ["negative", "positive"])
def test_semi_conf_risk_is_the_confidence_risk_when_the_unlabelled_data_are_the_labelled_data(side):
    # With E_u over the same points as E_c, the beta terms cancel: E_c[r l(g) + (1 - r) l(-g)] for any beta.
    z, r = torch.tensor([0.3, -1.2, 2.0]), torch.tensor([0.1, 0.5, 1.0])
    full = sum(ri * ell(zi) + (1 - ri) * ell(-zi) for zi, ri in zip(z.tolist(), r.tolist())) / 3
    for beta in (0.0, 0.3, 0.8):
        risk = semi_conf_risk(z, r, z, beta, unlabelled_side=side, nonnegative=False)
        assert float(risk) == pytest.approx(full, rel=1e-5)
    # beta = 0 needs no unlabelled data at all
    assert float(semi_conf_risk(z, r, z.new_zeros(0), 0.0)) == pytest.approx(full, rel=1e-5)


def test_semi_conf_risk_rejects_bad_input():
    with pytest.raises(UidError):
        semi_conf_risk(Z_L, R_L, Z_U, 1.5)
    with pytest.raises(UidError):
        semi_conf_risk(Z_L, R_L, Z_U, BETA, unlabelled_side="left")
    with pytest.raises(UidError):
        semi_conf_risk(Z_L, R_L, Z_U.new_zeros(0), BETA)


# --- labels -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def three_sources() -> Demonstrations:
    return Demonstrations.concatenate(
        [
            scripted_demos(6, 0.0, seed=1, name="expert"),
            scripted_demos(6, 0.5, seed=2, name="mid"),
            scripted_demos(6, 1.5, seed=3, name="bad"),
        ]
    )


def test_label_confidence_fraction_values_and_determinism(three_sources):
    demos = three_sources
    assert demos.n == 900
    lab, conf, unl = label_confidence(demos, 0.2, seed=0)
    assert len(lab) == 180 and len(unl) == 720 and len(conf) == 180
    np.testing.assert_array_equal(np.sort(np.concatenate([lab, unl])), np.arange(900))
    # by hand: per-source mean episode return, min-max normalised over sources
    returns, ep_src = demos.episode_returns(), demos.episode_sources()
    means = np.array([returns[ep_src == s].mean() for s in range(3)])
    assert means.argmax() == 0 and means.argmin() == 2  # expert best, noisiest worst
    expected = (means - means.min()) / (means.max() - means.min())
    np.testing.assert_allclose(conf, expected[demos.source[lab]])
    assert set(np.round(conf, 12)) == {1.0, round(expected[1], 12), 0.0}
    assert 0 < expected[1] < 1
    # deterministic for a seed, different for another
    lab2, conf2, unl2 = label_confidence(demos, 0.2, seed=0)
    np.testing.assert_array_equal(lab, lab2)
    np.testing.assert_array_equal(conf, conf2)
    assert not np.array_equal(lab, label_confidence(demos, 0.2, seed=1)[0])


def test_label_confidence_refuses_unlabelled_or_bad_fraction(three_sources):
    with pytest.raises(UidError, match="labelled"):
        label_confidence(three_sources.without_labels())
    for bad in (0.0, 1.5, 0.0005):
        with pytest.raises(UidError):
            label_confidence(three_sources, bad)


def test_label_confidence_single_source_is_all_ones():
    demos = scripted_demos(2, 0.3, seed=0, name="only")
    lab, conf, _ = label_confidence(demos, 0.5)
    assert len(lab) == 50
    np.testing.assert_array_equal(conf, 1.0)


# --- the SC classifier ------------------------------------------------------------------------


def _inputs(demos: Demonstrations) -> np.ndarray:
    return np.concatenate([demos.observations, demos.actions], 1)


def test_confidence_classifier_separates_expert_from_noisy(one_thread):
    demos = Demonstrations.concatenate(
        [scripted_demos(10, 0.0, seed=1, name="expert"), scripted_demos(10, 1.0, seed=2, name="noisy")]
    )
    x = _inputs(demos)
    conf = confidence_weights(demos, x, fraction=0.2, seed=0, hidden=(64, 64), steps=600)
    lab, known, unl = label_confidence(demos, 0.2, seed=0)
    np.testing.assert_array_equal(conf[lab], known)  # the labelled 20% keep their label
    assert conf.min() >= 0 and conf.max() <= 1
    expert, noisy = unl[demos.source[unl] == 0], unl[demos.source[unl] == 1]
    gap = conf[expert].mean() - conf[noisy].mean()
    assert gap > 0.5, (conf[expert].mean(), conf[noisy].mean())


def test_confidence_classifier_is_deterministic_for_a_seed(one_thread):
    rng = np.random.default_rng(0)
    x_l, x_u = rng.normal(size=(40, 3)), rng.normal(size=(160, 3))
    r = (x_l[:, 0] > 0).astype(float)
    kw = dict(hidden=(16,), steps=30, seed=3)
    a = fit_confidence_classifier(x_l, r, x_u, **kw)(x_u)
    b = fit_confidence_classifier(x_l, r, x_u, **kw)(x_u)
    np.testing.assert_array_equal(a, b)
    c = fit_confidence_classifier(x_l, r, x_u, **{**kw, "seed": 4})(x_u)
    assert not np.array_equal(a, c)
    with pytest.raises(UidError):
        fit_confidence_classifier(x_l, r + 1.0, x_u)
