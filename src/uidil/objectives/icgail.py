"""Discriminator losses of 2IWIL and IC-GAIL (Wu, Charoenphakdee, Bao, Tangkaratt & Sugiyama,
"Imitation Learning from Imperfect Demonstration", ICML 2019) as small pure functions.

Convention as in :mod:`uidil.objectives.losses`: D = sigmoid(z) is the probability of
"demonstration", so -log D = softplus(-z) and -log(1 - D) = softplus(z). Wu et al. (and their code)
use the opposite labelling (their D is the probability of the agent side); the losses below are
theirs with D replaced by 1 - D. Equations and deviations: ``docs/methods/2iwil.md`` and
``docs/methods/ic-gail.md``. Confidence scores come from :mod:`uidil.algorithms.confidence`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch.nn.functional as F
from torch import Tensor

from uidil.errors import UidError

Metrics = dict[str, float]


def iwgail_loss(
    logits_demo: Tensor, logits_agent: Tensor, w_demo: Tensor | None = None, *, normalize: bool = True
) -> tuple[Tensor, Metrics]:
    """2IWIL's importance-weighted GAIL discriminator loss, to minimise:

        -E_e[w log D] / E_e[w]  -  E_theta[log(1 - D)]

    with w = r(x) / alpha the importance weights p_opt / p of the demonstrations (confidence over
    its mean; :func:`uidil.algorithms.confidence.importance_weights`). ``normalize`` (default)
    divides by the batch's sum of weights (a self-normalised estimate, the same as
    ``fgan_loss("js")`` with weights); ``normalize=False`` takes mean(w * -log D) as Wu et al.'s code
    does, which is unbiased when the weights were normalised to mean 1 over all demonstrations.
    ``w_demo=None`` is plain GAIL. Fits the project's logit-loss signature ``(demo, agent, w)``.
    """
    # -log D on demonstrations, -log(1 - D) on agent pairs
    nll_demo = F.softplus(-logits_demo)
    nll_agent = F.softplus(logits_agent)
    if w_demo is None:
        demo_term = nll_demo.mean()
        w_mean = 1.0
    else:
        w = w_demo.to(nll_demo.dtype)
        if w.shape != nll_demo.shape:
            raise UidError(f"w_demo {tuple(w.shape)} and logits_demo {tuple(nll_demo.shape)} differ in shape")
        if bool((w < 0).any()):
            raise UidError("importance weights must be >= 0")
        w_mean = float(w.detach().mean())
        if normalize:
            if w_mean <= 0:
                raise UidError("every importance weight in the batch is 0")
            # -sum(w log D) / sum(w)
            demo_term = (w * nll_demo).sum() / w.sum()
        else:
            # -mean(w log D)
            demo_term = (w * nll_demo).mean()
    # -E_theta[log(1 - D)]
    agent_term = nll_agent.mean()
    total = demo_term + agent_term
    return total, {
        "loss": float(total.detach()),
        "demo_term": float(demo_term.detach()),
        "agent_term": float(agent_term.detach()),
        "w_mean": w_mean,
    }


def icgail_loss(
    logits_conf_demo: Tensor,
    confidence: Tensor,
    logits_demo_all: Tensor,
    logits_agent: Tensor,
    prior: float,
    conf_mean: float | None = None,
) -> tuple[Tensor, Metrics]:
    """IC-GAIL's discriminator loss, to minimise (Wu et al. Section 4.2, in our labelling):

        -E_p[log D]  -  prior E_theta[log(1 - D)]  -  c E_q[(1 - r) log(1 - D)]

    The discriminator separates the demonstrations p = alpha p_opt + (1 - alpha) p_non from the
    mixture p' = alpha p_theta + (1 - alpha) p_non of the agent and the non-optimal demonstrations;
    (1 - alpha) E_non[f] = E_p[(1 - r) f] is estimated on the confidence-labelled demonstrations q.
    At the optimum p' = p, i.e. p_theta = p_opt.

    - ``logits_conf_demo`` [Bc] with ``confidence`` [Bc] in [0, 1]: the labelled demonstrations
      (the (1 - r) term);
    - ``logits_demo_all`` [Bd]: demonstrations for E_p (Wu et al.'s code uses the unlabelled ones);
    - ``logits_agent`` [Ba]: agent pairs;
    - ``prior``: alpha, the weight of the agent in p' and in the paper the share of optimal
      demonstrations E_p[r] (see :func:`icgail_prior`);
    - ``conf_mean``: None gives c = 1 (the paper's objective). Given, c = (1 - prior) / (1 - conf_mean)
      keeps p' a distribution when ``prior`` is not the mean confidence: the authors' code uses
      prior = max(mean r, 0.7) and conf_mean = mean r over all labelled demonstrations.
    """
    prior = float(prior)
    if not (0.0 <= prior <= 1.0):
        raise UidError(f"the IC-GAIL prior alpha must be in [0, 1], got {prior}")
    if logits_conf_demo.shape != confidence.shape:
        raise UidError(
            f"logits_conf_demo {tuple(logits_conf_demo.shape)} and confidence {tuple(confidence.shape)} differ in shape"
        )
    r = confidence.to(logits_conf_demo.dtype)
    if bool((r < 0).any()) or bool((r > 1).any()):
        raise UidError("confidence must be in [0, 1]")
    if conf_mean is None:
        scale = 1.0
    else:
        conf_mean = float(conf_mean)
        if not (0.0 <= conf_mean < 1.0):
            raise UidError(
                f"conf_mean must be in [0, 1) (all-optimal demonstrations leave no non-optimal part), got {conf_mean}"
            )
        scale = (1.0 - prior) / (1.0 - conf_mean)
    # -E_p[log D]: every demonstration is the "real" class
    demo_term = F.softplus(-logits_demo_all).mean()
    # -prior E_theta[log(1 - D)]: the agent's share of the mixture p'
    agent_term = prior * F.softplus(logits_agent).mean()
    # -c E_q[(1 - r) log(1 - D)]: the non-optimal demonstrations' share of p', via confidence
    conf_term = scale * ((1.0 - r) * F.softplus(logits_conf_demo)).mean()
    total = demo_term + agent_term + conf_term
    return total, {
        "loss": float(total.detach()),
        "demo_term": float(demo_term.detach()),
        "agent_term": float(agent_term.detach()),
        "conf_term": float(conf_term.detach()),
        "conf_scale": scale,
    }


def icgail_logit_loss() -> Callable[..., tuple[Tensor, Metrics]]:
    """:func:`icgail_loss` in the project's logit-loss form ``(logits_demo, logits_agent, w_demo, **extra)``.

    The confidence-labelled pairs are the method's extra inputs
    (:class:`uidil.objectives.losses.ExtraInputs`): the training loop samples a batch of them for
    every update and the loss receives their logits as ``logits_extra`` [Bc] with their
    ``confidence`` [Bc], and the constant ``prior`` (:func:`icgail_prior`). IC-GAIL takes no
    demonstration weights."""

    def loss(
        logits_demo: Tensor,
        logits_agent: Tensor,
        w_demo: Tensor | None = None,
        *,
        logits_extra: Tensor,
        confidence: Tensor,
        prior: float,
    ) -> tuple[Tensor, Metrics]:
        if w_demo is not None:
            raise UidError("IC-GAIL's loss takes no demonstration weights")
        return icgail_loss(logits_extra, confidence, logits_demo, logits_agent, prior)

    return loss


def icgail_prior(confidence: np.ndarray, lower_bound: float | None = None) -> float:
    """alpha for :func:`icgail_loss`: the mean confidence of the labelled demonstrations (the paper's
    class prior p(y = +1) = E_p[r]), raised to ``lower_bound`` when given (the authors' code uses
    ``max(mean r, 0.7)``, its ``--pbound``)."""
    r = np.asarray(confidence, dtype=np.float64)
    if r.size == 0 or not np.isfinite(r).all() or r.min() < 0 or r.max() > 1:
        raise UidError("confidence must be a non-empty array of values in [0, 1]")
    alpha = float(r.mean())
    if lower_bound is not None:
        if not (0.0 <= lower_bound <= 1.0):
            raise UidError(f"lower_bound must be in [0, 1], got {lower_bound}")
        alpha = max(alpha, float(lower_bound))
    return alpha


def icgail_reward(logits: Tensor) -> Tensor:
    """The policy's reward in IC-GAIL (and 2IWIL): -log(1 - D(s, a)) = softplus(z), as in GAIL.

    Wu et al.'s code rewards -log D'(s, a) with D' their probability of the agent mixture, which is
    1 - D here; it equals ``get_divergence("js").reward``."""
    return F.softplus(logits)
