"""Training sets built from several demonstrators' transitions.

Both builders read the hidden ``source`` label to balance demonstrators, as the paper's data
preparation does; call :meth:`~uidil.data.demos.Demonstrations.without_labels` on the result before
giving it to a learner.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from fractions import Fraction
from typing import cast

import numpy as np

from uidil.data.demos import Demonstrations
from uidil.errors import UidError, unknown_name

AUTHORS_PER_SOURCE = 1000


def _check_per_source(per_source: int | None) -> None:
    if per_source is not None and int(per_source) < 1:
        raise UidError(f"per_source must be at least 1, got {per_source}")


def _with_mixing(demos: Demonstrations, **info: object) -> Demonstrations:
    return replace(demos, metadata={**demos.metadata, "mixing": info})


def authors_mix(demos: Demonstrations, per_source: int = AUTHORS_PER_SOURCE) -> Demonstrations:
    """The first ``per_source`` transitions of each source in row order, concatenated, as the UID
    authors' loader does (episodes are cut there: truncated, with the next observation unknown)."""
    _check_per_source(per_source)
    rows = [np.flatnonzero(demos.source == i)[:per_source] for i in range(len(demos.source_names))]
    rows = [r for r in rows if r.size]
    last = np.cumsum([r.size for r in rows]) - 1
    out = demos.select(np.concatenate(rows))
    was_cut = ~demos.dones[[r[-1] for r in rows]]
    next_known, next_obs, truncated = out.next_known.copy(), out.next_observations.copy(), out.truncated.copy()
    cut = last[was_cut]
    next_known[cut] = False
    next_obs[cut] = out.observations[cut]
    truncated[cut] = True
    out = replace(out, next_known=next_known, next_observations=next_obs, truncated=truncated)
    return _with_mixing(out, name="authors", per_source=int(per_source))


def episodes_mix(demos: Demonstrations, per_source: int | None = None) -> Demonstrations:
    """Whole episodes, about the same number of transitions per source: from each source take its
    episodes in order while the total stays within the target (``per_source``, or the smallest
    source's transition count), and at least one episode."""
    _check_per_source(per_source)
    source = cast(np.ndarray, demos.source)  # Demonstrations.__post_init__ always sets source
    counts = np.bincount(source, minlength=len(demos.source_names))
    target = int(per_source) if per_source is not None else int(counts[counts > 0].min())
    bounds, ep_src = demos.episode_bounds(), demos.episode_sources()
    taken = np.zeros(len(demos.source_names), np.int64)
    full = np.zeros(len(demos.source_names), bool)
    keep = np.zeros(demos.n, bool)
    for (start, stop), s in zip(bounds, ep_src):
        if full[s]:
            continue
        if taken[s] and taken[s] + stop - start > target:
            full[s] = True  # stop here: later (shorter) episodes are not picked out of order
            continue
        keep[start:stop] = True
        taken[s] += stop - start
    return _with_mixing(demos.select(keep), name="episodes", per_source=target)


def all_mix(demos: Demonstrations, per_source: int | None = None) -> Demonstrations:
    """Every transition of the file, unbalanced (``per_source`` is not used)."""
    return _with_mixing(demos, name="all", per_source=None)


MIXINGS: dict[str, Callable[..., Demonstrations]] = {"authors": authors_mix, "episodes": episodes_mix, "all": all_mix}


def build_training_set(demos: Demonstrations, mixing: str, per_source: int | None = None) -> Demonstrations:
    """Dispatch to a builder by name: ``"authors"`` (:func:`authors_mix`) or ``"episodes"``
    (:func:`episodes_mix`). ``per_source=None`` uses the builder's default."""
    if mixing not in MIXINGS:
        raise unknown_name("mixing", mixing, MIXINGS)
    if per_source is None:
        return MIXINGS[mixing](demos)
    return MIXINGS[mixing](demos, per_source=per_source)


# ----------------------------------------------------------------------------- exact mixtures


def _source_index(demos: Demonstrations, name: str, what: str = "source") -> int:
    if name not in demos.source_names:
        raise unknown_name(what, name, demos.source_names)
    return demos.source_names.index(name)


def _ordered_rows(demos: Demonstrations, i: int, rng: np.random.Generator | None) -> np.ndarray:
    """Rows of source ``i`` episode by episode: in file order (``rng=None``) or in shuffled episode order."""
    rows = np.flatnonzero(demos.source == i)
    if rng is None or rows.size == 0:
        return rows
    episode = np.concatenate([[0], np.cumsum(demos.dones)[:-1]])[rows]
    starts = np.flatnonzero(np.diff(episode, prepend=-1))
    stops = np.append(starts[1:], rows.size)
    return np.concatenate([rows[starts[k] : stops[k]] for k in rng.permutation(starts.size)])


def _take(demos: Demonstrations, counts: dict[int, int], seed: int | None, **info: object) -> Demonstrations:
    """The first ``counts[i]`` rows of each source ``i`` (see :func:`_ordered_rows`), sources in the
    order given; an episode cut short is marked truncated there (its last kept transition keeps its
    recorded next observation). Only the sources taken are kept in ``source_names``."""
    rng = None if seed is None else np.random.default_rng(seed)
    used = [i for i, c in counts.items() if c > 0]
    rows = []
    for i in used:
        r = _ordered_rows(demos, i, rng)
        if r.size < counts[i]:
            raise UidError(f"source {demos.source_names[i]!r} has {r.size} transitions, {counts[i]} are needed")
        rows.append(r[: counts[i]])
    out = demos.select(np.concatenate(rows))
    remap = np.full(len(demos.source_names), -1, np.int64)
    remap[used] = np.arange(len(used))
    names = tuple(demos.source_names[i] for i in used)
    meta = dict(out.metadata)
    if isinstance(meta.get("sources"), dict):
        meta["sources"] = {k: v for k, v in meta["sources"].items() if k in names}
    counts_by_name = {demos.source_names[i]: int(counts[i]) for i in used}
    out = replace(out, source=remap[out.source], source_names=names, metadata=meta)
    return _with_mixing(out, **info, counts=counts_by_name, seed=seed)


def _split_equally(total: int, available: list[int]) -> list[int]:
    """``total`` split over sources as equally as their sizes allow (water filling; when it does
    not divide, the first sources get one more)."""
    alloc = [0] * len(available)
    remaining = total
    active = [j for j, a in enumerate(available) if a > 0]
    while remaining > 0 and active:
        q, r = divmod(remaining, len(active))
        if q == 0:
            for j in active[:r]:
                alloc[j] += 1
            remaining = 0
            break
        for j in active:
            g = min(q, available[j] - alloc[j])
            alloc[j] += g
            remaining -= g
        active = [j for j in active if alloc[j] < available[j]]
    if remaining > 0:
        raise UidError(f"the non-optimal sources hold {sum(available)} transitions, {total} are needed")
    return alloc


def _as_fraction(ratio: float) -> Fraction:
    try:
        value = float(ratio)
    except (TypeError, ValueError):
        raise UidError(f"ratio must be a number (non-optimal transitions per optimal one), got {ratio!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise UidError(f"ratio must be a positive number (1:3 is ratio 3), got {ratio}")
    frac = Fraction(value).limit_denominator(1000)
    if frac == 0:  # below 1/2000 the nearest such fraction is 0: no non-optimal transition at all
        raise UidError(
            f"ratio {ratio} is below the smallest ratio, 1/1000 (one non-optimal transition per 1,000 optimal "
            f"ones): give a ratio of at least 0.001"
        )
    if abs(float(frac) - value) > 1e-9 * max(1.0, value):
        raise UidError(f"ratio {ratio} is not a fraction with a denominator up to 1000, so no counts match it exactly")
    return frac


def ratio_mix(
    demos: Demonstrations,
    optimal: str,
    ratio: float,
    total: int | None = None,
    per_optimal: int | None = None,
    non_optimal: list[str] | None = None,
    seed: int | None = 0,
) -> Demonstrations:
    """A training set with optimal : non-optimal transitions exactly 1 : ``ratio`` (1:3 is
    ``ratio=3``; the paper's Figure 1 goes from 1:1 to 1:5), the non-optimal count split equally
    over the other sources (``non_optimal``, default all of them) where their sizes allow.

    Size: ``per_optimal`` optimal transitions, or ``total`` transitions in all (it must split
    exactly), or by default the most the sources allow. Whole transitions are taken, episode by
    episode in an order shuffled by ``seed`` (``None``: file order, as the authors' loader); the
    last episode of a source may be cut, and is then marked truncated."""
    opt = _source_index(demos, optimal, "optimal source")
    if non_optimal is None:
        others = [i for i in range(len(demos.source_names)) if i != opt]
    else:
        others = [_source_index(demos, s) for s in non_optimal]
        if opt in others:
            raise UidError(f"{optimal!r} is the optimal source; it cannot also be non-optimal")
        if len(set(others)) != len(others):
            raise UidError(f"a non-optimal source is listed twice: {non_optimal}")
    source = cast(np.ndarray, demos.source)  # Demonstrations.__post_init__ always sets source
    counts = np.bincount(source, minlength=len(demos.source_names))
    others = [i for i in others if counts[i] > 0]
    if not others:
        raise UidError(f"there are no non-optimal transitions besides {optimal!r}")
    frac = _as_fraction(ratio)
    p, q = frac.numerator, frac.denominator  # non-optimal : optimal = p : q, so n_opt is a multiple of q
    if total is not None and per_optimal is not None:
        raise UidError("give total or per_optimal, not both")
    if per_optimal is not None:
        n_opt = int(per_optimal)
        if n_opt < 1:
            raise UidError(f"per_optimal must be at least 1, got {per_optimal}")
        if n_opt % q:
            raise UidError(
                f"{n_opt} optimal transitions times ratio {ratio} is not a whole number; use a multiple of {q}"
            )
    elif total is not None:
        step = p + q
        if int(total) < step or int(total) % step:
            lo = max(step, int(total) // step * step)
            raise UidError(
                f"total {total} cannot be split 1:{ratio} exactly; the total must be a multiple of "
                f"{step}, e.g. {lo} or {lo + step}"
            )
        n_opt = int(total) // step * q
    else:
        avail_non = int(counts[others].sum())
        n_opt = min(int(counts[opt]), avail_non * q // p) // q * q
        if n_opt < 1:
            raise UidError(f"the sources are too small for ratio 1:{ratio}")
    if n_opt > counts[opt]:
        raise UidError(f"optimal source {optimal!r} has {counts[opt]} transitions, {n_opt} are needed")
    n_non = n_opt * p // q
    split = _split_equally(n_non, [int(counts[i]) for i in others])
    return _take(
        demos,
        {opt: n_opt, **dict(zip(others, split))},
        seed,
        name="ratio",
        optimal=optimal,
        ratio=float(ratio),
        optimal_transitions=n_opt,
        non_optimal_transitions=n_non,
    )


def share_mix(
    demos: Demonstrations, shares: dict[str, float], total: int | None = None, seed: int | None = 0
) -> Demonstrations:
    """A training set of ``total`` transitions with the given share per source (shares sum to 1;
    sources not named are left out). Counts are exact: floor(share * total), the remainder going
    one each to the largest fractional parts. ``total=None``: the most the sources allow. Rows
    are taken as in :func:`ratio_mix`."""
    if not shares:
        raise UidError("give at least one source share")
    idx = {_source_index(demos, s): s for s in shares}
    vals = {s: float(v) for s, v in shares.items()}
    bad = {s: v for s, v in vals.items() if not np.isfinite(v) or v < 0}
    if bad:
        raise UidError(f"shares must be non-negative numbers, got {bad}")
    if abs(sum(vals.values()) - 1.0) > 1e-6:
        raise UidError(f"shares must sum to 1, they sum to {sum(vals.values()):g} ({vals})")
    source = cast(np.ndarray, demos.source)  # Demonstrations.__post_init__ always sets source
    counts = np.bincount(source, minlength=len(demos.source_names))

    def split(n: int) -> dict[int, int]:
        raw = {i: vals[s] * n for i, s in idx.items()}
        out = {i: int(np.floor(r + 1e-9)) for i, r in raw.items()}
        left = n - sum(out.values())
        for i in sorted(raw, key=lambda i: -(raw[i] - out[i]))[:left]:
            out[i] += 1
        return out

    if total is None:
        n = int(min(counts[i] / vals[s] for i, s in idx.items() if vals[s] > 0))
        while n > 0 and any(c > counts[i] for i, c in split(n).items()):
            n -= 1
        if n < 1:
            raise UidError("the sources are too small for these shares")
    else:
        n = int(total)
        if n < 1:
            raise UidError(f"total must be at least 1, got {total}")
        short = {idx[i]: (c, int(counts[i])) for i, c in split(n).items() if c > counts[i]}
        if short:
            raise UidError(
                "not enough transitions for these shares: "
                + ", ".join(f"{s!r} needs {c}, has {have}" for s, (c, have) in short.items())
            )
    return _take(demos, split(n), seed, name="share", shares=vals, total=n)
