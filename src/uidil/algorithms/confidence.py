"""Confidence scores for 2IWIL and IC-GAIL (Wu, Charoenphakdee, Bao, Tangkaratt & Sugiyama,
"Imitation Learning from Imperfect Demonstration", ICML 2019).

Both methods assume the demonstrations are a mixture p = alpha p_opt + (1 - alpha) p_non and that a
*confidence* r(x) = p(y = +1 | x), the probability that the state-action pair x came from the
optimal policy, is known for a small labelled part of them. This module

- makes those labels, following the UID paper's protocol (:func:`label_confidence`, the one place
  these methods read demonstration quality);
- trains 2IWIL's semi-supervised confidence (SC) classifier that predicts r(x) on the unlabelled rest
  (:func:`semi_conf_risk`, :func:`fit_confidence_classifier`);
- puts the two together (:func:`confidence_weights`) and turns confidence into 2IWIL's importance
  weights r(x) / alpha (:func:`importance_weights`).

The discriminator losses that use the confidence are in :mod:`uidil.objectives.icgail`.
See ``docs/methods/2iwil.md`` and ``docs/methods/ic-gail.md`` for the equations and deviations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import cast

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from uidil.data.demos import UNLABELED, Demonstrations
from uidil.errors import UidError, unknown_name
from uidil.nets import FixedNorm, adam, mlp

UNLABELLED_SIDES = ("negative", "positive")
TRAINER_SIDES = ("auto", *UNLABELLED_SIDES)


# --- labels (reads hidden demonstration quality) ----------------------------------------------


def label_confidence(
    demos_labelled: Demonstrations, fraction: float = 0.2, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Label a random ``fraction`` of the transitions with a confidence score.

    !!! THIS FUNCTION READS HIDDEN LABELS (``source`` and ``rewards``): DEMONSTRATION QUALITY. !!!
    It is the ONLY function through which 2IWIL and IC-GAIL see demonstration quality, and it
    hands out quality for the labelled ``fraction`` only; everything downstream must learn the rest.

    Protocol (UID paper, appendix: "20% of demonstrations labelled with a confidence equal to their
    demonstrator's normalised return"):

    - **transitions, not episodes**, are sampled: ``floor(fraction * N)`` distinct rows chosen
      uniformly at random with ``numpy.random.default_rng(seed)`` (as Wu et al.'s code samples
      state-action pairs);
    - the confidence of a row is the *mean episode return of its source* (demonstrator), min-max
      normalised over the sources that have transitions, so the best source gets 1 and the worst 0.
      An episode counts for the source of its last row; a cut episode counts with the return it
      records. If every source has the same mean return (e.g. a single source), all get 1.

    Returns ``(labelled_idx [n_l] int64, confidence [n_l] float64 in [0, 1], unlabelled_idx [n_u]
    int64)``; both index arrays are sorted and together partition ``range(N)``.
    """
    if demos_labelled.rewards is None:
        raise UidError(
            "label_confidence needs demonstrations with rewards (hidden labels): "
            "pass the labelled set, not the copy from without_labels()"
        )
    if demos_labelled.source_names == (UNLABELED,):
        raise UidError(
            "label_confidence needs demonstrations labelled with their sources: these carry the "
            "single source 'unlabeled' (a without_labels() copy?)"
        )
    fraction = float(fraction)
    if not (0.0 < fraction <= 1.0):
        raise UidError(f"the labelled fraction must be in (0, 1], got {fraction}")
    n = demos_labelled.n
    n_l = int(math.floor(fraction * n + 1e-9))
    if n_l < 1:
        raise UidError(f"a fraction of {fraction} of {n} transitions labels none of them; raise the fraction")
    per_source = _source_confidence(demos_labelled)
    perm = np.random.default_rng(seed).permutation(n)
    labelled = np.sort(perm[:n_l]).astype(np.int64)
    unlabelled = np.sort(perm[n_l:]).astype(np.int64)
    source = cast(np.ndarray, demos_labelled.source)  # Demonstrations.__post_init__ always sets source
    return labelled, per_source[source[labelled]], unlabelled


def _source_confidence(demos: Demonstrations) -> np.ndarray:
    """Per source index: mean episode return, min-max normalised over used sources (NaN if unused)."""
    returns = demos.episode_returns()
    ep_src = demos.episode_sources()
    used = np.unique(cast(np.ndarray, demos.source))  # Demonstrations.__post_init__ always sets source
    mean = np.full(len(demos.source_names), np.nan)
    for s in used:
        r = returns[ep_src == s]
        if r.size == 0:
            raise UidError(
                f"source {demos.source_names[s]!r} has transitions but ends no episode, so its return is unknown"
            )
        mean[s] = r.mean()
    lo, hi = np.nanmin(mean), np.nanmax(mean)
    if hi - lo <= 1e-12 * max(1.0, abs(hi)):
        return np.where(np.isnan(mean), np.nan, 1.0)
    return (mean - lo) / (hi - lo)


# --- the semi-supervised confidence (SC) risk -------------------------------------------------


def semi_conf_risk(
    logits_labelled: Tensor,
    confidence: Tensor,
    logits_unlabelled: Tensor,
    beta: float,
    *,
    unlabelled_side: str = "negative",
    nonnegative: bool = True,
) -> Tensor:
    """Wu et al.'s semi-supervised confidence (SC) classification risk (Section 4.1; the equation
    numbers are in docs/methods/2iwil.md).

    With the logistic loss l(z) = log(1 + exp(-z)) and g the classifier's logit, the confidence
    classification risk R(g) = E_p[r l(g) + (1 - r) l(-g)] is rewritten so that part of an
    expectation over p is estimated from unlabelled data:

      ``negative`` (the paper's form):
        R = E_c[r l(g)]  +  { E_c[(1 - beta - r) l(-g)] + beta E_u[l(-g)] }
      ``positive`` (the mirror image, used by the authors' code when mean confidence > 0.5):
        R = { E_c[(r - beta) l(g)] + beta E_u[l(g)] }  +  E_c[(1 - r) l(-g)]

    where E_c averages over the labelled (confidence) batch and E_u over the unlabelled batch. Each
    brace estimates a non-negative class risk but can go negative on a finite sample; with
    ``nonnegative`` both class risks are clamped at 0 (the authors' ``non=True``; not in the paper).
    ``beta`` in [0, 1]; Wu et al. show n_u / (n_c + n_u) minimises the estimator's variance.
    """
    beta = float(beta)
    if not (0.0 <= beta <= 1.0):
        raise UidError(f"beta must be in [0, 1], got {beta}")
    if unlabelled_side not in UNLABELLED_SIDES:
        raise unknown_name("unlabelled side", unlabelled_side, UNLABELLED_SIDES)
    if logits_labelled.shape != confidence.shape:
        raise UidError(
            f"logits {tuple(logits_labelled.shape)} and confidence {tuple(confidence.shape)} differ in shape"
        )
    if beta > 0 and logits_unlabelled.numel() == 0:
        raise UidError("beta > 0 needs unlabelled data")
    r = confidence.to(logits_labelled.dtype)
    loss_pos = F.softplus(-logits_labelled)  # l(g(x)):  cost of calling a labelled x optimal-class wrong
    loss_neg = F.softplus(logits_labelled)  # l(-g(x)): the same for the non-optimal class
    zero = logits_labelled.new_zeros(())
    if unlabelled_side == "negative":
        # positive-class risk E_p[r l(g)], from the confidence data alone
        pos = (r * loss_pos).mean()
        # negative-class risk E_p[(1 - r) l(-g)] = E_c[(1 - beta - r) l(-g)] + beta E_u[l(-g)]
        unl = beta * F.softplus(logits_unlabelled).mean() if beta > 0 else zero
        neg = ((1.0 - beta - r) * loss_neg).mean() + unl
    else:
        # positive-class risk E_p[r l(g)] = E_c[(r - beta) l(g)] + beta E_u[l(g)]
        unl = beta * F.softplus(-logits_unlabelled).mean() if beta > 0 else zero
        pos = ((r - beta) * loss_pos).mean() + unl
        # negative-class risk E_p[(1 - r) l(-g)], from the confidence data alone
        neg = ((1.0 - r) * loss_neg).mean()
    if nonnegative:
        return torch.clamp(pos, min=0.0) + torch.clamp(neg, min=0.0)
    return pos + neg


# --- the SC classifier ------------------------------------------------------------------------


class ConfidencePredictor:
    """A trained SC classifier: ``predictor(x [N, d]) -> r(x) [N]`` in [0, 1] (sigmoid of the logit).

    ``net`` maps inputs to logits; ``risk_history`` holds (step, training risk) every 100 steps.
    """

    def __init__(self, net: nn.Module, risk_history: list[tuple[int, float]]) -> None:
        self.net = net.eval()
        self.risk_history = risk_history

    @torch.no_grad()
    def logits(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32)
        if x.ndim != 2:
            raise UidError(f"inputs must be [N, d], got shape {x.shape}")
        out = [self.net(torch.as_tensor(x[i : i + 65536])).squeeze(-1) for i in range(0, len(x), 65536)]
        return torch.cat(out).double().numpy() if out else np.zeros(0)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return 1.0 / (1.0 + np.exp(-self.logits(x)))


def fit_confidence_classifier(
    x_labelled: np.ndarray,
    confidence: np.ndarray,
    x_unlabelled: np.ndarray,
    *,
    hidden: Sequence[int] = (100, 100),
    steps: int = 5000,
    lr: float = 1e-3,
    batch_size: int = 128,
    beta: float | None = None,
    unlabelled_side: str = "negative",
    nonnegative: bool = True,
    seed: int = 0,
) -> ConfidencePredictor:
    """Train 2IWIL's semi-supervised confidence classifier by minimising :func:`semi_conf_risk`.

    - ``x_labelled`` [n_c, d] with ``confidence`` [n_c] in [0, 1]; ``x_unlabelled`` [n_u, d]
      (state-action pairs, as the discriminator sees them).
    - Network: inputs standardised with the mean/std of all given inputs, then a tanh MLP with
      ``hidden`` units (orthogonal init); Adam(``lr``) for ``steps`` steps, each on ``batch_size``
      labelled rows and ``round(batch_size * n_u / n_c)`` unlabelled rows, drawn with replacement.
    - ``beta``: None uses n_u / (n_c + n_u) (Wu et al.'s variance-minimising choice, and what their
      code uses). ``unlabelled_side``: ``negative`` (default) is the paper's form of the risk;
      ``auto`` picks ``positive`` when the mean labelled confidence exceeds 0.5, else ``negative``,
      as the authors' code does; ``positive`` forces the mirror image.
    - Deterministic for a ``seed`` (the global torch RNG is left untouched).

    Returns a :class:`ConfidencePredictor`, a callable ``x -> predicted confidence in [0, 1]``.
    """
    x_l = _inputs("x_labelled", x_labelled)
    x_u = _inputs("x_unlabelled", x_unlabelled, allow_empty=True, dim=x_l.shape[1])
    conf = np.asarray(confidence, dtype=np.float64)
    if conf.shape != (len(x_l),):
        raise UidError(f"confidence must have shape ({len(x_l)},), got {conf.shape}")
    if not np.isfinite(conf).all() or conf.min() < 0 or conf.max() > 1:
        raise UidError("confidence must be finite and in [0, 1]")
    if steps < 1 or batch_size < 1 or lr <= 0:
        raise UidError(f"steps and batch_size must be >= 1 and lr > 0, got {steps}, {batch_size}, {lr}")
    n_c, n_u = len(x_l), len(x_u)
    beta = n_u / (n_c + n_u) if beta is None else float(beta)
    if unlabelled_side not in TRAINER_SIDES:
        raise unknown_name("unlabelled side", unlabelled_side, TRAINER_SIDES)
    side = unlabelled_side
    if side == "auto":
        side = "positive" if conf.mean() > 0.5 else "negative"

    rng = np.random.default_rng(seed)
    both = np.concatenate([x_l, x_u]) if n_u else x_l
    b_l = min(batch_size, n_c)
    b_u = max(1, int(round(b_l * n_u / n_c))) if n_u else 0
    t_l, t_u, t_c = torch.as_tensor(x_l), torch.as_tensor(x_u), torch.as_tensor(conf, dtype=torch.float32)
    history: list[tuple[int, float]] = []
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        net = nn.Sequential(FixedNorm(both.mean(0), both.std(0)), mlp(x_l.shape[1], 1, tuple(hidden), out_gain=0.1))
        opt = adam(net.parameters(), lr=lr)
        for step in range(steps):
            i_l = torch.as_tensor(rng.integers(0, n_c, b_l))
            z_l = net(t_l[i_l]).squeeze(-1)
            if b_u:
                z_u = net(t_u[torch.as_tensor(rng.integers(0, n_u, b_u))]).squeeze(-1)
            else:
                z_u = z_l.new_zeros(0)
            risk = semi_conf_risk(z_l, t_c[i_l], z_u, beta, unlabelled_side=side, nonnegative=nonnegative)
            opt.zero_grad()
            risk.backward()
            opt.step()
            if step % 100 == 0 or step == steps - 1:
                history.append((step, float(risk.detach())))
    return ConfidencePredictor(net, history)


def _inputs(name: str, x: np.ndarray, allow_empty: bool = False, dim: int | None = None) -> np.ndarray:
    arr = np.ascontiguousarray(x, dtype=np.float32)
    if allow_empty and arr.size == 0:
        return arr.reshape(0, dim or 0)
    if arr.ndim != 2 or (dim is not None and arr.shape[1] != dim):
        raise UidError(f"{name} must be [N, {dim if dim is not None else 'd'}], got shape {arr.shape}")
    if len(arr) == 0:
        raise UidError(f"{name} is empty")
    if not np.isfinite(arr).all():
        raise UidError(f"{name} has non-finite values")
    return arr


# --- putting it together ----------------------------------------------------------------------


def confidence_weights(
    demos_labelled: Demonstrations, x: np.ndarray, fraction: float = 0.2, seed: int = 0, **fit_kwargs
) -> np.ndarray:
    """Confidence of every demonstration row, [N] float64 in [0, 1]: the known label on the
    ``fraction`` chosen by :func:`label_confidence` (the only read of demonstration quality), and the
    SC classifier's prediction (:func:`fit_confidence_classifier`, trained on ``x`` of the labelled
    rows and of the unlabelled rows) on the rest.

    ``x`` [N, d] are the classifier's inputs, one row per demonstration row (e.g. the concatenated
    state and action the discriminator sees). ``fit_kwargs`` go to the classifier; its ``seed``
    defaults to ``seed``.
    """
    x = np.asarray(x, dtype=np.float32)
    if x.ndim != 2 or len(x) != demos_labelled.n:
        raise UidError(f"x must have one row per demonstration ({demos_labelled.n}), got shape {x.shape}")
    lab, conf, unl = label_confidence(demos_labelled, fraction, seed)
    out = np.empty(demos_labelled.n, dtype=np.float64)
    out[lab] = conf
    if unl.size:
        fit_kwargs.setdefault("seed", seed)
        predictor = fit_confidence_classifier(x[lab], conf, x[unl], **fit_kwargs)
        out[unl] = predictor(x[unl])
    return out


def importance_weights(confidence: np.ndarray) -> np.ndarray:
    """2IWIL's importance weights r(x) / alpha with alpha = E_p[r] estimated by the mean confidence
    (Wu et al. Section 4.1): p_opt(x) = r(x) p(x) / alpha. Mean 1 by construction."""
    r = np.asarray(confidence, dtype=np.float64)
    if r.ndim != 1 or r.size == 0 or not np.isfinite(r).all() or r.min() < 0:
        raise UidError("confidence must be a non-empty 1-D array of finite values >= 0")
    if r.mean() <= 0:
        raise UidError("every confidence is 0: no demonstration is believed optimal, the weights are undefined")
    return r / r.mean()
