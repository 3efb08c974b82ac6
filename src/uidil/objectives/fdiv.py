"""f-divergences in variational form (Nowozin et al. 2016, Table 2), the table behind UID's Theorem 1.

For a divergence f, the discriminator's raw output v (a logit) is mapped by an output activation
T = g_f(v) into the domain of the convex conjugate f*; the variational bound is
D_f(P || Q) >= E_P[T] - E_Q[f*(T)]. The policy, which minimises the bound, is rewarded with
f*(T(s, a)) on its own samples.

For Jensen-Shannon in its GAN form, T = log D with D = sigmoid(v), and f*(T) = -log(1 - e^T) =
-log(1 - D): UID-GAIL and GAIL are the ``js`` row of this table, not separate code.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor

from uidil.errors import unknown_name


@dataclass(frozen=True)
class FDivergence:
    name: str
    #: output activation g_f: logit v -> T, the variational function.
    activation: Callable[[Tensor], Tensor]
    #: convex conjugate f*(T), written in terms of the logit v for numerical stability.
    conjugate_of_logit: Callable[[Tensor], Tensor]
    description: str
    #: the sign T always has: -1 (T <= 0: js, reverse-kl), +1 (T >= 0: a bounded critic) or 0 (either).
    #: UID's bracket E_e[T] - alpha E_theta[T] estimates (1 - alpha) E_eps[T], so it has this sign too,
    #: and the non-negative corrections (clip, nnpu) enforce it; with sign 0 they have nothing to enforce.
    sign: int = 0

    def T(self, v: Tensor) -> Tensor:
        return self.activation(v)

    def f_star_T(self, v: Tensor) -> Tensor:
        """f*(g_f(v))."""
        return self.conjugate_of_logit(v)

    def reward(self, v: Tensor) -> Tensor:
        """Policy reward f*(T(s, a)); for js this is -log(1 - D) = softplus(v)."""
        return self.conjugate_of_logit(v)


DIVERGENCES: dict[str, FDivergence] = {
    # T = log D = -softplus(-v);  f*(T) = -log(1 - e^T) = -log(1 - D) = softplus(v)
    "js": FDivergence(
        "js", lambda v: -F.softplus(-v), lambda v: F.softplus(v), "Jensen-Shannon, GAN form (GAIL, UID-GAIL)", sign=-1
    ),
    # T = v;  f*(T) = exp(T - 1)
    "kl": FDivergence("kl", lambda v: v, lambda v: torch.exp(v - 1.0), "Kullback-Leibler"),
    # T = -exp(-v);  f*(T) = -1 - log(-T) = -1 + v
    "reverse-kl": FDivergence(
        "reverse-kl", lambda v: -torch.exp(-v), lambda v: v - 1.0, "reverse Kullback-Leibler", sign=-1
    ),
    # T = v;  f*(T) = T^2 / 4 + T
    "pearson": FDivergence("pearson", lambda v: v, lambda v: 0.25 * v * v + v, "Pearson chi-squared"),
    # T = 1 - exp(-v);  f*(T) = T / (1 - T) = exp(v) - 1
    "squared-hellinger": FDivergence(
        "squared-hellinger", lambda v: 1.0 - torch.exp(-v), lambda v: torch.exp(v) - 1.0, "squared Hellinger"
    ),
    # T = v;  f*(T) = T: total variation's conjugate with an unbounded critic kept 1-Lipschitz by a
    # gradient penalty (WGAN, WAIL, UID-WAIL eq. 10); only meaningful with the penalty.
    "wasserstein": FDivergence(
        "wasserstein",
        lambda v: v,
        lambda v: v,
        "Wasserstein-1 / total variation with a Lipschitz critic (WAIL, UID-WAIL)",
    ),
    # T = tanh(v) / 2;  f*(T) = T
    "tv": FDivergence("tv", lambda v: 0.5 * torch.tanh(v), lambda v: 0.5 * torch.tanh(v), "total variation"),
}


def bounded_critic(bound: float = 5.0) -> FDivergence:
    """A Wasserstein / total-variation critic bounded to (0, bound): T = bound * sigmoid(v), f*(T) = T,
    reward T (the UID authors' r = 5 sigmoid(f)). UID's eq. 10 with an unbounded critic changes by
    (1 - 2 alpha) c when the critic is shifted by c, and the gradient penalty does not resist a shift,
    so for alpha != 0.5 the critic runs off to minus infinity; a bounded critic cannot."""
    if not bound > 0:
        raise ValueError(f"the critic's bound must be positive, got {bound}")
    return FDivergence(
        "wasserstein-bounded",
        lambda v: bound * torch.sigmoid(v),
        lambda v: bound * torch.sigmoid(v),
        f"Wasserstein / total variation with a critic bounded to (0, {bound:g})",
        sign=+1,
    )


def get_divergence(name: str | FDivergence) -> FDivergence:
    if isinstance(name, FDivergence):
        return name
    if name not in DIVERGENCES:
        raise unknown_name("divergence", name, DIVERGENCES)
    return DIVERGENCES[name]
