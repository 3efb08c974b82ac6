"""Discriminator losses checked against values worked out by hand."""

import math

import pytest
import torch

from uidil.errors import UidError
from uidil.objectives import DIVERGENCES, gail_loss, gradient_penalty, on_logits, uid_loss, with_gradient_penalty


def sig(z: float) -> float:
    return 1 / (1 + math.exp(-z))


DEMO = torch.tensor([0.0, 2.0])  # D = 0.5, 0.8808
AGENT = torch.tensor([-1.0, 1.0, 0.0])  # D = 0.2689, 0.7311, 0.5
# A batch where the UID bracket E_e[log D] - 0.7 E_theta[log D] is negative (-1.003 + 0.7 * 0.378 < 0).
DEMO_NEG = torch.tensor([-1.0, 0.0])
AGENT_NEG = torch.tensor([1.0, 2.0, 0.0])


def test_gail_loss_by_hand():
    loss, m = gail_loss()(DEMO, AGENT)
    # -mean(log D_demo) - mean(log(1 - D_agent))
    demo = -(math.log(0.5) + math.log(sig(2.0))) / 2
    agent = -(math.log(1 - sig(-1.0)) + math.log(1 - sig(1.0)) + math.log(0.5)) / 3
    assert float(loss) == pytest.approx(demo + agent, rel=1e-6)
    assert m["demo_term"] == pytest.approx(demo, rel=1e-6)


def uid_by_hand(alpha, demo, agent):
    log_d_demo = sum(math.log(sig(z)) for z in demo) / len(demo)
    log_d_agent = sum(math.log(sig(z)) for z in agent) / len(agent)
    log_1md_agent = sum(math.log(1 - sig(z)) for z in agent) / len(agent)
    bracket = log_d_demo - alpha * log_d_agent
    return bracket, alpha * log_1md_agent


@pytest.mark.parametrize("correction", ["none", "clip", "nnpu"])
def test_uid_loss_by_hand_negative_bracket(correction):
    # bracket = E_e[log D] - 0.7 E_theta[log D] < 0 here, so every correction gives the same loss:
    # -(min{0, bracket} + alpha E_theta[log(1 - D)])
    alpha = 0.7
    bracket, agent_term = uid_by_hand(alpha, DEMO_NEG.tolist(), AGENT_NEG.tolist())
    assert bracket < 0
    loss, m = uid_loss(alpha, correction)(DEMO_NEG, AGENT_NEG)
    assert float(loss) == pytest.approx(-(bracket + agent_term), rel=1e-6)
    assert m["bracket"] == pytest.approx(bracket, rel=1e-6)
    assert m["bracket_positive"] == 0.0


def test_uid_alpha_zero_is_demonstration_only():
    # alpha -> 0: min{0, E_e[log D]} + 0 = E_e[log D] (log D <= 0), i.e. loss -E_e[log D]
    for correction in ("none", "clip", "nnpu"):
        loss, _ = uid_loss(0.0, correction)(DEMO, AGENT)
        expected = -(math.log(0.5) + math.log(sig(2.0))) / 2
        assert float(loss) == pytest.approx(expected, rel=1e-6)
    # and the agent logits get no gradient at all
    agent = AGENT.clone().requires_grad_(True)
    uid_loss(0.0)(DEMO, agent)[0].backward()
    assert torch.all(agent.grad == 0)


def test_uid_alpha_one_matches_limit():
    # alpha = 1, bracket negative: -(E_e[log D] - E_th[log D]) - E_th[log(1-D)]
    bracket, agent_term = uid_by_hand(1.0, DEMO.tolist(), AGENT.tolist())
    loss, _ = uid_loss(1.0, "none")(DEMO, AGENT)
    assert float(loss) == pytest.approx(-bracket - agent_term, rel=1e-6)


def grads(loss_fn, demo, agent):
    d, a = demo.clone().requires_grad_(True), agent.clone().requires_grad_(True)
    loss, m = loss_fn(d, a)
    loss.backward()
    return d.grad, a.grad, float(loss.detach()), m


def test_corrections_differ_exactly_when_bracket_positive():
    alpha = 0.7
    # Demonstrations very "demo-like", agent very "agent-like": E_e[log D] ~ 0 > 0.7 E_theta[log D].
    demo_pos, agent_pos = torch.tensor([5.0, 6.0]), torch.tensor([-6.0, -5.0, -4.0])
    bracket, agent_term = uid_by_hand(alpha, demo_pos.tolist(), agent_pos.tolist())
    assert bracket > 0
    gd_none, ga_none, l_none, _ = grads(uid_loss(alpha, "none"), demo_pos, agent_pos)
    gd_clip, ga_clip, l_clip, m = grads(uid_loss(alpha, "clip"), demo_pos, agent_pos)
    gd_nn, ga_nn, l_nn, _ = grads(uid_loss(alpha, "nnpu"), demo_pos, agent_pos)
    assert m["bracket_positive"] == 1.0
    # none: -bracket - alpha E[log(1-D)] ; clip: 0 - alpha E[log(1-D)]
    assert l_none == pytest.approx(-bracket - agent_term, rel=1e-5)
    assert l_clip == pytest.approx(-agent_term, rel=1e-5)
    assert not torch.allclose(gd_none, gd_clip)
    # clip: the demonstration term is switched off
    assert torch.all(gd_clip == 0)
    # nnpu: the step is on the bracket alone: d/dz_demo of mean(log sigmoid(z)) = (1 - D) / n
    expected_demo_grad = torch.tensor([1 - sig(5.0), 1 - sig(6.0)]) / 2
    assert torch.allclose(gd_nn, expected_demo_grad, atol=1e-6)
    # d/dz_agent of -alpha mean(log sigmoid(z)) = -alpha (1 - D) / n
    expected_agent_grad = -alpha * (1 - torch.sigmoid(agent_pos)) / 3
    assert torch.allclose(ga_nn, expected_agent_grad, atol=1e-6)

    # With a negative bracket all three have identical gradients.
    g = [grads(uid_loss(alpha, c), DEMO_NEG, AGENT_NEG) for c in ("none", "clip", "nnpu")]
    for other in g[1:]:
        assert torch.allclose(g[0][0], other[0]) and torch.allclose(g[0][1], other[1])


def test_uid_rejects_bad_alpha_and_correction():
    with pytest.raises(UidError, match="alpha"):
        uid_loss(1.5)
    with pytest.raises(UidError, match="alpha"):
        uid_loss(float("nan"))
    with pytest.raises(UidError, match="nnpu"):
        uid_loss(0.5, "nnpuu")


def test_gail_is_the_js_row():
    js = DIVERGENCES["js"]
    z = torch.tensor([-2.0, 0.0, 3.0])
    assert torch.allclose(js.T(z), torch.log(torch.sigmoid(z)), atol=1e-6)
    assert torch.allclose(js.reward(z), -torch.log(1 - torch.sigmoid(z)), atol=1e-6)


class Linear(torch.nn.Module):
    def __init__(self, w):
        super().__init__()
        self.w = torch.nn.Parameter(torch.tensor(w))

    def forward(self, x):
        return x @ self.w


def test_gradient_penalty_on_a_linear_critic():
    # grad of x . w is w everywhere: penalty = (||w|| - 1)^2 = (5 - 1)^2 = 16
    disc = Linear([3.0, 4.0])
    xd, xa = torch.randn(8, 2), torch.randn(8, 2)
    assert float(gradient_penalty(disc, xd, xa).detach()) == pytest.approx(16.0, rel=1e-6)
    assert float(gradient_penalty(disc, xd, xa, target=5.0).detach()) == pytest.approx(0.0, abs=1e-10)
    base = on_logits(gail_loss())
    wrapped = with_gradient_penalty(base, weight=10.0)
    l0, _ = base(disc, xd, xa)
    l1, m = wrapped(disc, xd, xa)
    assert float(l1.detach()) == pytest.approx(float(l0.detach()) + 160.0, rel=1e-5)
    assert m["grad_penalty"] == pytest.approx(16.0, rel=1e-6)


def test_discriminator_loss_falls_on_a_fixed_batch():
    torch.manual_seed(0)
    from uidil.nets import Discriminator

    disc = Discriminator(3, 1, (16, 16))
    xd, xa = torch.randn(64, 4) + 1.0, torch.randn(64, 4) - 1.0
    for loss_fn in (on_logits(gail_loss()), on_logits(uid_loss(0.5, "nnpu"))):
        opt = torch.optim.Adam(disc.parameters(), lr=1e-2)
        first = float(loss_fn(disc, xd, xa)[0].detach())
        for _ in range(100):
            loss, _ = loss_fn(disc, xd, xa)
            opt.zero_grad()
            loss.backward()
            opt.step()
        assert float(loss_fn(disc, xd, xa)[0].detach()) < first - 0.1


def test_extra_inputs_are_scored_with_the_batches_and_reach_the_wrapped_loss():
    """A method's extra batch: its pairs go through the discriminator in the same forward pass
    (logits_extra), its other fields reach the loss as keyword arguments, and the gradient penalty
    wraps the objective without touching them."""
    from uidil.objectives import ExtraBatch

    disc = Linear([1.0, -2.0])
    xd, xa, xe = torch.tensor([[1.0, 0.0]]), torch.tensor([[0.0, 1.0]]), torch.tensor([[2.0, 2.0], [1.0, 1.0]])
    seen = {}

    def loss(logits_demo, logits_agent, w_demo=None, *, logits_extra, scale):
        seen.update(demo=logits_demo, agent=logits_agent, extra=logits_extra)
        total = scale * (logits_demo.sum() + logits_agent.sum() + logits_extra.sum())
        return total, {"loss": float(total.detach())}

    extra = ExtraBatch(xe, {"scale": 2.0})
    total, m = on_logits(loss)(disc, xd, xa, None, extra)
    # logits x . w: demo 1, agent -2, extra -2 and -1; loss 2 * (1 - 2 - 3) = -8
    assert seen["demo"].tolist() == [1.0] and seen["agent"].tolist() == [-2.0]
    assert seen["extra"].tolist() == [-2.0, -1.0] and float(total.detach()) == -8.0
    # the penalty (||w|| - 1)^2 = (sqrt(5) - 1)^2 on top, the extras passed through
    wrapped, m = with_gradient_penalty(on_logits(loss), weight=1.0)(disc, xd, xa, None, extra)
    assert float(wrapped.detach()) == pytest.approx(-8.0 + (math.sqrt(5.0) - 1.0) ** 2, rel=1e-6)
    assert m["grad_penalty"] == pytest.approx((math.sqrt(5.0) - 1.0) ** 2, rel=1e-6)


def test_gradient_penalty_draws_agent_rows_at_random_each_update():
    """Rollouts are time-major: the first 256 agent rows are the first time steps of every environment.
    The penalty must interpolate with agent rows drawn anew at each update, from the whole batch."""
    from uidil.objectives.losses import penalty_pairs

    torch.manual_seed(0)
    x_demo = torch.zeros(256, 3)
    x_agent = torch.arange(5000, dtype=torch.float32)[:, None].repeat(1, 3)  # row i holds the value i
    _, a1 = penalty_pairs(x_demo, x_agent)
    _, a2 = penalty_pairs(x_demo, x_agent)
    rows1, rows2 = a1[:, 0].long(), a2[:, 0].long()
    assert len(rows1) == 256 and len(set(rows1.tolist())) == 256  # without replacement
    assert rows1.max() > 1000  # from the whole batch, not its first rows
    assert not torch.equal(rows1, rows2)  # anew at each update


def test_nnpu_drags_the_demonstrations_to_the_agent_when_the_agent_is_outside_their_support():
    """Why UID's defaults are correction none + a gradient penalty (issue 8's review, a 5-dimensional
    toy): with the agent away from the demonstrations, nnpu's constraint binds and the reward
    -log(1 - D) of a good demonstration falls to the agent's level; the uncorrected risk keeps them
    apart, and without a penalty it diverges (linear in the agent's logits)."""
    import torch.nn.functional as F

    from uidil.nets import Discriminator

    torch.manual_seed(0)
    good = torch.randn(256, 5) * 0.2 + 1.0
    demo = torch.cat([good, torch.randn(768, 5) + 1.0])  # a quarter good, the rest noisy, same centre
    agent = torch.randn(1024, 5) * 0.5 - 2.0

    def rewards(loss_fn):
        torch.manual_seed(1)
        disc = Discriminator(4, 1, (32, 32))
        opt = torch.optim.Adam(disc.parameters(), lr=1e-3)
        for _ in range(800):
            loss, _ = loss_fn(disc, demo[torch.randint(0, len(demo), (256,))], agent)
            opt.zero_grad()
            loss.backward()
            opt.step()
        with torch.no_grad():
            return float(F.softplus(disc(good)).mean()), float(F.softplus(disc(agent)).mean())

    gail_good, gail_agent = rewards(on_logits(gail_loss()))
    nnpu_good, nnpu_agent = rewards(on_logits(uid_loss(0.7, "nnpu")))
    gp_good, gp_agent = rewards(with_gradient_penalty(on_logits(uid_loss(0.7, "none")), 10.0))
    raw_good, raw_agent = rewards(on_logits(uid_loss(0.7, "none")))
    assert gail_good > 1.0 and gail_good > 100 * gail_agent
    assert nnpu_good < 5 * nnpu_agent  # measured: about 0.14 vs 0.07
    assert gp_good > 100 * gp_agent and gp_good > 1.5 * nnpu_good  # about 0.3 vs 0.0001
    assert raw_good > 10.0  # the logits run away: about 29 after 800 steps


def _best_response(loss, rho_e: list[float], agent_counts: list[int], steps: int = 3000) -> torch.Tensor:
    """Tabular discriminator (one free logit per point) trained by Adam on exact expectations: the demo
    term weighted by rho_e, the agent batch holding each point as often as ``agent_counts`` says."""
    z = torch.zeros(len(rho_e), requires_grad=True)
    w = torch.tensor(rho_e)
    idx = torch.repeat_interleave(torch.arange(len(rho_e)), torch.tensor(agent_counts))
    opt = torch.optim.Adam([z], lr=0.05)
    for _ in range(steps):
        opt.zero_grad()
        loss(z, z[idx], w)[0].backward()
        opt.step()
    return z.detach()


def test_uid_best_response_is_a_hinge_of_gails_density_ratio():
    """At its best response UID's D is 1 - alpha rho_theta / rho_e where rho_e > alpha rho_theta and 0 elsewhere,
    so its reward -log(1 - D) = max(0, log(rho_e / (alpha rho_theta))): a function of the same density ratio as
    GAIL's log(1 + rho_e / rho_theta) (docs/methods/uid-gail.md, "What UID's game converges to")."""
    alpha = 0.7
    rho_e = [0.4, 0.3, 0.2, 0.1]
    counts = [1, 1, 2, 4]  # rho_theta = 1/8, 1/8, 2/8, 4/8: ratios rho_e / rho_theta = 3.2, 2.4, 0.8, 0.2
    rho_t = [c / sum(counts) for c in counts]
    z = _best_response(uid_loss(alpha, "none"), rho_e, counts)
    d = torch.sigmoid(z)
    for k in range(3):  # rho_e > alpha rho_theta
        assert float(d[k]) == pytest.approx(1 - alpha * rho_t[k] / rho_e[k], abs=0.01)
    assert float(z[3]) < -20  # rho_e < alpha rho_theta: the risk is unbounded below, D -> 0
    z_gail = _best_response(gail_loss(), rho_e, counts)
    for k in range(4):
        assert float(torch.sigmoid(z_gail[k])) == pytest.approx(rho_e[k] / (rho_e[k] + rho_t[k]), abs=0.01)


def test_uid_pays_an_agent_that_imitates_only_the_optimal_part_nothing_when_its_share_is_below_alpha():
    """Demonstrations: an optimal point with share 0.25 (the authors' D2 loader) and three noisy ones. An agent
    on the optimal point gets UID reward 0 there (rho_e = 0.25 < alpha = 0.7), one that matches the whole
    mixture gets -log(alpha) everywhere: UID's game, like GAIL's, pays the mixture more (the paper's
    Theorem 2: its equilibrium is rho_theta = rho_e)."""
    alpha, rho_e = 0.7, [0.25, 0.25, 0.25, 0.25]
    loss = uid_loss(alpha, "none")
    z_opt = _best_response(loss, rho_e, [4, 0, 0, 0])
    reward_opt = float(torch.nn.functional.softplus(z_opt[0]))
    z_mix = _best_response(loss, rho_e, [1, 1, 1, 1])
    reward_mix = torch.nn.functional.softplus(z_mix)
    assert reward_opt < 1e-6
    assert torch.allclose(reward_mix, torch.full((4,), -math.log(alpha)), atol=0.02)
