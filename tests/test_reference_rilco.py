"""uid-ref (UID with a reference negative class) and ril-co (RIL-Co): their losses against hand-computed
values, the pieces they add to the loop (discriminator heads, demonstration-aligned extra inputs, the
reference), and a fast-preset run of each."""

import json

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from uidil.algorithms.methods import RIL_CANDIDATES, ril_co_inputs
from uidil.config import TrainConfig
from uidil.errors import UidError
from uidil.nets import Discriminator
from uidil.objectives.losses import ExtraBatch, ExtraInputs, gradient_penalty, uid_loss
from uidil.objectives.rilco import SYMMETRIC_LOSSES, pseudo_negatives, ril_co_loss, ril_co_objective, ril_co_reward

Z = torch.linspace(-6, 6, 25)


@pytest.mark.parametrize("name", sorted(SYMMETRIC_LOSSES))
def test_every_ril_loss_is_symmetric_and_falls_with_the_logit(name):
    ell = SYMMETRIC_LOSSES[name]
    total = ell(Z) + ell(-Z)
    assert torch.allclose(total, total[0].expand_as(total), atol=1e-5), total  # l(z) + l(-z) = constant
    assert bool((ell(Z)[1:] < ell(Z)[:-1]).all())  # a positive pair costs less the higher its logit
    assert bool((ril_co_reward(name)(Z)[1:] > ril_co_reward(name)(Z)[:-1]).all())  # reward rises with the logit


def test_pseudo_negatives_are_the_other_halfs_lowest_below_zero():
    z_other = torch.tensor([-3.0, 2.0, -1.0, -5.0, -0.5, -4.0])
    other_half = torch.tensor([True, True, True, False, True, True])
    assert pseudo_negatives(z_other, other_half, 3).tolist() == [5, 0, 2]  # -4, -3, -1 (row 3 is not the other half's)
    assert pseudo_negatives(z_other, other_half, 10).tolist() == [5, 0, 2, 4]
    assert pseudo_negatives(torch.ones(4), torch.ones(4, dtype=torch.bool), 3).numel() == 0


def _by_hand(ell, demo, agent, extra, half, half_extra, prior):
    total = 0.0
    for k in (0, 1):
        other = 1 - k
        pos = ell(demo[half == k, k]).mean()
        neg = ell(-agent[:, k]).mean()
        rows = [i for i in range(len(extra)) if half_extra[i] == other and extra[i, other] < 0]
        rows = sorted(rows, key=lambda i: float(extra[i, other]))[: len(demo)]
        if len(rows) > 1:
            neg = (1 - prior) * neg + prior * ell(-extra[rows, k]).mean()
        total += float(pos + neg)
    return total


def _pseudo(extra, half_extra, n):
    chosen = [pseudo_negatives(extra[:, 1 - k].detach(), half_extra == 1 - k, n) for k in (0, 1)]
    return (extra[chosen[0], 0], extra[chosen[1], 1])


@pytest.mark.parametrize("name", ["apl", "sigmoid"])
def test_ril_co_loss_is_both_classifiers_risks_with_their_pseudo_negatives(name):
    g = torch.Generator().manual_seed(0)
    demo, agent, extra = torch.randn(6, 2, generator=g), torch.randn(5, 2, generator=g), torch.randn(30, 2, generator=g)
    half, half_extra = torch.tensor([0, 1, 0, 1, 1, 0]), torch.randint(0, 2, (30,), generator=g)
    pseudo = _pseudo(extra, half_extra, len(demo))
    loss, metrics = ril_co_loss(name, 0.5)(demo, agent, None, logits_pseudo=pseudo, half=half)
    assert float(loss) == pytest.approx(
        _by_hand(SYMMETRIC_LOSSES[name], demo, agent, extra, half, half_extra, 0.5), rel=1e-6
    )
    assert 0 < metrics["pseudo_share_1"] <= 1
    # lambda = 0: the pseudo-negatives drop out, each classifier's risk is the plain symmetric one
    plain, _ = ril_co_loss(name, 0.0)(demo, agent, None, logits_pseudo=pseudo, half=half)
    ell = SYMMETRIC_LOSSES[name]
    expected = sum(float(ell(demo[half == k, k]).mean() + ell(-agent[:, k]).mean()) for k in (0, 1))
    assert float(plain) == pytest.approx(expected, rel=1e-6)
    with pytest.raises(UidError, match="weights"):
        ril_co_loss()(demo, agent, torch.ones(6), logits_pseudo=pseudo, half=half)
    with pytest.raises(UidError, match="symmetric loss"):
        ril_co_loss("logistic")


def test_ril_co_objective_trains_each_head_on_the_pseudo_negatives_the_other_head_chose():
    """The objective scores the candidates without gradients and trains on the chosen rows only: its loss is
    the loss of the logits of one forward pass over everything, its gradient reaches no candidate left out."""
    torch.manual_seed(0)
    disc = Discriminator(3, 2, (8,), heads=2)
    g = torch.Generator().manual_seed(5)
    xd, xa, xc = torch.randn(6, 5, generator=g), torch.randn(7, 5, generator=g), torch.randn(40, 5, generator=g)
    half, half_extra = torch.tensor([0, 1, 0, 1, 1, 0]), torch.randint(0, 2, (40,), generator=g)
    batch = ExtraBatch(xc, {"half": half, "half_extra": half_extra})
    loss, metrics = ril_co_objective(ril_co_loss("apl", 0.5))(disc, xd, xa, None, batch)
    with torch.no_grad():
        every = disc.all_heads(torch.cat([xd, xa, xc]))
    ld, la, lc = every[:6], every[6:13], every[13:]
    expected = _by_hand(SYMMETRIC_LOSSES["apl"], ld, la, lc, half, half_extra, 0.5)
    assert float(loss.detach()) == pytest.approx(expected, rel=1e-5)
    assert {"acc_demo", "acc_agent", "pseudo_share_1", "pseudo_share_2"} <= set(metrics)
    with pytest.raises(UidError, match="candidates"):
        ril_co_objective(ril_co_loss())(disc, xd, xa, None, None)


def test_uid_ref_loss_puts_the_reference_in_the_negative_class():
    g = torch.Generator().manual_seed(1)
    demo, agent, ref = torch.randn(8, generator=g), torch.randn(6, generator=g), torch.randn(10, generator=g)
    alpha, r = 0.7, 0.4
    plain, _ = uid_loss(alpha, "none", "js")(demo, agent)
    same, _ = uid_loss(alpha, "none", "js", 0.0)(demo, agent, logits_extra=ref)
    assert float(same) == pytest.approx(float(plain))  # r = 0 is UID as printed, whatever the extra pairs
    loss, m = uid_loss(alpha, "none", "js", r)(demo, agent, logits_extra=ref)

    def neg(f):  # (1 - r) E_theta + r E_ref
        return (1 - r) * f(agent).mean() + r * f(ref).mean()

    # js: T = log D = -softplus(-z), f*(T) = -log(1 - D) = softplus(z)
    bracket = (-F.softplus(-demo)).mean() - alpha * neg(lambda z: -F.softplus(-z))
    expected = -bracket + alpha * neg(F.softplus)
    assert float(loss) == pytest.approx(float(expected), rel=1e-6)
    assert m["bracket"] == pytest.approx(float(bracket), rel=1e-6)
    with pytest.raises(UidError, match="logits_extra"):
        uid_loss(alpha, "none", "js", r)(demo, agent)
    with pytest.raises(UidError, match="ref-share"):
        uid_loss(alpha, "none", "js", 1.5)


def test_a_two_headed_discriminator_gives_every_head_and_penalises_each():
    torch.manual_seed(0)
    disc = Discriminator(3, 2, (8,), heads=2)
    x = torch.randn(7, 5)
    both = disc.all_heads(x)
    assert both.shape == (7, 2) and torch.equal(both[:, 0], disc(x)) and not torch.equal(both[:, 0], both[:, 1])
    one = Discriminator(3, 2, (8,))
    assert one.heads == 1 and set(one.state_dict()) == {k for k in disc.state_dict() if not k.startswith("more.")}
    # the penalty of two heads is the sum of each head's own (not the penalty of their sum)
    xd, xa = torch.randn(6, 5), torch.randn(6, 5)
    gen = torch.Generator().manual_seed(3)
    total = gradient_penalty(disc, xd, xa, generator=gen)
    second = Discriminator(3, 2, (8,))
    second.net = disc.more[0]
    first = Discriminator(3, 2, (8,))
    first.net = disc.net
    parts = [gradient_penalty(d, xd, xa, generator=torch.Generator().manual_seed(3)) for d in (first, second)]
    assert float(total.detach()) == pytest.approx(float(sum(p.detach() for p in parts)), rel=1e-5)


def test_ril_co_splits_the_demonstrations_and_passes_each_rows_half():
    x = torch.arange(40, dtype=torch.float32).reshape(20, 2)
    extra = ril_co_inputs(TrainConfig(method="ril-co", seed=3), None, x, None)
    half = extra.demo_rows["half"]
    assert int((half == 0).sum()) == 10 and torch.equal(extra.per_row["half_extra"], half)
    assert not torch.equal(half, ril_co_inputs(TrainConfig(method="ril-co", seed=4), None, x, None).demo_rows["half"])
    idx = torch.tensor([4, 4, 17])
    batch = extra.sample(np.random.default_rng(0), 3, demo_idx=idx)
    assert torch.equal(batch.kwargs["half"], half[idx])
    assert len(batch.x) == 3 * RIL_CANDIDATES
    rows = (batch.x[:, 0] / 2).long()  # the candidates' own halves travel with them
    assert torch.equal(batch.kwargs["half_extra"], half[rows])
    with pytest.raises(UidError, match="no pairs"):
        ExtraInputs(x=torch.zeros(0, 2))


@pytest.mark.parametrize("method, extra", [("uid-ref", ["--alpha", "auto"]), ("ril-co", [])])
def test_the_new_online_methods_train_under_the_fast_preset_and_resume(d2_demos, tmp_path, method, extra):
    from typer.testing import CliRunner

    from uidil.cli import app

    out = tmp_path / method
    res = CliRunner().invoke(
        app,
        [
            "train",
            "--method",
            method,
            "--demos",
            str(d2_demos),
            "--preset",
            "fast",
            "--out",
            str(out),
            "--steps",
            "1000",
            "--quiet",
            *extra,
        ],
    )
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(app, ["train", "--out", str(out), "--resume", "--steps", "2000", "--quiet"])
    assert res.exit_code == 0, res.output
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == [1000, 2000]
    last = rows[-1]
    if method == "uid-ref":
        # fast preset: one rollout per noise level of 200 steps (HalfCheetah never ends early)
        assert last["ref/pairs"] == 4 * 200 and last["ref/return_eps1"] < last["ref/return_eps0.25"]
        assert 0.0 <= last["uid/alpha"] <= 1.0 and last["uid/alpha"] != 0.7
    else:
        assert 0 <= last["disc/pseudo_share_1"] <= 1 and last["rilco/half_1_share"] == pytest.approx(0.5, abs=1e-3)
        state = torch.load(out / "checkpoints" / "latest.pt", weights_only=False)
        assert any(k.startswith("more.0.") for k in state["disc"])  # the second classifier is checkpointed
