"""Do a demonstration set's actions belong to its observations? A replay check, and the fix.

A transition (s_t, a_t, s_{t+1}) is consistent when the simulator, set to s_t and stepped with a_t,
arrives at s_{t+1}. For MuJoCo locomotion tasks the observation holds the joint positions (less the
root's x, or x and y) and the joint velocities, so the simulator's state can be set from an
observation alone and every stored transition can be replayed. :func:`replay_check` replays each
source with the action of row t + k for k in ``lags`` (by default -1, 0, +1) and reports which k
explains its next observations: k = 0 is a consistent file, k = +1 a file whose actions (and rewards)
are stored one row late.

The UID authors' D2 "optimal" files are such a file: in ``TRAJ_h5_D2/{HalfCheetah,Walker2d}-v2/
..._normal0.00.h5`` the action and the reward of the step from row t are stored in row t + 1
(replay error about 0.05 with a[t+1] against about 4 with a[t] on HalfCheetah), while their noisy
D2 files and all D1 files are consistent. :func:`shift_actions` re-pairs such a source within its
episodes (one transition per episode is lost).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, cast

import numpy as np

from uidil.data.demos import Demonstrations
from uidil.errors import UidError

DEFAULT_LAGS = (-1, 0, 1)


def _layout(env: Any, obs: np.ndarray) -> tuple[int, int, int]:
    """``(skip, nq, nv)``: the observation is qpos[skip:] followed by qvel (then anything else)."""
    data = getattr(env, "data", None)
    model = getattr(env, "model", None)
    if data is None or model is None or not hasattr(env, "set_state"):
        raise UidError(
            "the replay check needs a MuJoCo task whose state can be set (HalfCheetah, Walker2d, "
            "Hopper, Ant); this task has no MuJoCo state"
        )
    nq, nv = int(model.nq), int(model.nv)
    for skip in (0, 1, 2):
        k = nq - skip
        if obs.size >= k + nv and np.allclose(obs[:k], data.qpos[skip:]) and np.allclose(obs[k : k + nv], data.qvel):
            return skip, nq, nv
    raise UidError(
        "the replay check needs an observation that starts with the joint positions and velocities "
        "(as gymnasium's HalfCheetah, Walker2d, Hopper and Ant have); this task's does not"
    )


def replay_check(
    demos: Demonstrations,
    task: str | None = None,
    lags: tuple[int, ...] = DEFAULT_LAGS,
    rows_per_source: int = 300,
    env_kwargs: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Replay up to ``rows_per_source`` transitions of each source from their stored observations.

    For each lag k, row t is stepped with the action of row t + k (inside the same episode) and the
    velocities of the observation reached are compared with the stored next observation (mean
    absolute difference, median over rows). Returns one dict per source: ``source``, ``rows``
    (replayed), ``errors`` {k: median error}, ``best`` (the k with the smallest error) and ``scale``
    (the median over rows of the stored next velocities' mean absolute value: the size of what is
    predicted, for :data:`FIT_SHARE`).
    """
    from uidil.envs.registry import make_env

    task = task or demos.task
    if not task:
        raise UidError("the demonstration set names no task; pass --task")
    if 0 not in lags:
        raise UidError(f"lags must include 0 (the stored pairing), got {lags}")
    env = make_env(task, env_kwargs)
    try:
        obs0, _ = env.reset(seed=0)
        base = env.unwrapped
        # both sizes, before anything is stepped: an action of another size fails inside the simulator
        obs_dim, act_dim = np.asarray(obs0).size, int(np.prod(env.action_space.shape))
        if (demos.obs_dim, demos.act_dim) != (obs_dim, act_dim):
            raise UidError(
                f"the demonstrations do not fit task {task}: they have observation size {demos.obs_dim} "
                f"and action size {demos.act_dim}, the task has {obs_dim} and {act_dim}"
            )
        skip, nq, nv = _layout(base, np.asarray(obs0, np.float64))
        k = nq - skip
        low, high = env.action_space.low, env.action_space.high
        span = max(abs(min(lags)), abs(max(lags)))
        episode = np.empty(demos.n, np.int64)
        for i, (a, b) in enumerate(demos.episode_bounds()):
            episode[a:b] = i
        out = []
        for s, name in enumerate(demos.source_names):
            rows = np.flatnonzero(demos.source == s)
            rows = rows[(rows >= span) & (rows < demos.n - span)]
            inside = (episode[rows - span] == episode[rows]) & (episode[rows] == episode[rows + span])
            ok = rows[demos.next_known[rows] & inside][:rows_per_source]
            obs = demos.observations[ok].astype(np.float64)
            qpos = np.concatenate([np.zeros((len(ok), skip)), obs[:, :k]], axis=1)
            target = demos.next_observations[ok, k : k + nv]
            errors: dict[int, float] = {}
            for lag in lags:
                err = []
                for i, t in enumerate(ok):
                    base.set_state(qpos[i], obs[i, k : k + nv])
                    nxt, *_ = env.step(np.clip(demos.actions[t + lag], low, high))
                    err.append(np.abs(np.asarray(nxt)[k : k + nv] - target[i]).mean())
                errors[lag] = float(np.median(err)) if err else float("nan")
            best = min(errors, key=lambda g: np.inf if np.isnan(errors[g]) else errors[g])
            scale = float(np.median(np.abs(target).mean(1))) if len(ok) else float("nan")
            out.append({"source": name, "rows": len(ok), "errors": errors, "best": int(best), "scale": scale})
        return out
    finally:
        env.close()


#: a source does not fit the task when even its best pairing's replay error exceeds this share of the size of
#: the velocities it predicts (the authors' files: at most 0.08 against velocities of about 1-4, i.e. a few
#: percent; HalfCheetah files replayed as Walker2d, of the same sizes: 5.6-7.8, over 100%)
FIT_SHARE = 0.25


def fits(row: dict[str, Any]) -> bool:
    """Whether a :func:`replay_check` row's source is of this task: its best pairing's error is within
    :data:`FIT_SHARE` of the velocities' size (a source not replayed, or a row without ``scale``, fits)."""
    scale = row.get("scale")
    if not row["rows"] or scale is None or not np.isfinite(scale):
        return True
    return bool(row["errors"][row["best"]] <= FIT_SHARE * max(scale, 1e-6))


def verdict(row: dict[str, Any], margin: float = 0.5) -> str:
    """``'consistent'``, ``'actions N row(s) late'`` / ``'early'``, ``'inconsistent'`` or ``'does not fit
    the task'`` (:func:`fits`) for one :func:`replay_check` row: another lag must explain the file at
    least 1 / ``margin`` times better than the stored pairing to count as a shift."""
    errors, best = row["errors"], row["best"]
    if not row["rows"]:
        return "not checked (no episode long enough)"
    if not fits(row):
        return "does not fit the task"
    if best == 0:
        return "consistent"
    if errors[best] < margin * errors[0]:
        n = abs(best)
        return f"actions {n} row{'s' if n > 1 else ''} {'late' if best > 0 else 'early'}"
    return "inconsistent"


def is_shifted(row: dict[str, Any]) -> bool:
    """The :func:`replay_check` row of a source whose actions sit a row late or early."""
    return verdict(row).startswith("actions")


def apply_shifts(demos: Demonstrations, rows: list[dict[str, Any]]) -> Demonstrations:
    """Re-pair every source that :func:`replay_check`'s ``rows`` found shifted (the same set when none is)."""
    for row in rows:
        if is_shifted(row):
            demos = shift_actions(demos, row["source"], row["best"])
    return demos


def shift_actions(demos: Demonstrations, source: str, lag: int) -> Demonstrations:
    """Re-pair one source's rows: the action (and reward) of row t + ``lag`` goes with the
    observation of row t, inside each episode. ``lag`` = 1 fixes a file whose actions are stored one
    row late. Each episode of the source loses |lag| transitions (its last ones for lag > 0, its first
    ones for lag < 0; a cut episode is marked truncated); the other sources are kept as they are."""
    if source not in demos.source_names:
        raise UidError(f"no source {source!r} in this set; its sources are {list(demos.source_names)}")
    if int(lag) != lag or lag == 0:
        raise UidError(f"lag must be a non-zero whole number of rows, got {lag}")
    lag = int(lag)
    s = demos.source_names.index(source)
    rows_source = cast(np.ndarray, demos.source)  # Demonstrations.__post_init__ always sets source
    keep, take = [], []
    for a, b in demos.episode_bounds():
        if rows_source[b - 1] != s:
            keep.append(np.arange(a, b))
            take.append(np.arange(a, b))
            continue
        if b - a <= abs(lag):
            continue  # too short to keep a transition
        rows = np.arange(a, b - lag) if lag > 0 else np.arange(a - lag, b)
        keep.append(rows)
        take.append(rows + lag)
    if not keep:
        raise UidError(f"every episode of {source!r} is shorter than {abs(lag) + 1} rows")
    rows, src_rows = np.concatenate(keep), np.concatenate(take)
    out = demos.select(rows)
    shifted = dict(demos.metadata.get("realigned", {}))
    shifted[source] = shifted.get(source, 0) + lag
    return replace(
        out,
        actions=demos.actions[src_rows],
        rewards=None if demos.rewards is None else demos.rewards[src_rows],
        metadata={**demos.metadata, "realigned": shifted},
    )


def realign(
    demos: Demonstrations, task: str | None = None, rows_per_source: int = 300, env_kwargs: dict[str, Any] | None = None
) -> tuple[Demonstrations, list[dict[str, Any]]]:
    """Replay-check every source and shift those whose actions are one row late or early.
    Returns the (possibly) re-paired set and the check's rows (before the fix)."""
    rows = replay_check(demos, task, rows_per_source=rows_per_source, env_kwargs=env_kwargs)
    return apply_shifts(demos, rows), rows
