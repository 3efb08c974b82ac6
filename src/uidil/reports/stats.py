"""Statistics over seeds, as pure functions on numbers.

- :func:`mean_std`: mean and *sample* standard deviation (``ddof=1``, the spread over seeds every
  table of uidil's reports gives; ``ddof=0`` on request) over seeds.
- :func:`one_sided_student`: the paper's Table 3 test ("the null hypothesis is the performance of UID
  is similar or worse than the GAIL baseline"): Student's t-test with equal variances, one-sided,
  H1: mean(a) > mean(b).
- :func:`welch`: Welch's t-test (unequal variances), two-sided by default or one-sided.
- :func:`holm`: Holm's step-down correction of a table's p-values for its several pairs.
- :func:`ttest`: Student's two-sided t-test with equal variances (``scipy.stats.ttest_ind``).
- :func:`iqm` and :func:`stratified_bootstrap_ci`: the interquartile mean and its percentile
  stratified-bootstrap confidence interval (Agarwal et al. 2021, rliable's method: resample runs
  with replacement within each task, recompute the IQM of the pooled sample).
- :func:`normalise`: random policy 0, best demonstrator 1.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats as _st

#: UID method -> its backbone, the pairs of the t-tests and of the bold marks.
BACKBONES: dict[str, str] = {"uid-gail": "gail", "uid-wail": "wail"}


#: the standard deviation every report table gives: the sample std over seeds
DDOF = 1
STD_NAME = "sample std, ddof=1"


def mean_std(values: Iterable[float], ddof: int = DDOF) -> tuple[float, float, int]:
    """(mean, std with ``ddof`` (1: the sample std), count) of ``values``; NaN mean/std for no values,
    NaN std for fewer than ``ddof + 1`` values."""
    x = np.asarray([float(v) for v in values], dtype=float)
    if x.size == 0:
        return math.nan, math.nan, 0
    std = float(x.std(ddof=ddof)) if x.size > ddof else math.nan
    return float(x.mean()), std, int(x.size)


def _two_samples(a: Sequence[float], b: Sequence[float]) -> tuple[np.ndarray, np.ndarray] | None:
    x, y = np.asarray(a, float), np.asarray(b, float)
    if x.size < 2 or y.size < 2 or (np.ptp(x) == 0 and np.ptp(y) == 0):
        return None
    return x, y


def one_sided_student(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    """(t, p) of Student's t-test with equal variances, one-sided, H1: mean(a) > mean(b) (the paper's
    Table 3 test with a = UID, b = its backbone); NaN as for :func:`ttest`."""
    xy = _two_samples(a, b)
    if xy is None:
        return math.nan, math.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = _st.ttest_ind(xy[0], xy[1], equal_var=True, alternative="greater")
    return float(res.statistic), float(res.pvalue)


def welch(a: Sequence[float], b: Sequence[float], alternative: str = "two-sided") -> tuple[float, float]:
    """(t, p) of Welch's t-test (unequal variances) of ``a`` against ``b``; ``alternative``:
    "two-sided" or "greater" (H1: mean(a) > mean(b)); NaN as for :func:`ttest`."""
    if alternative not in ("two-sided", "greater"):
        raise ValueError(f"alternative must be 'two-sided' or 'greater', got {alternative!r}")
    xy = _two_samples(a, b)
    if xy is None:
        return math.nan, math.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = _st.ttest_ind(xy[0], xy[1], equal_var=False, alternative=alternative)
    return float(res.statistic), float(res.pvalue)


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the given order: the k-th smallest of the m finite
    p-values becomes max over j <= k of min(1, (m - j + 1) p_(j)); NaN stays NaN (and does not count)."""
    p = np.asarray(pvalues, float)
    out = np.full(p.shape, math.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = idx.size
    running = 0.0
    for rank, i in enumerate(idx[np.argsort(p[idx], kind="stable")]):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return [float(v) for v in out]


def ttest(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    """(t, two-sided p) of Student's t-test of ``a`` against ``b`` with equal variances
    (``scipy.stats.ttest_ind(a, b, equal_var=True)``); NaN when either side has fewer than 2 values
    or both have zero variance."""
    xa, xb = np.asarray(a, float), np.asarray(b, float)
    if xa.size < 2 or xb.size < 2:
        return math.nan, math.nan
    if np.ptp(xa) == 0 and np.ptp(xb) == 0:
        return math.nan, math.nan
    with warnings.catch_warnings():  # nearly equal values: scipy warns about precision, the p-value stands
        warnings.simplefilter("ignore", RuntimeWarning)
        res = _st.ttest_ind(xa, xb, equal_var=True)
    return float(res.statistic), float(res.pvalue)


def iqm(values: Sequence[float] | np.ndarray, axis: int | None = None) -> float | np.ndarray:
    """Interquartile mean: the mean of the middle 50% (``scipy.stats.trim_mean(x, 0.25)``, which
    cuts ``floor(n / 4)`` values from each end; 8 values -> the mean of the middle 4)."""
    x = np.asarray(values, dtype=float)
    if axis is None:
        x = x.ravel()
        if x.size == 0:
            return math.nan
        return float(_st.trim_mean(x, 0.25))
    return _st.trim_mean(x, 0.25, axis=axis)


def stratified_bootstrap_ci(
    strata: Mapping[Any, Sequence[float]] | Sequence[Sequence[float]],
    statistic: Callable[..., np.ndarray] | None = None,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """(point estimate, low, high): the statistic (IQM by default) of all values pooled, and its
    percentile confidence interval from ``reps`` stratified bootstrap samples: each stratum (a task,
    a cell) is resampled with replacement to its own size, the strata are pooled, the statistic is
    recomputed. Deterministic for a fixed ``seed``. ``statistic(x, axis=1)`` reduces each row of a
    (reps, n) array."""
    raw = list(strata.values()) if isinstance(strata, Mapping) else list(strata)
    groups = [np.asarray(g, dtype=float).ravel() for g in raw]
    groups = [g for g in groups if g.size]
    if not groups:
        return math.nan, math.nan, math.nan

    def _iqm_rows(x: np.ndarray, axis: int = 1) -> float | np.ndarray:
        return iqm(x, axis=axis)

    stat: Callable[..., float | np.ndarray] = statistic or _iqm_rows
    pooled = np.concatenate(groups)
    point = float(np.asarray(stat(pooled[None, :], axis=1))[0])
    rng = np.random.default_rng(seed)
    samples = np.concatenate([g[rng.integers(0, g.size, size=(reps, g.size))] for g in groups], axis=1)
    boot = np.asarray(stat(samples, axis=1), dtype=float)
    tail = (1 - confidence) / 2 * 100
    lo, hi = np.percentile(boot, [tail, 100 - tail])
    return point, float(lo), float(hi)


def normalise(value: float, random_return: float, best_return: float) -> float:
    """(value - random) / (best - random): the random policy scores 0, the best demonstrator 1."""
    span = best_return - random_return
    if span == 0:
        return math.nan
    return (value - random_return) / span
