"""Mixture proportion estimation: how much of an unlabeled set is like a labelled class.

Best Bin Estimation (BBE; Garg, Wu, Smola, Balakrishnan, Lipton, NeurIPS 2021, "Mixture Proportion
Estimation and PU Learning: A Modern Approach", Algorithm 1). With a classifier's scores z (higher: more
like the labelled class P) on held-out samples of P (n_p of them) and of the unlabeled mixture
U = kappa P + (1 - kappa) N, let q_p(c) and q_u(c) be the shares of each with z >= c. For any c,
q_u(c) / q_p(c) >= kappa (N puts mass >= 0 above c), with equality in the "top bin" where only P has mass.
BBE takes

    c_hat = argmin_c [ q_u(c) / q_p(c) + (1 + gamma) / q_p(c) * (sqrt(log(4/delta) / (2 n_p))
                                                                 + sqrt(log(4/delta) / (2 n_u))) ]
    kappa_hat = q_u(c_hat) / q_p(c_hat),

the bound's second term keeping the estimate off thin top bins. In UID the labelled class is the agent
(prior alpha) and the unlabeled set the demonstrations: alpha is the share of the demonstrations the agent
already matches (``--alpha auto``: docs/methods/uid-gail.md).
"""

from __future__ import annotations

import math

import numpy as np

from uidil.errors import UidError


def bbe(scores_labelled: np.ndarray, scores_unlabeled: np.ndarray, delta: float = 0.1, gamma: float = 0.01) -> float:
    """BBE's estimate of the labelled class's share of the unlabeled set, in [0, 1].

    ``scores_labelled`` [n_p], ``scores_unlabeled`` [n_u]: a classifier's scores (higher: more like the
    labelled class) on held-out samples of each; ``delta``, ``gamma``: the bound's confidence and slack
    (the paper's 0.1 and 0.01)."""
    p = np.asarray(scores_labelled, np.float64).reshape(-1)
    u = np.asarray(scores_unlabeled, np.float64).reshape(-1)
    if p.size == 0 or u.size == 0:
        raise UidError(f"BBE needs scores of both sets, got {p.size} labelled and {u.size} unlabeled")
    if not (np.isfinite(p).all() and np.isfinite(u).all()):
        raise UidError("BBE's scores must be finite")
    if not (0 < delta < 1) or gamma < 0:
        raise UidError(f"BBE needs 0 < delta < 1 and gamma >= 0, got {delta}, {gamma}")
    cuts = np.unique(p)  # every labelled score is a candidate threshold (q_p > 0 at each)
    q_p = 1.0 - np.searchsorted(np.sort(p), cuts, side="left") / p.size
    q_u = 1.0 - np.searchsorted(np.sort(u), cuts, side="left") / u.size
    slack = math.sqrt(math.log(4 / delta) / (2 * p.size)) + math.sqrt(math.log(4 / delta) / (2 * u.size))
    bound = q_u / q_p + (1 + gamma) * slack / q_p
    best = int(np.argmin(bound))
    return float(min(1.0, q_u[best] / q_p[best]))
