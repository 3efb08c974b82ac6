"""RIL-Co (Tangkaratt, Charoenphakdee & Sugiyama, AISTATS 2021): robust imitation by a classification
risk with a *symmetric* loss and co-pseudo-labelling, without labels.

A symmetric loss satisfies l(z) + l(-z) = constant, so the risk of telling the (noisy) demonstrations
from the agent has the same minimiser as the risk of telling the optimal part from the agent when
the noise is in the demonstrations' labels (the paper's Theorem 1). Two classifiers g_1, g_2 are
trained on the two halves D_1, D_2 of a random split of the demonstrations; each takes as extra
negatives ("pseudo-labelled" as the agent's) the pairs of the *other* half that the *other* classifier
calls agent-like, so that the non-optimal demonstrations stop counting as positives:

    R_k = E_{D_k}[l(g_k)] + (1 - lambda) E_theta[l(-g_k)] + lambda E_{P_k}[l(-g_k)],
    P_k = the pairs of D_{3-k} with g_{3-k} < 0, the lowest first, at most one demonstration batch.

The policy's reward is l(-g_1) (the loss of calling the pair the agent's: high on demonstration-like
pairs). Every function here is pure; the heads are :class:`uidil.nets.Discriminator`'s.
:func:`ril_co_objective` lifts the loss to the discriminator (the method row's ``lift``).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import Tensor

from uidil.errors import UidError, unknown_name

SymmetricLoss = Callable[[Tensor], Tensor]


def normalised_logistic(z: Tensor) -> Tensor:
    """log sigma(z) / (log sigma(z) + log sigma(-z)): the logistic loss normalised to l(z) + l(-z) = 1."""
    a, b = F.logsigmoid(z), F.logsigmoid(-z)
    return a / (a + b)


def sigmoid_loss(z: Tensor) -> Tensor:
    """sigma(-z): l(z) + l(-z) = 1."""
    return torch.sigmoid(-z)


def unhinged_loss(z: Tensor) -> Tensor:
    """1 - z: l(z) + l(-z) = 2 (unbounded below: needs the gradient penalty)."""
    return 1.0 - z


def apl_loss(z: Tensor) -> Tensor:
    """The active-passive loss (Ma et al. 2020) the RIL-Co authors use: 0.5 normalised logistic + 0.5 sigmoid."""
    return 0.5 * normalised_logistic(z) + 0.5 * sigmoid_loss(z)


#: ``--ril-loss``: l(z) of a pair labelled positive (demonstration) with logit z; l(-z) for a negative one
SYMMETRIC_LOSSES: dict[str, SymmetricLoss] = {"apl": apl_loss, "sigmoid": sigmoid_loss, "unhinged": unhinged_loss}


def symmetric_loss(name: str) -> SymmetricLoss:
    if name not in SYMMETRIC_LOSSES:
        raise unknown_name("symmetric loss", name, SYMMETRIC_LOSSES)
    return SYMMETRIC_LOSSES[name]


def pseudo_negatives(z_other: Tensor, candidates: Tensor, limit: int) -> Tensor:
    """Indices of the pseudo-negatives among the candidate rows: those the other classifier scores
    below 0 (``z_other`` [Bx], detached), the lowest first, at most ``limit``; ``candidates`` [Bx] bool
    marks the rows of the other classifier's half."""
    idx = torch.nonzero(candidates & (z_other < 0)).squeeze(-1)
    order = torch.argsort(z_other[idx])[:limit]
    return idx[order]


def ril_co_loss(loss_name: str = "apl", prior: float = 0.5) -> Callable[..., tuple[Tensor, dict[str, float]]]:
    """RIL-Co's two risks R_1 + R_2 (module docstring) as a logit loss over a two-headed discriminator:
    ``logits_demo`` [Bd, 2], ``logits_agent`` [Ba, 2], ``half`` [Bd] (0 or 1: the half of the split each
    demonstration row is in), ``logits_pseudo`` (head k's logits [P_k] on its pseudo-negatives, chosen by
    :func:`pseudo_negatives`). Fewer than two pseudo-negatives: that classifier's negative term is the
    agent's alone (as the authors' code)."""
    ell = symmetric_loss(loss_name)
    if not 0.0 <= prior <= 1.0:
        raise UidError(f"--ril-prior is lambda, the pseudo-negatives' share in [0, 1], got {prior}")

    def loss(
        logits_demo: Tensor,
        logits_agent: Tensor,
        w_demo: Tensor | None = None,
        *,
        logits_pseudo: tuple[Tensor, Tensor],
        half: Tensor,
    ) -> tuple[Tensor, dict[str, float]]:
        if w_demo is not None:
            raise UidError("ril-co does not take demonstration weights")
        total = torch.zeros((), device=logits_agent.device)
        metrics: dict[str, float] = {}
        for k in (0, 1):
            own = half == k
            positive = ell(logits_demo[own, k]).mean() if bool(own.any()) else torch.zeros((), device=total.device)
            negative = ell(-logits_agent[:, k]).mean()
            if len(logits_pseudo[k]) > 1:
                negative = (1 - prior) * negative + prior * ell(-logits_pseudo[k]).mean()
            total = total + positive + negative
            metrics[f"pseudo_share_{k + 1}"] = float(len(logits_pseudo[k])) / max(1, len(logits_demo))
            metrics[f"risk_{k + 1}"] = float((positive + negative).detach())
        metrics["loss"] = float(total.detach())
        return total, metrics

    return loss


def ril_co_objective(loss: Callable[..., tuple[Tensor, dict[str, float]]]) -> Callable[..., tuple[Tensor, dict]]:
    """Lift :func:`ril_co_loss` to an objective on the two-headed discriminator (``Discriminator.all_heads``):
    the candidates ``extra.x`` are scored without gradients, each head's pseudo-negatives chosen by the other
    head among the other half's candidates (at most one demonstration batch), and one forward pass with
    gradients scores the demonstration and agent batches and the chosen rows only (as the authors' code:
    the candidates, five per demonstration pair, would otherwise triple the discriminator's work)."""

    def objective(
        disc, x_demo: Tensor, x_agent: Tensor, w_demo: Tensor | None = None, extra=None
    ) -> tuple[Tensor, dict[str, float]]:
        if extra is None or extra.x is None:
            raise UidError("ril-co's objective needs its pseudo-label candidates (the method's extra inputs)")
        half_extra = extra.kwargs["half_extra"]
        with torch.no_grad():
            scored = disc.all_heads(extra.x)
        chosen = [pseudo_negatives(scored[:, 1 - k], half_extra == 1 - k, len(x_demo)) for k in (0, 1)]
        sizes = [len(x_demo), len(x_agent), len(chosen[0]), len(chosen[1])]
        logits = disc.all_heads(torch.cat([x_demo, x_agent, extra.x[chosen[0]], extra.x[chosen[1]]]))
        ld, la, p0, p1 = torch.split(logits, sizes)
        total, metrics = loss(ld, la, w_demo, logits_pseudo=(p0[:, 0], p1[:, 1]), half=extra.kwargs["half"])
        with torch.no_grad():  # the first head's verdicts (the reward's)
            metrics["acc_demo"] = float((ld[:, 0] > 0).float().mean())
            metrics["acc_agent"] = float((la[:, 0] < 0).float().mean())
        return total, metrics

    return objective


def ril_co_reward(loss_name: str = "apl") -> Callable[[Tensor], Tensor]:
    """The policy's reward l(-z) of the first classifier's logit z (the authors' "saturating" reward)."""
    ell = symmetric_loss(loss_name)
    return lambda z: ell(-z)
