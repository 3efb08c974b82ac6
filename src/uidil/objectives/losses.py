"""Discriminator losses as small pure functions.

A *logit loss* maps ``(logits_demo [Bd], logits_agent [Ba], w_demo [Bd] | None)`` to
``(loss, metrics)``, where the loss is what the optimiser minimises and the logits follow the
convention ``logits_demo_is_high`` (D = sigmoid(logit) is the probability of "demonstration"). An
*objective* takes the discriminator and the input batches; ``on_logits`` lifts a logit loss to an
objective, and ``with_gradient_penalty`` wraps any objective.

A method whose loss needs more than the two batches declares :class:`ExtraInputs` (built once before
training, e.g. IC-GAIL's labelled confidence subset); the training loop samples an
:class:`ExtraBatch` from them for every discriminator update and the objective hands it to the loss
as keyword arguments: ``logits_extra`` (the discriminator's logits on the extra pairs) and the named
per-row values and constants. A new loss is one function here and one row in
:data:`uidil.algorithms.methods.METHODS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, cast

import numpy as np
import torch
from torch import Tensor, nn

from uidil.errors import UidError, unknown_name
from uidil.objectives.fdiv import FDivergence, get_divergence

Metrics = dict[str, float]
#: ``(logits_demo [Bd], logits_agent [Ba], w_demo [Bd] | None, **extra) -> (loss, metrics)``
LogitLoss = Callable[..., tuple[Tensor, Metrics]]

CORRECTIONS = ("none", "clip", "nnpu")


@dataclass(frozen=True)
class ExtraBatch:
    """One discriminator update's method-specific inputs.

    - ``x`` [Bx, d]: pairs the discriminator scores besides the demonstration and agent batches; the
      loss receives their logits as ``logits_extra`` [Bx] (None: no extra pairs);
    - ``kwargs``: further keyword arguments of the loss (per-row values [Bx] of the extra pairs, and
      constants).
    """

    x: Tensor | None
    kwargs: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ExtraInputs:
    """Method-specific inputs of a discriminator loss, built once before training by a pure function
    of the labelled training set (IC-GAIL: the confidence-labelled subset and its prior).

    - ``x`` [n, d]: pairs in the discriminator's input space, sampled with replacement for every update;
    - ``per_row``: values [n] sampled with the same rows (IC-GAIL: ``confidence``);
    - ``constants``: passed to the loss as they are (IC-GAIL: ``prior``);
    - ``metrics``: logged with every evaluation (not fed to training);
    - ``demo_rows``: values [N] per *demonstration* row, passed with the rows of each update's
      demonstration batch (RIL-Co: which half of the split a demonstration is in);
    - ``batch_factor``: extra rows drawn per demonstration row of an update (RIL-Co: 5 candidates);
    - ``negative_share``: the share of the loss's negative class these pairs stand for (uid-ref's
      reference: the rest is the agent), which an estimate of the class prior must sample too; 0: none.
    """

    x: Tensor
    per_row: dict[str, Tensor] = field(default_factory=dict)
    constants: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    demo_rows: dict[str, Tensor] = field(default_factory=dict)
    batch_factor: int = 1
    negative_share: float = 0.0

    def __post_init__(self) -> None:
        for name, v in self.per_row.items():
            if v.shape[:1] != self.x.shape[:1]:
                raise UidError(f"extra input {name!r} has {v.shape[0]} rows, x has {self.x.shape[0]}")
        if len(self.x) == 0:
            raise UidError("a method's extra inputs hold no pairs")

    def sample(self, rng: np.random.Generator, n: int, demo_idx: Tensor | None = None) -> ExtraBatch:
        """``n * batch_factor`` rows drawn uniformly with replacement by ``rng`` (the loop's generator), with
        the ``demo_rows`` values of the demonstration batch's rows ``demo_idx`` [n]."""
        j = torch.as_tensor(rng.integers(0, len(self.x), n * self.batch_factor), device=self.x.device)
        rows = {} if demo_idx is None else {k: v[demo_idx] for k, v in self.demo_rows.items()}
        return ExtraBatch(self.x[j], {**{k: v[j] for k, v in self.per_row.items()}, **rows, **self.constants})


class Objective(Protocol):
    def __call__(
        self,
        disc: nn.Module,
        x_demo: Tensor,
        x_agent: Tensor,
        w_demo: Tensor | None = None,
        extra: ExtraBatch | None = None,
    ) -> tuple[Tensor, Metrics]: ...


def wmean(x: Tensor, w: Tensor | None = None) -> Tensor:
    """E[x], or the weighted mean sum(w x) / sum(w) when per-sample weights are given."""
    return x.mean() if w is None else (w * x).sum() / w.sum()


def fgan_loss(divergence: str | FDivergence = "js") -> LogitLoss:
    """The f-GAN / f-GAIL discriminator loss: minimise -(E_e[T] - E_theta[f*(T)]), T = g_f(logit)."""
    f = get_divergence(divergence)

    def loss(logits_demo: Tensor, logits_agent: Tensor, w_demo: Tensor | None = None) -> tuple[Tensor, Metrics]:
        # -E_e[T]; for js: -E_e[log D] = E_e[softplus(-z)]  (weighted: 2IWIL, WGAIL)
        demo_term = -wmean(f.T(logits_demo), w_demo)
        # E_theta[f*(T)]; for js: -E_theta[log(1 - D)] = E_theta[softplus(z)]
        agent_term = f.f_star_T(logits_agent).mean()
        total = demo_term + agent_term
        return total, {
            "loss": float(total.detach()),
            "demo_term": float(demo_term.detach()),
            "agent_term": float(agent_term.detach()),
        }

    return loss


def gail_loss() -> LogitLoss:
    """GAIL (Ho & Ermon 2016): binary cross-entropy, demonstrations labelled 1, agent 0 (the js row)."""
    return fgan_loss("js")


def uid_loss(
    alpha: float, correction: str = "nnpu", divergence: str | FDivergence = "js", reference_share: float = 0.0
) -> LogitLoss:
    """UID for an f-divergence (paper Theorem 1; eq. 8 for ``js``), as a loss to minimise.

    The discriminator maximises  min{0, E_e[T] - alpha E_theta[T]} - alpha E_theta[f*(T)],
    with T = g_f(logit). Call B = E_e[T] - alpha E_theta[T] the *bracket*; it estimates
    (1 - alpha) E_eps[T], the residual (good) part of the demonstrations, so it has the sign of T:
    <= 0 for js and reverse-kl (min{0, B} as printed), >= 0 for a bounded critic (max{0, B}).

    ``correction`` says what to do with the bracket:
      - ``none``: the plain unbiased PU risk, -B + alpha E_theta[f*(T)] (the UID authors' default);
      - ``clip``: the bracket clipped to its sign (eq. 8's min{0, B} for js); when B has the wrong sign
        only the agent term has a gradient;
      - ``nnpu``: Kiryo et al. (2017) non-negative PU: when B has the wrong sign, the step is a gradient
        step on the bracket alone, towards its sign (for js: minimise B), otherwise as ``none``. For a
        bounded critic this is exactly the branch order of the UID authors' UID-WAIL.
    ``clip`` and ``nnpu`` need a divergence whose T has a known sign (``FDivergence.sign``); for the
    others (kl, pearson, squared-hellinger, tv, an unbounded critic) they are refused.
    The reported ``loss`` metric is always the clipped value.

    ``reference_share`` r > 0 (uid-ref): the negative class is the mixture (1 - r) agent + r reference,
    every E_theta above becoming (1 - r) E_theta + r E_ref over the reference pairs' logits
    ``logits_extra``, so that the demonstrations' residual is what neither the agent nor the reference
    explains. r = 0 is UID as printed.
    """
    check_alpha(alpha)
    check_alpha(reference_share, "the reference's share of the negative class", "uid-ref: --ref-share")
    if correction not in CORRECTIONS:
        raise unknown_name("correction", correction, CORRECTIONS)
    f = get_divergence(divergence)
    sign = f.sign
    if correction != "none" and sign == 0:
        raise UidError(
            f"--correction {correction} enforces the sign of UID's bracket, but T of the {f.name!r} "
            f"divergence has no fixed sign; use --correction none (or a divergence with a signed T: "
            f"js, reverse-kl, or a bounded critic)"
        )

    r = float(reference_share)

    def negatives(values_agent: Tensor, values_ref: Tensor | None) -> Tensor:
        # E over the negative class: E_theta, or (1 - r) E_theta + r E_ref
        if r == 0.0:
            return values_agent.mean()
        if values_ref is None:
            raise UidError("uid-ref's loss needs the reference pairs' logits (logits_extra)")
        return (1 - r) * values_agent.mean() + r * values_ref.mean()

    def loss(
        logits_demo: Tensor, logits_agent: Tensor, w_demo: Tensor | None = None, logits_extra: Tensor | None = None
    ) -> tuple[Tensor, Metrics]:
        t_demo = f.T(logits_demo)
        ref = logits_extra if r > 0 else None
        # B = E_e[T] - alpha E_theta[T]
        bracket = wmean(t_demo, w_demo) - alpha * negatives(f.T(logits_agent), None if ref is None else f.T(ref))
        # alpha E_theta[f*(T)]   (for js: -alpha E_theta[log(1 - D)])
        agent_term = alpha * negatives(f.f_star_T(logits_agent), None if ref is None else f.f_star_T(ref))
        s = float(sign or -1)
        # the bracket clipped to its sign: min{0, B} for js (s = -1), max{0, B} for a bounded critic
        clipped = -s * torch.clamp(s * bracket, min=0.0) + agent_term
        wrong_sign = bool(s * bracket.detach() < 0)
        if correction == "none":
            total = -bracket + agent_term
        elif correction == "clip":
            total = clipped
        else:  # nnpu: a step on the bracket alone, towards its sign
            total = -s * bracket if wrong_sign else -bracket + agent_term
        return total, {
            "loss": float(clipped.detach()),
            "bracket": float(bracket.detach()),
            "agent_term": float(agent_term.detach()),
            "bracket_positive": float(bracket.detach() > 0),
            "bracket_wrong_sign": float(wrong_sign),
        }

    return loss


def swap_roles(loss: LogitLoss) -> LogitLoss:
    """Exchange which batch is labelled: the loss sees the agent as its unlabeled set and the
    demonstrations as its labelled class, with logits negated (so "demonstration" stays high).

    PU-GAIL (Xu & Denil 2021) is ``swap_roles(uid_loss(eta))``: demonstrations are the positive,
    labelled class with prior eta, agent samples the unlabeled set, and the non-negative risk
    eta E_e[-log D] + max{0, E_theta[-log(1 - D)] - eta E_e[-log(1 - D)]}.
    """

    def swapped(logits_demo: Tensor, logits_agent: Tensor, w_demo: Tensor | None = None) -> tuple[Tensor, Metrics]:
        if w_demo is not None:
            raise UidError("demonstration weights are not supported by a role-swapped loss")
        return loss(-logits_agent, -logits_demo)

    return swapped


def pu_gail_loss(eta: float = 0.5, correction: str = "nnpu") -> LogitLoss:
    """PU-GAIL's discriminator loss (Xu & Denil, "Positive-unlabeled reward learning", 2021)."""
    return swap_roles(uid_loss(eta, correction, "js"))


def uid_wail_authors_loss(alpha: float, bound: float = 5.0) -> LogitLoss:
    """UID-WAIL as the UID authors' code computes it (NOTES.md section 5.2): the critic is bounded,
    r = bound * sigmoid(f), and the branches are the reverse of a literal reading of eq. 10: the full
    objective B - alpha E_theta[r] when B = E_e[r] - alpha E_theta[r] >= 0, only the bracket B otherwise."""
    check_alpha(alpha)

    def loss(logits_demo: Tensor, logits_agent: Tensor, w_demo: Tensor | None = None) -> tuple[Tensor, Metrics]:
        r_demo, r_agent = bound * torch.sigmoid(logits_demo), bound * torch.sigmoid(logits_agent)
        # B = E_e[r] - alpha E_theta[r]
        bracket = wmean(r_demo, w_demo) - alpha * r_agent.mean()
        # alpha E_theta[r]
        agent_term = alpha * r_agent.mean()
        positive = bool(bracket.detach() >= 0)
        total = -(bracket - agent_term) if positive else -bracket
        return total, {
            "loss": float(total.detach()),
            "bracket": float(bracket.detach()),
            "agent_term": float(agent_term.detach()),
            "bracket_positive": float(positive),
        }

    return loss


def check_alpha(
    alpha: float, name: str = "alpha", meaning: str = "the share of the demonstrations the agent already matches"
) -> None:
    if not (0.0 <= float(alpha) <= 1.0) or alpha != alpha:
        raise UidError(f"{name} must be in [0, 1] ({meaning}), got {alpha}")


def on_logits(loss: LogitLoss) -> Objective:
    """Lift a logit loss to an objective on (discriminator, demonstration inputs, agent inputs, and
    the method's extra batch). One forward pass scores ``[extra.x, x_demo, x_agent]``. (A method with
    several discriminator heads lifts its loss itself: ``Method.lift``.)"""

    def objective(
        disc: nn.Module, x_demo: Tensor, x_agent: Tensor, w_demo: Tensor | None = None, extra: ExtraBatch | None = None
    ) -> tuple[Tensor, Metrics]:
        kwargs: dict[str, Any] = {} if extra is None else dict(extra.kwargs)
        if extra is not None and extra.x is not None:
            n = len(extra.x)
            logits = disc(torch.cat([extra.x, x_demo, x_agent]))
            kwargs["logits_extra"], logits = logits[:n], logits[n:]
        else:
            logits = disc(torch.cat([x_demo, x_agent]))
        logits_demo, logits_agent = logits[: len(x_demo)], logits[len(x_demo) :]
        total, metrics = loss(logits_demo, logits_agent, w_demo, **kwargs)
        with torch.no_grad():
            metrics["acc_demo"] = float((logits_demo > 0).float().mean())
            metrics["acc_agent"] = float((logits_agent < 0).float().mean())
        return total, metrics

    return objective


def penalty_pairs(x_demo: Tensor, x_agent: Tensor, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
    """The pairs whose connecting lines the gradient penalty samples: every demonstration row with an
    agent row drawn at random without replacement, anew at each call (as the UID authors do). The
    agent batch is time-major, so its first rows would be the same first time steps in every update."""
    n = min(len(x_demo), len(x_agent))
    rows = torch.randperm(len(x_agent), generator=generator)[:n].to(x_agent.device)
    return x_demo[:n], x_agent[rows]


def gradient_penalty(
    disc: nn.Module, x_demo: Tensor, x_agent: Tensor, target: float = 1.0, generator: torch.Generator | None = None
) -> Tensor:
    """E_xhat[(||grad_x disc(xhat)|| - target)^2], xhat uniform on lines between paired samples
    (Gulrajani et al. 2017); summed over the heads of a discriminator with several (each its own network)."""
    x_demo, x_agent = penalty_pairs(x_demo, x_agent, generator)
    u = torch.rand(len(x_demo), 1, generator=generator).to(x_demo.device)
    xhat = (u * x_demo + (1 - u) * x_agent).requires_grad_(True)
    heads = getattr(disc, "heads", 1)
    if heads == 1:
        (grad,) = torch.autograd.grad(disc(xhat).sum(), xhat, create_graph=True)
        return (grad.norm(dim=1) - target).pow(2).mean()
    # one copy of the points per head, all heads' input gradients in one backward pass
    xs = [xhat] + [xhat.detach().clone().requires_grad_(True) for _ in range(heads - 1)]
    outs = disc.each_head(xs)  # type: ignore[operator]
    # the sums are Tensors, not sum()'s start 0: xs holds xhat at least, so outs and grads are not empty
    grads = torch.autograd.grad(cast(Tensor, sum(o.sum() for o in outs)), xs, create_graph=True)
    return cast(Tensor, sum((g.norm(dim=1) - target).pow(2).mean() for g in grads))


def with_gradient_penalty(objective: Objective, weight: float = 10.0, target: float = 1.0) -> Objective:
    """Add ``weight * gradient_penalty`` to any objective (the UID authors use weight 10, target 1)."""
    if weight < 0:
        raise UidError(f"gradient penalty weight must be >= 0, got {weight}")

    def wrapped(
        disc: nn.Module, x_demo: Tensor, x_agent: Tensor, w_demo: Tensor | None = None, extra: ExtraBatch | None = None
    ) -> tuple[Tensor, Metrics]:
        total, metrics = objective(disc, x_demo, x_agent, w_demo, extra)
        # the penalty is on lines between demonstration and agent pairs (the extra pairs are not in it)
        gp = gradient_penalty(disc, x_demo, x_agent, target)
        metrics["grad_penalty"] = float(gp.detach())
        return total + weight * gp, metrics

    return wrapped
