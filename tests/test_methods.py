"""The adversarial methods beyond GAIL / UID-GAIL: losses by hand, Theorem 2's optimum, WGAIL weights,
methods as declared pieces (a new loss is one function and one registry row)."""

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from uidil.algorithms.methods import METHODS, wgail_frozen, wgail_weights
from uidil.nets import mlp
from uidil.objectives import DIVERGENCES, fgan_loss, uid_loss
from uidil.objectives.losses import pu_gail_loss, uid_wail_authors_loss


def sig(z):
    return 1 / (1 + math.exp(-z))


def sp(z):  # softplus
    return math.log1p(math.exp(z))


def test_wail_loss_by_hand():
    # WAIL critic: minimise -(E_e[r] - E_theta[r])
    loss, _ = fgan_loss("wasserstein")(torch.tensor([1.0, 3.0]), torch.tensor([0.5, -0.5, 1.0]))
    assert float(loss) == pytest.approx(-(2.0 - 1.0 / 3), rel=1e-6)


def test_uid_wail_paper_form_by_hand():
    # eq. 10 without the penalty, with the default critic r = 5 sigmoid(f) >= 0, so the bracket
    # B = E_e[r] - a E_th[r] estimates (1 - a) E_eps[r] >= 0: max max{0, B} - a E_th[r]
    from uidil.config import TrainConfig

    demo, agent, a = torch.tensor([-1.0, 0.0]), torch.tensor([1.0, 2.0]), 0.7
    r_d, r_a = [5 * sig(v) for v in (-1.0, 0.0)], [5 * sig(v) for v in (1.0, 2.0)]
    bracket = np.mean(r_d) - a * np.mean(r_a)
    loss, m = METHODS["uid-wail"].loss(TrainConfig(method="uid-wail", alpha=a, correction="clip"))(demo, agent)
    assert m["bracket"] == pytest.approx(bracket, rel=1e-6)
    assert bracket < 0 and float(loss) == pytest.approx(a * np.mean(r_a), rel=1e-6)  # clipped: max{0, B} = 0
    # nnpu with the wrong sign (B < 0): a step on the bracket alone, upwards
    loss, m = METHODS["uid-wail"].loss(TrainConfig(method="uid-wail", alpha=a, correction="nnpu"))(demo, agent)
    assert m["bracket_wrong_sign"] == 1.0 and float(loss) == pytest.approx(-bracket, rel=1e-6)
    # the unbounded critic of a literal reading (critic_bound 0): r = f
    cfg = TrainConfig(method="uid-wail", alpha=a, correction="none", critic_bound=0.0)
    loss, m = METHODS["uid-wail"].loss(cfg)(demo, agent)
    assert float(loss) == pytest.approx(-(-0.5 - a * 1.5) + a * 1.5, rel=1e-6)


def test_clip_and_nnpu_need_a_signed_divergence():
    from uidil.errors import UidError

    for name in ("kl", "pearson", "squared-hellinger", "tv", "wasserstein"):
        with pytest.raises(UidError, match="no fixed sign"):
            uid_loss(0.7, "nnpu", name)
        uid_loss(0.7, "none", name)
    for name in ("js", "reverse-kl"):
        uid_loss(0.7, "clip", name)


def test_uid_wail_critic_offset_stays_bounded():
    """Shifting an unbounded critic by c changes eq. 10 by (1 - 2 alpha) c and the gradient penalty
    does not resist a shift, so for alpha = 0.7 the critic runs off to minus infinity; the default
    bounded critic must not. Adam on a fixed toy batch, demonstrations N(2, 1) vs agent N(0, 1)."""
    from uidil.algorithms.methods import build_objective
    from uidil.config import TrainConfig
    from uidil.nets import Discriminator

    torch.manual_seed(0)
    x_demo, x_agent = torch.randn(256, 3) + 2.0, torch.randn(256, 3)

    def critic_mean_after(critic_bound):
        torch.manual_seed(1)
        cfg = TrainConfig(method="uid-wail", alpha=0.7, correction="none", critic_bound=critic_bound, hidden=(32, 32))
        disc = Discriminator(2, 1, (32, 32))
        opt = torch.optim.Adam(disc.parameters(), lr=3e-3)
        objective = build_objective(cfg)
        for _ in range(600):
            loss, _ = objective(disc, x_demo, x_agent)
            opt.zero_grad()
            loss.backward()
            opt.step()
        with torch.no_grad():
            return float(disc(torch.cat([x_demo, x_agent])).mean())

    assert critic_mean_after(0.0) < -30  # the literal unbounded form drifts
    assert abs(critic_mean_after(None)) < 15  # the default (bounded) critic keeps its offset


def test_uid_wail_authors_form_by_hand():
    a = 0.7
    # bracket >= 0: the full objective B - a E_th[r], with r = 5 sigmoid(f)
    demo, agent = torch.tensor([2.0]), torch.tensor([-2.0])
    r_d, r_a = 5 * sig(2.0), 5 * sig(-2.0)
    B = r_d - a * r_a
    loss, m = uid_wail_authors_loss(a)(demo, agent)
    assert B > 0 and m["bracket_positive"] == 1.0
    assert float(loss) == pytest.approx(-(B - a * r_a), rel=1e-6)
    # bracket < 0: only the bracket
    demo, agent = torch.tensor([-3.0]), torch.tensor([3.0])
    B = 5 * sig(-3.0) - a * 5 * sig(3.0)
    loss, m = uid_wail_authors_loss(a)(demo, agent)
    assert B < 0 and float(loss) == pytest.approx(-B, rel=1e-6)


def test_pu_gail_loss_by_hand():
    # demonstrations positive (prior eta), agent unlabeled:
    # eta E_e[-log D] + max{0, E_th[-log(1-D)] - eta E_e[-log(1-D)]}
    eta = 0.5
    demo, agent = [0.0, 2.0], [-1.0, 1.0]
    pos = eta * np.mean([sp(-z) for z in demo])
    neg = np.mean([sp(z) for z in agent]) - eta * np.mean([sp(z) for z in demo])
    assert neg > 0
    loss, _ = pu_gail_loss(eta, "nnpu")(torch.tensor(demo), torch.tensor(agent))
    assert float(loss) == pytest.approx(pos + neg, rel=1e-6)
    # negative part below zero: nnPU steps on -(negative part) alone, the reported loss is clipped
    demo, agent = [-3.0, -3.0], [-4.0, -5.0]
    neg = np.mean([sp(z) for z in agent]) - eta * np.mean([sp(z) for z in demo])
    assert neg < 0
    d = torch.tensor(demo, requires_grad=True)
    loss, m = pu_gail_loss(eta, "nnpu")(d, torch.tensor(agent))
    assert m["loss"] == pytest.approx(eta * np.mean([sp(-z) for z in demo]), rel=1e-6)
    assert float(loss.detach()) == pytest.approx(-neg, rel=1e-6)


@pytest.mark.parametrize("name", sorted(DIVERGENCES))
def test_uid_f_rows_by_hand(name):
    """Every row: loss = -(min{0, E_e[T] - a E_th[T]} - a E_th[f*(T)]) with the row's g and f*
    (clipped for the rows whose T <= 0; the plain risk for the others, which clip refuses)."""
    g = {
        "js": lambda v: -sp(-v),
        "kl": lambda v: v,
        "reverse-kl": lambda v: -math.exp(-v),
        "pearson": lambda v: v,
        "squared-hellinger": lambda v: 1 - math.exp(-v),
        "tv": lambda v: 0.5 * math.tanh(v),
        "wasserstein": lambda v: v,
    }[name]
    fstar = {
        "js": lambda t: -math.log(1 - math.exp(t)),
        "kl": lambda t: math.exp(t - 1),
        "reverse-kl": lambda t: -1 - math.log(-t),
        "pearson": lambda t: t * t / 4 + t,
        "squared-hellinger": lambda t: t / (1 - t),
        "tv": lambda t: t,
        "wasserstein": lambda t: t,
    }[name]
    demo, agent, a = [-0.5, 0.3], [0.2, -0.1, 0.4], 0.6
    B = np.mean([g(v) for v in demo]) - a * np.mean([g(v) for v in agent])
    signed = DIVERGENCES[name].sign != 0
    expected = -((min(0.0, B) if signed else B) - a * np.mean([fstar(g(v)) for v in agent]))
    loss, m = uid_loss(a, "clip" if signed else "none", name)(torch.tensor(demo), torch.tensor(agent))
    assert m["bracket"] == pytest.approx(B, rel=1e-5, abs=1e-7)
    assert float(loss) == pytest.approx(expected, rel=1e-5)
    # the policy's reward is f*(T)
    assert float(DIVERGENCES[name].reward(torch.tensor([0.2]))) == pytest.approx(fstar(g(0.2)), rel=1e-5)


def test_uid_gail_is_the_js_row():
    from uidil.config import TrainConfig

    cfg = TrainConfig(method="uid-f", divergence="js")
    d, a = torch.tensor([0.1, -0.4]), torch.tensor([0.3])
    l_f, _ = METHODS["uid-f"].loss(cfg)(d, a)
    l_g, _ = METHODS["uid-gail"].loss(cfg)(d, a)
    assert float(l_f) == float(l_g)


def test_uid_discriminator_approaches_theorem_2_optimum():
    """rho_e = (1-a) N(2, 1) + a N(0, 1), rho_theta = N(0, 1). Maximising
    E_e[log D] - a E_th[log D] + a E_th[log(1-D)] = (1-a) E_eps[log D] + a E_th[log(1-D)] pointwise gives
    D* = (1-a) rho_eps / ((1-a) rho_eps + a rho_theta) = rho_eps / (rho_eps + (a / (1-a)) rho_theta):
    the ratio is a/(1-a) (the appendix's derivation), not (1-a)/a as Theorem 2 is printed."""
    torch.manual_seed(0)
    a = 0.5
    net = mlp(1, 1, (32, 32))
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    loss_fn = uid_loss(a, "nnpu", "js")
    gen = torch.Generator().manual_seed(0)
    for _ in range(1500):
        n = 1024
        from_eps = torch.rand(n, generator=gen) < (1 - a)
        x_demo = torch.where(from_eps, torch.randn(n, generator=gen) + 2.0, torch.randn(n, generator=gen))
        x_agent = torch.randn(n, generator=gen)
        loss, _ = loss_fn(net(x_demo[:, None]).squeeze(-1), net(x_agent[:, None]).squeeze(-1))
        opt.zero_grad()
        loss.backward()
        opt.step()
    xs = torch.linspace(-1.0, 3.0, 41)
    with torch.no_grad():
        d = torch.sigmoid(net(xs[:, None]).squeeze(-1))
    rho_eps = torch.exp(-0.5 * (xs - 2) ** 2)
    rho_th = torch.exp(-0.5 * xs**2)
    d_star = rho_eps / (rho_eps + (a / (1 - a)) * rho_th)
    assert float((d - d_star).abs().mean()) < 0.05
    # and the printed (1-a)/a form is a different function for a != 0.5 (checked at a = 0.7)
    b = 0.7
    printed = rho_eps / (rho_eps + ((1 - b) / b) * rho_th)
    derived = rho_eps / (rho_eps + (b / (1 - b)) * rho_th)
    assert float((printed - derived).abs().max()) > 0.3


def test_wgail_weights_by_hand_and_freeze():
    from uidil.config import TrainConfig

    cfg = TrainConfig(method="wgail", steps=100, wgail_beta=1.0, wgail_freeze=0.1)
    logits = torch.tensor([0.0, math.log(3.0)])  # sigmoid(z) = P(demonstration) = 1/2 and 3/4
    logp = torch.tensor([-1.0, -2.0])  # log pi(a|s) of the two demonstrations
    w, m = wgail_weights(logits, logp, cfg)
    # WGAIL's D is P(agent) = 1/2 and 1/4, so 1/D - 1 = rho_e / rho_theta = 1 and 3:
    # w = [(1/D - 1) pi(a|s)]^(1/2) = (1 * e^-1)^0.5 and (3 * e^-2)^0.5, normalised to mean 1
    raw = np.array([(1.0 * math.exp(-1.0)) ** 0.5, (3.0 * math.exp(-2.0)) ** 0.5])
    assert w.numpy() == pytest.approx(raw / raw.mean(), rel=1e-5)
    assert m["wgail/w_max"] == pytest.approx(float(w.max()))
    # beta -> 0: w proportional to (1/D - 1) pi itself
    w0, _ = wgail_weights(logits, logp, TrainConfig(method="wgail", wgail_beta=0.0))
    raw0 = np.array([math.exp(-1.0), 3.0 * math.exp(-2.0)])
    assert w0.numpy() == pytest.approx(raw0 / raw0.mean(), rel=1e-5)
    # frozen from 10% of the 100-step budget on
    assert not wgail_frozen(cfg, 9) and wgail_frozen(cfg, 10) and wgail_frozen(cfg, 50)


def test_wgail_weights_favour_what_the_discriminator_calls_demonstration():
    """On a fixed discriminator and an indifferent policy, the demonstrations that look least like the
    agent (high rho_e / rho_theta, i.e. high demonstration logit) get the largest weights."""
    from uidil.config import TrainConfig

    logits = torch.tensor([-3.0, -1.0, 0.0, 2.0, 5.0])
    w, _ = wgail_weights(logits, torch.zeros(5), TrainConfig(method="wgail"))
    assert torch.all(w[1:] > w[:-1])


def test_wgail_weights_held_by_the_loop_freeze():
    """The adversarial component re-estimates the declared weights until the freeze rule says
    stop, always at least once, and keeps them afterwards."""
    from uidil.algorithms.adversarial import AdversarialImitation
    from uidil.config import TrainConfig
    from uidil.envs.toy import scripted_demos
    from uidil.nets import GaussianPolicy

    cfg = TrainConfig(method="wgail", steps=100, wgail_freeze=0.1, hidden=(8,), disc_updates=1, disc_batch=16)
    demos = scripted_demos(2, 0.5, seed=1)
    torch.manual_seed(0)

    def disc_input(obs, act):
        return torch.as_tensor(np.concatenate([obs, act], 1), dtype=torch.float32)

    part = AdversarialImitation(
        cfg, METHODS["wgail"], demos, demos.without_labels(), disc_input, np.random.default_rng(0)
    )
    policy = GaussianPolicy(2, 2, (8,), obs_norm=False)
    assert part.weights is None
    assert part.update_weights(policy, step=50) == pytest.approx(
        {"wgail/frozen": 0.0, "wgail/w_max": float(part.weights.max()), "wgail/w_min": float(part.weights.min())}
    )
    first = part.weights.clone()
    assert first.shape == (demos.n,) and float(first.mean()) == pytest.approx(1.0, rel=1e-5)
    part.update_discriminator(disc_input(demos.observations, demos.actions))
    assert part.update_weights(policy, step=60) == {"wgail/frozen": 1.0}
    assert torch.equal(part.weights, first)


def test_weighted_gail_loss_by_hand_and_equals_2iwil_form():
    """WGAIL and 2IWIL weight GAIL's demonstration term: -sum(w log D) / sum(w) - E_th[log(1 - D)]."""
    from uidil.objectives.icgail import iwgail_loss

    demo, agent, w = [0.0, 2.0], [-1.0, 1.0], [3.0, 1.0]
    expected = -(3 * math.log(sig(0.0)) + 1 * math.log(sig(2.0))) / 4 - np.mean([math.log(1 - sig(z)) for z in agent])
    loss, _ = fgan_loss("js")(torch.tensor(demo), torch.tensor(agent), torch.tensor(w))
    assert float(loss) == pytest.approx(expected, rel=1e-6)
    loss2, _ = iwgail_loss(torch.tensor(demo), torch.tensor(agent), torch.tensor(w))
    assert float(loss2) == pytest.approx(expected, rel=1e-6)


# --- methods as declared pieces ---------------------------------------------------------------


def toy_run(tmp_path, method: str, **fields):
    """A fast-preset config on the toy task with two labelled sources (expert and noisy)."""
    from uidil.config import TrainConfig, apply_preset
    from uidil.data import Demonstrations, save
    from uidil.envs.toy import TASK_ID, scripted_demos

    path = tmp_path / "toy.h5"
    if not path.exists():
        save(
            Demonstrations.concatenate(
                [scripted_demos(4, 0.0, seed=1, name="expert"), scripted_demos(4, 1.0, seed=2, name="noisy")]
            ),
            path,
        )
    cfg = TrainConfig(method=method, task=TASK_ID, demos=str(path), out=str(tmp_path / method), **fields)
    return apply_preset(cfg, "fast", explicit={"task", "demos", "out", *fields})


def test_a_new_loss_is_one_function_and_one_registry_row(tmp_path, monkeypatch):
    """A positive-unlabeled loss written here and one ``Method`` row are all a new method needs:
    the loop builds its objective, trains it, logs it and records the settings it reads."""
    import json

    import torch.nn.functional as F

    from uidil.algorithms.methods import Method
    from uidil.algorithms.run import train_run
    from uidil.objectives import get_divergence

    def pu_positive_loss(prior: float):
        """Demonstrations positive with class prior ``prior``, agent pairs unlabeled (non-negative risk)."""

        def loss(logits_demo, logits_agent, w_demo=None):
            # prior E_e[-log D]
            pos = prior * F.softplus(-logits_demo).mean()
            # E_theta[-log(1 - D)] - prior E_e[-log(1 - D)], clipped at 0
            neg = F.softplus(logits_agent).mean() - prior * F.softplus(logits_demo).mean()
            total = pos + torch.clamp(neg, min=0.0)
            return total, {"loss": float(total.detach()), "neg_risk": float(neg.detach())}

        return loss

    monkeypatch.setitem(
        METHODS,
        "pu-new",
        Method(
            "pu-new",
            "a throwaway PU discriminator",
            "this test",
            lambda cfg: pu_positive_loss(cfg.pu_prior),
            lambda cfg: get_divergence("js").reward,
            reads=("pu_prior",),
        ),
    )
    cfg = toy_run(tmp_path, "pu-new", pu_prior=0.3)
    summary = train_run(cfg, progress=False)
    assert summary["method"] == "pu-new" and summary["evaluations"] == 2
    assert summary["settings"]["pu_prior"] == 0.3
    assert "alpha" not in summary["settings"] and "correction" not in summary["settings"]
    rows = [json.loads(x) for x in (tmp_path / "pu-new" / "metrics.jsonl").read_text().splitlines()]
    assert {"disc/loss", "disc/neg_risk", "disc/acc_demo", "disc/p_demo/expert", "disc/p_demo/noisy"} <= set(rows[-1])


#: Evaluation returns of fast-preset runs (4,000 steps, an evaluation every 500) on the UID authors'
#: D2 HalfCheetah files. 2IWIL's and IC-GAIL's were first recorded with the code before the methods
#: became declared pieces (when IC-GAIL's setup replaced the trainer's objective and WGAIL's and 2IWIL's
#: hooks wrote its weights) and matched the declared pieces on that machine (commit 0e5561d has those
#: numbers). Such a run's numbers depend on the CPU's floating point (MuJoCo and torch kernels: the
#: first evaluation of 2IWIL is -0.836 on the machine of 0e5561d, -0.644 on an AMD EPYC without AVX-512, for
#: the same code), so they are recorded per machine with a GAIL run as the canary: where the canary
#: does not reproduce, the machine's numbers are not recorded and the test says so and skips. Without a
#: gradient penalty (the default when they were first recorded; it is 10 now). Recorded on an AMD
#: EPYC (no AVX-512) on 2026-12-17 with numpy 1.26.4 and 2.4.6 alike.
RECORDED_BY_MACHINE = [
    {
        "gail": [
            -0.6437824370375308,
            -0.6165148371223376,
            -0.9012614764505146,
            -0.7337692689645918,
            -1.8536746829250588,
            -1.5783415528901956,
            -1.3829114905212587,
            -0.9030419407923145,
        ],
        "2iwil": [
            -0.644095639592205,
            -0.49311426919519685,
            -1.0261468782176482,
            -1.0668142882100031,
            -2.199163040359366,
            -1.3544387732290981,
            -1.1999086967465822,
            -0.7478629726123074,
        ],
        "ic-gail": [
            -0.6443212383147282,
            -0.4719942277281036,
            -0.9889056068059358,
            -0.9357902048225828,
            -1.8442345063470431,
            -1.2580084871018884,
            -1.3732290759847952,
            -0.8222357486059877,
        ],
    },
    # this project's machine from 2026-12-25 (Intel, AVX-512: `torch.__config__.show()`), recorded with commit 4e9d5d5's
    # code (before issue 39's one trainer protocol) and reproduced exactly by the code after it (every method's
    # fast-preset returns, offline ones too, compared before and after)
    {
        "gail": [
            -0.6437825085952933,
            -0.44581277626419435,
            -0.956862371342603,
            -1.013412153691217,
            -2.3666489827617845,
            -2.0167143300600077,
            -2.089738992353205,
            -1.1719190066618486,
        ],
        "2iwil": [
            -0.6440955633600756,
            -0.44783407643063805,
            -1.0321007147079202,
            -0.930568268829691,
            -2.075662311051618,
            -1.6857592162214576,
            -1.4393204650442777,
            -0.8829962418931001,
        ],
        "ic-gail": [
            -0.6443211348937768,
            -0.41642105380009126,
            -1.0061575508021834,
            -0.7636430324221513,
            -1.6965305257004961,
            -1.2897837493602804,
            -1.2450112444140384,
            -0.4787084565549752,
        ],
    },
]


def _fast_returns(demos, out: Path, method: str) -> list[float]:
    import json

    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig, apply_preset

    fields = {"method": method, "grad_penalty": 0.0}
    cfg = TrainConfig(demos=str(demos), out=str(out / method), steps=4000, eval_every=500, **fields)
    cfg = apply_preset(cfg, "fast", explicit={"demos", "out", "steps", "eval_every", *fields})
    train_run(cfg, progress=False)
    rows = [json.loads(x) for x in (out / method / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == list(range(500, 4001, 500))
    return [r["eval/return_mean"] for r in rows]


@pytest.mark.parametrize("name", ["2iwil", "ic-gail"])
def test_declared_pieces_train_as_the_hooks_did(d2_demos, tmp_path, name):
    canary = _fast_returns(d2_demos, tmp_path, "gail")
    records = [r for r in RECORDED_BY_MACHINE if canary == pytest.approx(r["gail"], rel=1e-9, abs=1e-12)]
    if not records:
        pytest.skip(
            f"this machine's floating point gives other numbers than every recorded machine (GAIL's "
            f"canary starts {canary[0]:.4f}); record its values in RECORDED_BY_MACHINE to check here"
        )
    assert _fast_returns(d2_demos, tmp_path, name) == pytest.approx(records[0][name], rel=1e-9, abs=1e-12)


def test_icgail_extra_inputs_reach_the_loss():
    """IC-GAIL declares its labelled subset; the loop samples it with its generator and the objective
    scores it in the same forward pass: the loss equals icgail_loss on those logits."""
    from uidil.algorithms.methods import icgail_inputs
    from uidil.config import TrainConfig
    from uidil.data import Demonstrations
    from uidil.envs.toy import scripted_demos
    from uidil.objectives import on_logits
    from uidil.objectives.icgail import icgail_logit_loss, icgail_loss

    demos = Demonstrations.concatenate(
        [scripted_demos(2, 0.0, seed=1, name="good"), scripted_demos(2, 1.0, seed=2, name="bad")]
    )
    x = torch.as_tensor(np.concatenate([demos.observations, demos.actions], 1), dtype=torch.float32)
    extra = icgail_inputs(TrainConfig(method="ic-gail", conf_fraction=0.5), demos, x)
    assert len(extra.x) == demos.n // 2 and set(extra.per_row) == {"confidence"}
    assert extra.metrics["icgail/prior"] == pytest.approx(float(extra.per_row["confidence"].mean()))
    batch = extra.sample(np.random.default_rng(0), 8)
    j = np.random.default_rng(0).integers(0, len(extra.x), 8)
    assert torch.equal(batch.x, extra.x[j]) and torch.equal(batch.kwargs["confidence"], extra.per_row["confidence"][j])
    torch.manual_seed(0)
    disc = mlp(4, 1, (8,))

    def d(inp):
        return disc(inp).squeeze(-1)

    loss, _ = on_logits(icgail_logit_loss())(d, x[:5], x[5:9], None, batch)
    expected, _ = icgail_loss(d(batch.x), batch.kwargs["confidence"], d(x[:5]), d(x[5:9]), extra.constants["prior"])
    assert float(loss.detach()) == pytest.approx(float(expected.detach()), rel=1e-6)


def test_a_method_added_at_run_time_trains_under_the_fast_preset(d2_demos, tmp_path, monkeypatch):
    """A new method is its registry row and its functions: nothing else in the library names it (an offline
    row with its own fit, an online row with its own discriminator loss), and the CLI's --method takes it."""
    import json

    from typer.testing import CliRunner

    from uidil.algorithms.method_types import gail_reward as _js_reward
    from uidil.algorithms.methods import METHODS, Method
    from uidil.algorithms.offline import _fit_one
    from uidil.cli import app
    from uidil.objectives.losses import fgan_loss

    calls = []

    def fit_every_other(job):  # BC on every other pair: a method the library does not know
        calls.append(job.obs.shape[0])
        return _fit_one(job, job.obs[::2], job.act[::2])

    monkeypatch.setitem(
        METHODS,
        "bc-half",
        Method(
            "bc-half",
            "BC on every other pair",
            "test",
            None,
            None,
            family="offline",
            fit=fit_every_other,
            reads=("bc_steps",),
        ),
    )
    monkeypatch.setitem(
        METHODS, "gail-kl", Method("gail-kl", "GAIL with the KL game", "test", lambda cfg: fgan_loss("kl"), _js_reward)
    )
    for method in ("bc-half", "gail-kl"):
        out = tmp_path / method
        res = CliRunner().invoke(
            app,
            ["train", "--method", method, "--demos", str(d2_demos), "--preset", "fast", "--out", str(out), "--quiet"],
        )
        assert res.exit_code == 0, res.output
        summary = json.loads((out / "summary.json").read_text())
        assert summary["method"] == method and summary["final_return"] is not None
    assert len(calls) == 1 and calls[0] > 0


def test_a_new_method_is_one_registry_row_and_one_function(tmp_path, monkeypatch):
    """Issue 39: an offline method and an adversarial method, each one ``Method`` row and one function written
    here (no other file of the library touched): ``uidil.train`` and ``uid train`` train both end to end under the
    fast preset, ``uid methods`` lists them, and the settings check knows what each reads (a field its row reads is
    taken, a field it does not read is refused, naming the methods that do)."""
    import json

    from typer.testing import CliRunner

    import uidil
    from uidil.algorithms.bc import fit_bc
    from uidil.algorithms.method_types import Method
    from uidil.algorithms.methods import METHODS
    from uidil.cli import app
    from uidil.cli_config import option_name
    from uidil.envs.toy import TASK_ID
    from uidil.errors import UidError
    from uidil.nets import NumpyActor

    fitted = []

    def fit_first_half(job):
        """The offline method's one function: BC on the first half of the pairs, evaluated once at the end."""
        half = len(job.obs) // 2
        policy = job.make_policy()
        info = fit_bc(policy, job.obs[:half], job.act[:half], steps=job.cfg.bc_steps, seed=job.cfg.seed)
        state = {"policy": policy.state_dict()}
        job.evaluate(job.cfg.bc_steps, NumpyActor(policy), info, state, final=True)
        fitted.append(half)
        return state

    def least_squares_loss(cfg):
        """The adversarial method's one function: LSGAN's discriminator loss, targets +1 for demonstrations and
        -1 for the agent (Mao et al. 2017), on the logits."""

        def loss(logits_demo, logits_agent, w_demo=None):
            # E_e[(D - 1)^2] + E_theta[(D + 1)^2]
            total = ((logits_demo - 1) ** 2).mean() + ((logits_agent + 1) ** 2).mean()
            return total, {"loss": float(total.detach())}

        return loss

    rows = {
        "bc-first-half": Method(
            "bc-first-half", "BC on the first half of the pairs", "this test", None, None, family="offline",
            fit=fit_first_half, reads=("bc_steps",),
        ),
        "ls-gail": Method(
            "ls-gail", "GAIL with a least-squares discriminator", "this test", least_squares_loss,
            lambda cfg: lambda logits: logits,
        ),
    }  # fmt: skip
    for name, row in rows.items():
        monkeypatch.setitem(METHODS, name, row)
    demos = Path(toy_run(tmp_path, "gail").demos)  # the toy task's demonstrations: an expert and a noisy source
    listed = CliRunner().invoke(app, ["methods"], env={"COLUMNS": "250"})
    assert listed.exit_code == 0 and "bc-first-half" in listed.output and "ls-gail" in listed.output
    cases = {  # method: (a setting its row reads, a setting it does not read, a method that reads that one)
        "bc-first-half": (("bc_steps", 50), ("divergence", "kl"), "uid-f"),
        "ls-gail": (("disc_updates", 3), ("bc_steps", 50), "bc"),
    }
    for name, ((reads, value), (foreign, other), reader) in cases.items():
        # the Python API
        common = dict(method=name, task=TASK_ID, demos=str(demos), preset="fast")
        summary = uidil.train(uidil.TrainConfig(out=str(tmp_path / f"api-{name}"), **{reads: value}, **common))
        assert summary["method"] == name and summary["final_return"] is not None
        assert summary["settings"][reads] == value and foreign not in summary["settings"]
        with pytest.raises(UidError, match=f"does not read it; it is read by .*{reader}"):
            uidil.train(uidil.TrainConfig(out=str(tmp_path / "no"), **{foreign: other}, **common))
        # the command line
        train = ["train", "--method", name, "--demos", str(demos), "--preset", "fast", "--quiet"]
        res = CliRunner().invoke(app, [*train, "--out", str(tmp_path / f"cli-{name}"), option_name(reads), str(value)])
        assert res.exit_code == 0, res.output
        assert json.loads((tmp_path / f"cli-{name}" / "summary.json").read_text())["settings"][reads] == value
        res = CliRunner().invoke(app, [*train, "--out", str(tmp_path / "no"), option_name(foreign), str(other)])
        assert res.exit_code != 0 and "does not read it; it is read by" in res.output
    assert not (tmp_path / "no").exists()
    assert len(fitted) == 2 and all(h > 0 for h in fitted)  # the API's run and the command line's
    metrics = [json.loads(x) for x in (tmp_path / "api-ls-gail" / "metrics.jsonl").read_text().splitlines()]
    assert {"disc/loss", "disc/acc_demo", "disc/p_demo/expert", "disc/p_demo/noisy"} <= set(metrics[-1])


def test_init_policy_bc_starts_the_policy_as_a_clone_on_a_mujoco_task(d2_demos, tmp_path):
    """--init-policy bc: the first evaluation (before any policy update) is a clone's, far above a random
    policy's on HalfCheetah; the std starts where it would; an offline method or RL refuses the option."""
    import json

    import torch

    from uidil.algorithms.online import OnlineTrainer, init_policy_by_bc
    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig
    from uidil.data import build_training_set, load
    from uidil.errors import UidError
    from uidil.nets import GaussianPolicy

    demos = build_training_set(load(d2_demos), "authors").without_labels()
    cfg = TrainConfig.from_preset("fast", method="gail", init_policy="bc", bc_steps=2000)
    policy = GaussianPolicy(demos.obs_dim, demos.act_dim, cfg.hidden, cfg.log_std_init)
    fresh = GaussianPolicy(demos.obs_dim, demos.act_dim, cfg.hidden, cfg.log_std_init)
    m = init_policy_by_bc(policy, demos, cfg, -1.0, 1.0)
    obs = torch.as_tensor(demos.observations)
    act = torch.as_tensor(np.clip(demos.actions, -1, 1))
    with torch.no_grad():
        err = ((policy(obs)[0] - act) ** 2).sum(-1).mean()
        err_fresh = ((fresh(obs)[0] - act) ** 2).sum(-1).mean()
    assert err < 0.5 * err_fresh and m["init/val_mse"] > 0
    assert torch.equal(policy.log_std.detach(), fresh.log_std.detach())  # the std as without
    trainer = OnlineTrainer(cfg, None, demos)
    assert "init/val_mse" in trainer.evaluation_metrics()
    out = tmp_path / "g"
    summary = train_run(
        TrainConfig.from_preset("fast", method="gail", init_policy="bc", demos=str(d2_demos), out=str(out)),
        progress=False,
    )
    assert summary["settings"]["init_policy"] == "bc"
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert "init/val_mse" in rows[0]
    # analysis.clone_error measures a run's policy on the pairs the clone was held out on: for the clone the run
    # started from (the same seed's clone, put in a copy's checkpoint) it is the run's init/val_mse; training moved it
    import shutil

    from uidil.algorithms.run import validate
    from uidil.analysis import clone_error, read_config

    run_cfg = TrainConfig.from_dict(read_config(out))
    labelled, run_demos, _ = validate(run_cfg)
    start = OnlineTrainer(run_cfg, labelled, run_demos)
    assert start.init_metrics["init/val_mse"] == pytest.approx(rows[0]["init/val_mse"], rel=1e-6)
    copy = tmp_path / "g-start"
    shutil.copytree(out, copy)
    from uidil.fileio import load_torch_data

    state = load_torch_data(copy / "checkpoints" / "latest.pt")
    torch.save({**state, "policy": start.policy.state_dict()}, copy / "checkpoints" / "latest.pt")
    assert clone_error(copy) == pytest.approx(rows[0]["init/val_mse"], rel=1e-5)
    assert clone_error(out) != pytest.approx(rows[0]["init/val_mse"], rel=1e-3)
    for method in ("bc", "rl"):
        with pytest.raises(UidError, match="init-policy bc"):
            train_run(
                TrainConfig.from_preset(
                    "fast", method=method, init_policy="bc", demos=str(d2_demos), out=str(tmp_path / method)
                ),
                progress=False,
            )


def test_disc_obs_shows_the_discriminator_only_the_chosen_columns(d2_demos, tmp_path):
    import torch

    from uidil.algorithms.pairs import obs_columns
    from uidil.algorithms.run import train_run
    from uidil.algorithms.scoring import score
    from uidil.config import TrainConfig
    from uidil.data import load
    from uidil.errors import UidError

    assert list(obs_columns("0:3, 5, -2:", 10)) == [0, 1, 2, 5, 8, 9]
    assert obs_columns("", 10) is None
    for bad, message in (("12", "outside"), ("a:b", "indices and slices"), ("5:5", "selects no")):
        with pytest.raises(UidError, match=message):
            obs_columns(bad, 10)
    out = tmp_path / "g"
    summary = train_run(
        TrainConfig.from_preset("fast", method="gail", disc_obs="0:5", demos=str(d2_demos), out=str(out)),
        progress=False,
    )
    assert summary["settings"]["disc_obs"] == "0:5"
    state = torch.load(out / "checkpoints" / "latest.pt", weights_only=False)
    assert state["disc"]["norm.mean"].shape[0] == 5 + 6  # 5 observation columns and HalfCheetah's 6 actions
    s = score(load(d2_demos), "discriminator", run=out)  # read back with the run's columns
    assert np.isfinite(s.transition).all()
    with pytest.raises(UidError, match="outside the 17"):
        train_run(
            TrainConfig.from_preset(
                "fast", method="gail", disc_obs="0,17", demos=str(d2_demos), out=str(tmp_path / "bad")
            ),
            progress=False,
        )
    assert not (tmp_path / "bad").exists()
