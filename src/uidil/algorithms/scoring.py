"""Scores without labels: how much each demonstration looks like the good part of the set.

A scorer reads only observations, actions and where episodes end (``demos.without_labels()``) and
returns :class:`Scores`: one number per transition and, as their mean, one per episode; higher means
"more like the good part". Scores are an analysis column and an input of the score-filtered and
score-weighted methods (:mod:`uidil.algorithms.offline`, ``bc-filter`` / ``bc-weight`` /
``gail-filter`` / ``gail-weight``), never a label: no scorer reads sources or rewards.

Scorers (:data:`SCORERS`):

- ``bc-likelihood``: the mean log-likelihood (1/K) sum_k log pi_k(a|s) of each pair under an ensemble
  of K behavioural-cloning policies fitted to bootstrap resamples of the whole set. Where the bad
  demonstrators' actions scatter around the good ones (Gaussian action noise, D2) or are noisier
  policies (early RL checkpoints, D1), the clone's mean sits nearest the good actions, and the good
  pairs get the highest likelihood (BCND's observation, Sasaki & Yamashina 2021, taken per episode).
- ``bc-disagreement``: minus the members' disagreement at each state, -(1/K) sum_k ||mu_k(s) -
  mu(s)||^2 (mu the members' mean): where the set's actions agree, the members agree.
- ``loo-consistency``: each episode's action log-likelihood under a policy cloned from the *other*
  episodes (``folds`` groups of whole episodes, each scored by a clone of the rest): a demonstrator
  whose actions the rest of the set predicts is consistent with it.
- ``discriminator``: the logit of an adversarial run's discriminator on each pair (UID's D ranks the
  demonstrators: docs/methods/uid-gail.md), read from a run folder's checkpoint.

Every function here is deterministic for a given ``seed``.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from uidil.algorithms.pairs import PairView, clip_actions, obs_columns
from uidil.data import Demonstrations
from uidil.errors import UidError, unknown_name
from uidil.nets import GaussianPolicy

SCORERS = ("bc-likelihood", "bc-disagreement", "loo-consistency", "discriminator")


@dataclass(frozen=True)
class Scores:
    """``transition`` [N] and ``episode`` [E] scores (higher: more like the good part) of a set with
    N transitions in E episodes, made by ``scorer``; checked on construction."""

    transition: np.ndarray
    episode: np.ndarray
    scorer: str

    def __post_init__(self) -> None:
        t = np.asarray(self.transition, dtype=np.float64)
        e = np.asarray(self.episode, dtype=np.float64)
        if t.ndim != 1 or e.ndim != 1 or t.size == 0 or e.size == 0 or e.size > t.size:
            raise UidError(f"scores must be [N] per transition and [E <= N] per episode, got {t.shape} and {e.shape}")
        if not (np.isfinite(t).all() and np.isfinite(e).all()):
            raise UidError(f"the {self.scorer} scores are not all finite")
        object.__setattr__(self, "transition", t)
        object.__setattr__(self, "episode", e)

    def of_rows(self, demos: Demonstrations) -> np.ndarray:
        """Each row's episode score [N] (the score a row inherits from its episode)."""
        out = np.empty(demos.n)
        for e, (a, b) in enumerate(demos.episode_bounds()):
            out[a:b] = self.episode[e]
        return out


def episode_means(values: np.ndarray, demos: Demonstrations) -> np.ndarray:
    """The mean of ``values`` [N] over each episode's rows: [E]."""
    return np.array([float(np.mean(values[a:b])) for a, b in demos.episode_bounds()])


def _arrays(demos: Demonstrations, low: Any, high: Any) -> tuple[np.ndarray, np.ndarray]:
    obs = np.ascontiguousarray(demos.observations, dtype=np.float32)
    return obs, clip_actions(demos.actions, low, high)  # what the simulator ran


#: while a scorer fits its clones within :func:`reporting`: called with the gradient steps done so far by every
#: clone, every 100 steps (a progress display); None outside
_ON_STEPS: contextvars.ContextVar[Callable[[int, dict[str, float]], None] | None] = contextvars.ContextVar(
    "uidil_score_steps", default=None
)
_REPORT_EVERY = 100


@contextlib.contextmanager
def reporting(callback: Callable[[int], None]) -> Iterator[None]:
    """Within the block, ``callback(n)`` hears the scorers' progress every 100 gradient steps of a clone (``n``:
    the steps done so far by every clone of the block); the scores do not depend on it."""
    done = [0]

    def tick(*_: Any) -> None:
        done[0] += _REPORT_EVERY
        callback(done[0])

    token = _ON_STEPS.set(tick)
    try:
        yield
    finally:
        _ON_STEPS.reset(token)


def _fit(obs: np.ndarray, act: np.ndarray, hidden: tuple[int, ...], steps: int, seed: int) -> GaussianPolicy:
    from uidil.algorithms.bc import fit_bc

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        policy = GaussianPolicy(obs.shape[1], act.shape[1], hidden, 0.0, True, False)
    tick = _ON_STEPS.get()  # a progress display: the same training, a callback every 100 steps
    fit_bc(policy, obs, act, steps=steps, seed=seed, callback=tick, eval_every=_REPORT_EVERY if tick else 0)
    return policy


def _ensemble(
    obs: np.ndarray, act: np.ndarray, members: int, hidden: tuple[int, ...], steps: int, seed: int
) -> list[GaussianPolicy]:
    """``members`` BC policies, each fitted to a bootstrap resample of all pairs."""
    if members < 1:
        raise UidError(f"a scoring ensemble needs at least one member, got {members}")
    rng = np.random.default_rng([seed, 1])
    out = []
    for k in range(members):
        rows = rng.integers(0, len(obs), len(obs))
        out.append(
            _fit(obs[rows], act[rows], hidden, steps, int(np.random.SeedSequence([seed, k]).generate_state(1)[0]))
        )
    return out


@torch.no_grad()
def _log_prob(policy: GaussianPolicy, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
    return policy.log_prob(torch.from_numpy(obs), torch.from_numpy(act)).double().numpy()


@torch.no_grad()
def _mean_action(policy: GaussianPolicy, obs: np.ndarray) -> np.ndarray:
    return policy(torch.from_numpy(obs))[0].double().numpy()


def bc_likelihood(
    demos: Demonstrations,
    low: Any = -1.0,
    high: Any = 1.0,
    *,
    members: int = 5,
    hidden: tuple[int, ...] = (100, 100),
    steps: int = 3000,
    seed: int = 0,
) -> Scores:
    """``bc-likelihood``: (1/K) sum_k log pi_k(a|s) under K bootstrap BC clones of the whole set."""
    obs, act = _arrays(demos, low, high)
    pols = _ensemble(obs, act, members, hidden, steps, seed)
    # (1/K) sum_k log pi_k(a|s): the members' mean log-likelihood of each pair
    t = np.mean([_log_prob(p, obs, act) for p in pols], axis=0)
    return Scores(t, episode_means(t, demos), "bc-likelihood")


def bc_disagreement(
    demos: Demonstrations,
    low: Any = -1.0,
    high: Any = 1.0,
    *,
    members: int = 5,
    hidden: tuple[int, ...] = (100, 100),
    steps: int = 3000,
    seed: int = 0,
) -> Scores:
    """``bc-disagreement``: -(1/K) sum_k ||mu_k(s) - mean_j mu_j(s)||^2 over K bootstrap BC clones."""
    obs, act = _arrays(demos, low, high)
    pols = _ensemble(obs, act, members, hidden, steps, seed)
    mu = np.stack([_mean_action(p, obs) for p in pols])  # [K, N, A]
    # minus the members' mean squared distance from their average mean action
    t = -np.mean(np.sum((mu - mu.mean(0)) ** 2, axis=-1), axis=0)
    return Scores(t, episode_means(t, demos), "bc-disagreement")


def episode_folds(demos: Demonstrations, folds: int) -> np.ndarray:
    """Fold index [N] of each row: whole episodes, in order, grouped into ``folds`` runs of about
    equal transitions (fewer folds when there are fewer episodes)."""
    bounds = demos.episode_bounds()
    if len(bounds) < 2:
        raise UidError("loo-consistency needs at least two episodes (each is scored by a clone of the others)")
    k = max(2, min(int(folds), len(bounds)))
    out = np.empty(demos.n, np.int64)
    for a, b in bounds:
        out[a:b] = min(k - 1, int(a * k // demos.n))
    # a fold that got no episode (very uneven lengths) is dropped by renumbering
    _, out = np.unique(out, return_inverse=True)
    return out


def loo_consistency(
    demos: Demonstrations,
    low: Any = -1.0,
    high: Any = 1.0,
    *,
    folds: int = 5,
    hidden: tuple[int, ...] = (100, 100),
    steps: int = 3000,
    seed: int = 0,
) -> Scores:
    """``loo-consistency``: log pi_{-f}(a|s) of each row of fold f under a clone fitted to the other folds."""
    obs, act = _arrays(demos, low, high)
    fold = episode_folds(demos, folds)
    t = np.empty(demos.n)
    for f in np.unique(fold):
        held = fold == f
        # log pi_{-f}(a|s): the clone of every other fold on this fold's pairs
        t[held] = _log_prob(_fit(obs[~held], act[~held], hidden, steps, seed + int(f)), obs[held], act[held])
    return Scores(t, episode_means(t, demos), "loo-consistency")


@torch.no_grad()
def discriminator_logits(demos: Demonstrations, run_dir: str | Path) -> Scores:
    """``discriminator``: the logit of the discriminator in ``run_dir``'s latest checkpoint on each pair
    (high: "demonstration"), the pairs built as that run built them (clipped or raw actions)."""
    from uidil.config import TrainConfig
    from uidil.envs.registry import task_spec
    from uidil.nets import Discriminator, FixedNorm
    from uidil.runs import RunDir

    run = RunDir(run_dir)
    if not run.checkpoint_path.exists():
        raise UidError(f"no checkpoint in {run.path} (checkpoints/latest.pt): train an adversarial run there first")
    from uidil.fileio import load_torch_data

    state = load_torch_data(run.checkpoint_path, "a run's checkpoint")
    if not isinstance(state, dict) or "disc" not in state:
        raise UidError(
            f"the run in {run.path} has no discriminator (method {run.read_config().get('method')!r}); "
            f"score with an adversarial run (uid-gail, gail, ...)"
        )
    cfg = TrainConfig.from_dict(run.read_config())
    view = PairView(obs_columns(cfg.disc_obs, demos.obs_dim))  # the columns that run's discriminator saw
    width = view.width(demos.obs_dim)
    x_dim = int(state["disc"]["norm.mean"].shape[0])
    if x_dim != width + demos.act_dim:
        raise UidError(
            f"the discriminator in {run.path} reads {x_dim} numbers per pair, this set has "
            f"{width} + {demos.act_dim}: score a set of the run's task"
        )
    disc = Discriminator(width, demos.act_dim, cfg.hidden, norm=FixedNorm(np.zeros(x_dim), np.ones(x_dim)))
    disc.load_state_dict(state["disc"])
    if cfg.disc_actions == "clip":  # the pairs as that run's discriminator saw them: its task's bounds
        spec = task_spec(cfg.task, cfg.env_kwargs)
        view = PairView.of(cfg, demos.obs_dim, spec.action_low, spec.action_high)
    t = disc(view.tensor(demos.observations, demos.actions)).double().numpy()
    return Scores(t, episode_means(t, demos), "discriminator")


ScorerFn = Callable[..., Scores]
#: how many clones each BC scorer fits at its defaults (for a progress bar: clones x steps)
CLONES = {"bc-likelihood": 5, "bc-disagreement": 5, "loo-consistency": 5}

_BC_SCORERS: dict[str, ScorerFn] = {
    "bc-likelihood": bc_likelihood,
    "bc-disagreement": bc_disagreement,
    "loo-consistency": loo_consistency,
}


def score(
    demos: Demonstrations,
    scorer: str,
    low: Any = -1.0,
    high: Any = 1.0,
    *,
    run: str | Path | None = None,
    hidden: tuple[int, ...] = (100, 100),
    steps: int = 3000,
    seed: int = 0,
) -> Scores:
    """Score ``demos`` (only observations, actions and episode ends are read) by ``scorer``."""
    demos = demos.without_labels()
    if scorer == "discriminator":
        if run is None:
            raise UidError("the discriminator scorer reads a run's discriminator: give its run folder (--run RUN)")
        return discriminator_logits(demos, run)
    if scorer not in _BC_SCORERS:
        raise unknown_name("scorer", scorer, SCORERS)
    if steps < 1:
        raise UidError(f"scoring steps must be at least 1, got {steps}")
    return _BC_SCORERS[scorer](demos, low, high, hidden=hidden, steps=steps, seed=seed)


# ----------------------------------------------------------------------------- using scores


def scores_for(cfg: Any, demos: Demonstrations, low: Any, high: Any) -> Scores:
    """The scores a score-using method's run computes: ``cfg.scorer`` with ``cfg.score_steps`` steps per
    clone, ``cfg.hidden`` networks and ``cfg.seed``, on the unlabeled set ``demos``."""
    if cfg.scorer == "discriminator":
        raise UidError(
            "the score-using methods take bc-likelihood, bc-disagreement or loo-consistency; the "
            "discriminator scorer reads a run ('uid demos score --by discriminator --run RUN')"
        )
    return score(demos, cfg.scorer, low, high, hidden=tuple(cfg.hidden), steps=cfg.score_steps, seed=cfg.seed)


def top_episodes(demos: Demonstrations, scores: Scores, share: float) -> np.ndarray:
    """Row indices [M] of the best-scoring whole episodes holding at least ``share`` of the
    transitions (at least one episode), in their original order."""
    if not 0.0 < share <= 1.0:
        raise UidError(f"the kept share must be in (0, 1], got {share}")
    bounds = demos.episode_bounds()
    if len(bounds) != scores.episode.size:
        raise UidError(f"{scores.episode.size} episode scores for a set of {len(bounds)} episodes")
    order = np.argsort(-scores.episode, kind="stable")
    keep, total = [], 0
    for e in order:
        keep.append(e)
        total += bounds[e][1] - bounds[e][0]
        if total >= share * demos.n:
            break
    return np.concatenate([np.arange(*bounds[e]) for e in sorted(keep)])


def episode_weights(demos: Demonstrations, scores: Scores, temperature: float) -> np.ndarray:
    """Per-row weights [N] of mean 1: w = exp((s_e - max s) / (temperature * std s)) for a row of
    episode e with score s_e, std over the episodes' scores weighted by their lengths (1 when all
    are equal). Temperature -> 0 keeps the best episode; -> infinity weights all alike."""
    if not temperature > 0 or not np.isfinite(temperature):
        raise UidError(f"the score temperature must be a positive number, got {temperature}")
    rows = scores.of_rows(demos)
    spread = float(rows.std()) or 1.0
    # exp((s_e - max s) / (T std)): the best episode weighs 1 before the rescaling to mean 1
    w = np.exp((rows - rows.max()) / (temperature * spread))
    return w / w.mean()


def episode_table(demos: Demonstrations, scores: Scores) -> list[dict[str, Any]]:
    """One row per episode, in file order: its index, first row, length, score, rank by score (1: the best),
    and, for analysis only, its hidden source and return where the file has them."""
    bounds = demos.episode_bounds()
    if len(bounds) != scores.episode.size:
        raise UidError(f"{scores.episode.size} episode scores for a set of {len(bounds)} episodes")
    order = np.argsort(-scores.episode, kind="stable")
    rank = np.empty(len(bounds), int)
    rank[order] = np.arange(1, len(bounds) + 1)
    sources = demos.episode_sources()
    returns = demos.episode_returns() if demos.rewards is not None else None
    rows = []
    for e, (a, b) in enumerate(bounds):
        rows.append(
            {
                "episode": e,
                "start": int(a),
                "length": int(b - a),
                "score": float(scores.episode[e]),
                "rank": int(rank[e]),
                "source (hidden)": demos.source_names[int(sources[e])],
                "return (hidden)": None if returns is None else float(returns[e]),
            }
        )
    return rows


def length_baseline(demos: Demonstrations) -> Scores:
    """The "shorter is better" baseline a curation score has to beat: each episode scored by minus its length
    (in human teleoperation data worse operators' demonstrations are longer: robomimic's multi-human sets)."""
    bounds = demos.episode_bounds()
    episode = -np.asarray([b - a for a, b in bounds], np.float64)
    transition = np.concatenate([np.full(b - a, episode[e]) for e, (a, b) in enumerate(bounds)])
    return Scores(transition, episode, "shorter-is-better")


def spearman(scores: Scores, demos: Demonstrations) -> float:
    """Spearman's rank correlation of episode scores with the hidden episode returns (an analysis:
    reads the rewards); NaN without rewards or with fewer than 3 episodes."""
    from scipy.stats import spearmanr

    if demos.rewards is None or scores.episode.size < 3:
        return float("nan")
    rho = spearmanr(scores.episode, demos.episode_returns())[0]
    return float(rho)
