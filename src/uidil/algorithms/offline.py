"""The offline trainer: methods that learn from the demonstrations alone, without interacting (BC, BCND,
and the score-filtered / score-weighted BC of :mod:`uidil.algorithms.scoring`).

The cloning methods (bc, bc-rnn, bc-chunk, bc-filter, bc-weight, bc-select) train clones of the run's
architecture (:meth:`uidil.algorithms.method_types.Method.clone_policy`: a feed-forward, recurrent or chunking one,
:mod:`uidil.algorithms.sequence`); bcnd and cobc train feed-forward ones.

The trainer owns the run folder, the evaluation and the checkpoint; what a method fits is its row's
``fit(job) -> state`` (:class:`uidil.algorithms.method_types.Method`), one of the functions below, which
calls ``job.evaluate`` about ten times over its budget of ``bc_steps`` gradient steps.

They write the same run folder as the online loop (:mod:`uidil.algorithms.online`): ``step`` in
their metrics counts gradient steps (they take no environment steps), and evaluation uses the same
protocol (``eval_episodes`` episodes with the mean action), about ten times over the budget.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from uidil.algorithms.bc import EnsemblePolicy, effective_sample_fraction, fit_bc, fit_bcnd, fit_cobc
from uidil.algorithms.method_types import SETUP_ENV_STEPS, Method
from uidil.algorithms.pairs import clip_actions
from uidil.algorithms.progress import ProgressReporter
from uidil.algorithms.protocol import Learner, RunRecorder
from uidil.algorithms.scoring import Scores, episode_weights, scores_for, top_episodes
from uidil.algorithms.selection import choose, nearest_distances, occupancy_distance, state_scale
from uidil.algorithms.sequence import (
    ClonePolicy,
    actor_for,
    check_windows,
    fit_sequence,
    make_clone,
    segment_starts,
)
from uidil.config import TrainConfig
from uidil.data import Demonstrations
from uidil.envs.registry import task_spec
from uidil.envs.vector import SerialVecEnv, record_episodes, run_episodes, run_episodes_in_rounds
from uidil.errors import UidError
from uidil.history import HistoryActor, stack_history
from uidil.nets import GaussianPolicy, NumpyActor
from uidil.runs import RunDir

BCND_ROUNDS = 5
BCND_ENSEMBLE = 5


def check_offline_inputs(cfg: TrainConfig, method: Method, demos: Demonstrations) -> None:
    """What an offline run of ``method`` refuses about its demonstrations, checked before its folder is written: a
    window or chunk longer than every episode means nothing (:func:`uidil.algorithms.sequence.check_windows`)."""
    kind = method.clone_policy(cfg)
    longest = max(hi - lo for lo, hi in demos.episode_bounds())
    check_windows(kind, cfg.bc_seq_len if kind == "rnn" else cfg.bc_chunk, longest)


class OfflineLearner(Learner):
    """The offline methods' learner: fits ``method`` (its row's ``fit``: BC, BCND, ...) on the unlabeled
    demonstrations and evaluates; ``step`` counts gradient steps, and the reported number is the final policy's
    evaluation (of ``final_window`` x ``eval_episodes`` episodes). Built before the run folder is written:
    :func:`check_offline_inputs` refuses demonstrations the method cannot use."""

    unit = "gradient step"
    final_measure = "the final policy's evaluation"

    def prepare(self) -> None:
        assert self.demos is not None, "an offline method learns from demonstrations"
        check_offline_inputs(self.cfg, self.method, self.demos)

    @property
    def budget(self) -> int:
        return self.cfg.bc_steps

    @classmethod
    def final_evaluations(cls, cfg: TrainConfig) -> tuple[int, int]:
        return 1, 1  # the final policy's evaluation; those before it are of policies still training

    def train(self, run: RunDir, reporter: ProgressReporter, resumed: bool = False) -> dict[str, Any]:
        assert self.demos is not None
        return train_offline(self.cfg, self.method, self.demos, run, reporter)


def train_offline(
    cfg: TrainConfig, method: Method, demos: Demonstrations, run: RunDir, reporter: ProgressReporter
) -> dict[str, Any]:
    """Fit ``method`` (its row's ``fit``: BC, BCND, ...) on ``demos`` (already without labels) into ``run`` and
    evaluate; returns the summary fields of the training itself. The caller has run :func:`check_offline_inputs`
    (:class:`OfflineLearner`: before the run folder is written)."""
    spec = task_spec(cfg.task, cfg.env_kwargs)
    kind = method.clone_policy(cfg)
    bounds = demos.episode_bounds()
    starts = np.zeros(demos.n, bool)
    starts[[lo for lo, _ in bounds]] = True  # where each demonstration begins (sequence clones' windows stop there)
    torch.manual_seed(cfg.seed)
    history = int(cfg.bc_history)
    # with a history the policy's rows are [o_t, ..., o_t-K] within each demonstration (uidil.history)
    obs = stack_history(demos.observations, bounds, history)
    # the simulator receives clipped actions; the likelihood is fitted to those
    act = clip_actions(demos.actions, spec.action_low, spec.action_high)
    venv = SerialVecEnv(cfg.task, cfg.eval_episodes, cfg.env_kwargs)
    record = RunRecorder(run, cfg, cfg.bc_steps)
    returns = record.returns
    started = record.started
    eval_seconds = 0.0
    setup_env_steps = 0

    def evaluate(step: int, actor, metrics: dict[str, Any], state: dict[str, Any], final: bool = False) -> None:
        nonlocal eval_seconds, setup_env_steps
        setup_env_steps = int(metrics.get(SETUP_ENV_STEPS, setup_env_steps))
        t0 = time.perf_counter()
        if history:  # the policy plays on plain observations, keeping each copy's last K itself
            actor = HistoryActor(actor, history)
        seed = record.next_seed
        task: dict[str, np.ndarray] = {}  # the task's own metrics, where it reports any (Nut Assembly's reach)
        if final:  # the final policy's return, the run's reported number: final_window evaluations' episodes
            venv.close()  # the periodic evaluation's copies are done: free them first (robosuite's are heavy)
            total = cfg.eval_episodes * cfg.final_window
            rets, lengths = run_episodes_in_rounds(cfg.task, total, cfg.env_kwargs, actor, seed, task)
        else:
            rets, lengths = run_episodes(venv, actor, seed, task)
        eval_seconds += time.perf_counter() - t0
        tail = {
            "eval/episodes": int(rets.size),
            "eval/final": float(final),
            **{k: float(v) for k, v in metrics.items() if isinstance(v, (int, float))},
        }
        mean = record.evaluation(step, rets, lengths, task, state, tail=tail)
        reporter.update(step, mean)
        last_step[0] = step

    last_step = [0]

    def note(text: str) -> None:
        reporter.update(last_step[0], record.last_return, note=text)

    # a clone's sizes: its input (the observation and its K before), actions, layers, initial log std, normaliser, mean
    shape = (
        spec.obs_dim * (history + 1),
        spec.act_dim,
        cfg.hidden,
        cfg.log_std_init,
        cfg.obs_norm,
        cfg.policy_mean == "tanh",
    )

    def make_policy() -> GaussianPolicy:
        return GaussianPolicy(*shape)

    def make_run_clone() -> ClonePolicy:  # the run's architecture; "mlp" builds make_policy's network exactly
        return make_clone(
            kind,
            *shape,
            seq_len=cfg.bc_seq_len,
            chunk=cfg.bc_chunk,
            decay=cfg.bc_chunk_decay,
        )

    every = max(1, cfg.bc_steps // 10)
    finished = False
    try:
        reporter.start(0)
        fit = method.fit
        assert fit is not None, f"{method.name} declares no offline fit"
        job = OfflineJob(
            cfg=cfg,
            demos=demos,
            obs=obs,
            act=act,
            low=spec.action_low,
            high=spec.action_high,
            make_policy=make_policy,
            evaluate=evaluate,
            every=every,
            starts=starts,
            make_clone=make_run_clone,
            note=note,
        )
        state = fit(job)
        record.checkpoint({**state, "config": cfg.__dict__})
        finished = True
    finally:
        reporter.stop(cfg.bc_steps if finished else 0, record.last_return, finished=finished)
        venv.close()
        record.close()
    return {
        "steps": cfg.bc_steps,
        "env_steps": setup_env_steps,  # outside evaluation: bc-select's selection rollouts, else none
        "eval_returns": returns,
        "steps_per_second": None,
        "train_seconds": time.perf_counter() - started - eval_seconds,
        "eval_seconds": eval_seconds,
        "wall_seconds": time.perf_counter() - started,
    }


@dataclass(frozen=True)
class OfflineJob:
    """What an offline method's ``fit`` gets: the configuration, the unlabeled training set, its pairs
    (``obs`` [N, O], ``act`` [N, A] clipped to the action bounds ``low``/``high``), a factory of fresh
    feed-forward policies (``make_policy``), ``evaluate(step, actor, metrics, state, final)`` (``final=True``
    for the fit's last evaluation, of the policy it returns: the run's reported number), the evaluation spacing
    ``every``, ``starts`` [N] (True at each demonstration's first row) and ``make_clone``, a factory of fresh
    clones of the run's architecture (:meth:`uidil.algorithms.method_types.Method.clone_policy`)."""

    cfg: TrainConfig
    demos: Demonstrations
    obs: np.ndarray
    act: np.ndarray
    low: tuple[float, ...]  # the task's action bounds (TaskSpec.action_low, action_high)
    high: tuple[float, ...]
    make_policy: Callable[[], GaussianPolicy]
    evaluate: Callable[..., None]
    every: int
    starts: np.ndarray
    make_clone: Callable[[], ClonePolicy]
    #: ``note(text)``: say what the fit is doing between evaluations (the progress line's note)
    note: Callable[[str], None] = lambda text: None


HOLDOUT_BLOCK = 50


def holdout_rows(n: int, share: float, seed: int, block: int = HOLDOUT_BLOCK) -> np.ndarray:
    """[n] bool, True for held-out rows: ``share`` of the blocks of ``block`` consecutive rows (at least
    one block, never all), drawn with ``seed``. Consecutive rows are nearly the same state, so a
    held-out row beside a training row would not show overfitting; a held-out block does."""
    if not 0.0 <= share < 1.0:
        raise UidError(f"bc-holdout must be in [0, 1), got {share}")
    held = np.zeros(n, bool)
    blocks = -(-n // block)
    if share == 0.0 or blocks < 2:
        return held
    k = min(blocks - 1, max(1, round(share * blocks)))
    for b in np.random.default_rng([seed, 7]).choice(blocks, k, replace=False):
        held[b * block : (b + 1) * block] = True
    return held


def split_holdout(
    obs: np.ndarray, act: np.ndarray, share: float, seed: int, weights: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, tuple[np.ndarray, np.ndarray] | None]:
    """(training obs, act, weights, held-out (obs, act) or None): :func:`holdout_rows`'s blocks held out."""
    held = holdout_rows(len(obs), share, seed)
    if not held.any():
        return obs, act, weights, None
    return obs[~held], act[~held], None if weights is None else weights[~held], (obs[held], act[held])


@dataclass(frozen=True)
class CloneData:
    """A clone's training rows and held-out rows (:func:`_split`): ``obs`` [N, O], ``act`` [N, A], ``weights`` [N]
    or None, ``starts`` [N] (True where a stretch of consecutive rows of one episode begins: what a sequence clone
    needs; None where unknown), and the held-out ``validation`` (obs [M, O], act [M, A]) with its ``val_starts``
    [M], or None."""

    obs: np.ndarray
    act: np.ndarray
    weights: np.ndarray | None
    starts: np.ndarray | None
    validation: tuple[np.ndarray, np.ndarray] | None
    val_starts: np.ndarray | None


def _split(
    job: OfflineJob, obs: np.ndarray, act: np.ndarray, weights: np.ndarray | None, starts: np.ndarray | None
) -> CloneData:
    """The training rows and the held-out ones (``bc_holdout``: blocks of 50 rows, by the run's seed) of the rows
    ``obs``, ``act`` (``weights``; ``starts``: where their episodes begin, None where unknown): the rows of
    :func:`split_holdout`, with where each stretch of an episode begins once the held-out blocks are cut out."""
    held = holdout_rows(len(obs), float(job.cfg.bc_holdout or 0.0), job.cfg.seed)
    if not held.any():
        return CloneData(obs, act, weights, starts, None, None)
    keep, out = np.flatnonzero(~held), np.flatnonzero(held)
    return CloneData(
        obs[keep],
        act[keep],
        None if weights is None else weights[keep],
        None if starts is None else segment_starts(keep, starts),
        (obs[out], act[out]),
        None if starts is None else segment_starts(out, starts),
    )


def _clone_seed(seed: int, k: int) -> int:
    """Clone k's seed: the run's own for k = 0, then (seed, k) drawn by a SeedSequence."""
    return seed if k == 0 else int(np.random.SeedSequence([seed, k]).generate_state(1)[0])


def _clone(
    job: OfflineJob,
    data: CloneData,
    k: int,
    on_eval: Callable[[ClonePolicy, int, dict[str, float]], None] | None = None,
    reseed: bool = True,
) -> ClonePolicy:
    """Clone k of ``data`` (:func:`_split`'s rows): a fresh clone of the run's architecture (seed
    :func:`_clone_seed`) fitted by BC (:func:`~uidil.algorithms.bc.fit_bc`, or
    :func:`~uidil.algorithms.sequence.fit_sequence` for a recurrent or chunking clone); ``on_eval(policy, step,
    metrics)`` every ``job.every`` steps. Without ``reseed`` the initialisation draws from torch's generator as it
    stands (a single clone: bit-identical with runs before ensembles)."""
    seed = _clone_seed(job.cfg.seed, k)
    if reseed:
        torch.manual_seed(seed)
    policy = job.make_clone()
    callback = None if on_eval is None else (lambda step, m: on_eval(policy, step, m))
    every = job.every if on_eval else 0
    if isinstance(policy, GaussianPolicy):
        fit_bc(
            policy,
            data.obs,
            data.act,
            steps=job.cfg.bc_steps,
            seed=seed,
            eval_every=every,
            weights=data.weights,
            validation=data.validation,
            callback=callback,
            obs_noise=float(job.cfg.bc_obs_noise),
        )
        return policy
    if data.starts is None or (data.validation is not None and data.val_starts is None):
        raise UidError("a recurrent or chunking clone needs to know where each episode of its rows starts")
    held = None
    if data.validation is not None and data.val_starts is not None:
        held = (data.validation[0], data.validation[1], data.val_starts)
    fit_sequence(
        policy,
        data.obs,
        data.act,
        data.starts,
        steps=job.cfg.bc_steps,
        seed=seed,
        eval_every=every,
        weights=data.weights,
        validation=held,
        callback=callback,
        obs_noise=float(job.cfg.bc_obs_noise),
    )
    return policy


def _actor(members: list[ClonePolicy]) -> Any:
    """What the evaluation plays: one clone's actor (:func:`~uidil.algorithms.sequence.actor_for`), or the mean of
    several clones' mean actions, each member keeping its own recurrent state or chunks (:class:`EnsemblePolicy`)."""
    return actor_for(members[0]) if len(members) == 1 else EnsemblePolicy(members, actor=actor_for)


def _fit_one(
    job: OfflineJob,
    obs: np.ndarray,
    act: np.ndarray,
    weights: np.ndarray | None = None,
    extra: dict[str, float] | None = None,
    starts: np.ndarray | None = None,
) -> dict[str, Any]:
    """BC on (obs, act[, weights]) with the job's holdout (``starts``: where the rows' episodes begin, which a
    sequence clone needs); ``bc_ensemble`` = K > 1 trains K clones, clone k
    with its own seed (:func:`_clone_seed`: its initialisation and minibatches; the same held-out rows),
    and plays the mean of their mean actions (:class:`EnsemblePolicy`). Only the last clone's fit is
    evaluated along the way, as the ensemble of the clones so far; the others say how far they are on the
    progress line (``job.note``: "clone 2/5, gradient step 4,000/10,000"; a recurrent clone takes minutes)."""
    more = extra or {}
    steps, every = job.cfg.bc_steps, job.every
    k_total = int(job.cfg.bc_ensemble)
    data = _split(job, obs, act, weights, starts)
    done: list[ClonePolicy] = []

    def on_eval(policy: ClonePolicy, step: int, m: dict[str, float]) -> None:
        members = [*done, policy]
        job.evaluate(step, _actor(members), {**m, **more}, _state(members), final=step + every > steps)

    def on_progress(policy: ClonePolicy, step: int, m: dict[str, float]) -> None:  # reads nothing the fit uses
        job.note(f"clone {len(done) + 1}/{k_total}, gradient step {step:,}/{steps:,}")

    for k in range(k_total):
        if k_total > 1:
            job.note(f"clone {k + 1}/{k_total}, gradient step 0/{steps:,}")
        done.append(_clone(job, data, k, on_eval if k == k_total - 1 else on_progress, reseed=k_total > 1))
    return _state(done)


def _state(members: list[ClonePolicy]) -> dict[str, Any]:
    """A checkpoint's policy entries: ``policy`` (the first member) and, for more than one, ``ensemble``."""
    if len(members) == 1:
        return {"policy": members[0].state_dict()}
    return {"policy": members[0].state_dict(), "ensemble": [p.state_dict() for p in members]}


@dataclass(frozen=True)
class CloneRows:
    """What a cloning method fits: the rows ``obs`` [N, O], ``act`` [N, A], their ``weights`` [N] (None: equal),
    ``starts`` [N] (True where a stretch of one episode begins) and the metrics it adds to every evaluation."""

    obs: np.ndarray
    act: np.ndarray
    weights: np.ndarray | None
    starts: np.ndarray | None
    extra: dict[str, float]

    def fit(self, job: OfflineJob) -> dict[str, Any]:
        """:func:`_fit_one` on these rows: the method's clone (or ``bc_ensemble``'s clones)."""
        return _fit_one(job, self.obs, self.act, self.weights, self.extra, self.starts)


def bc_rows(job: OfflineJob, scores: Scores | None = None) -> CloneRows:
    """``bc``'s rows: every pair, equally weighted."""
    return CloneRows(job.obs, job.act, None, job.starts, {})


def filter_rows(job: OfflineJob, scores: Scores) -> CloneRows:
    """``bc-filter``'s rows: the best-scoring whole episodes holding ``keep_share`` of the transitions."""
    rows = top_episodes(job.demos, scores, job.cfg.keep_share)
    kept = {"score/kept_share": rows.size / job.demos.n}
    return CloneRows(job.obs[rows], job.act[rows], None, segment_starts(rows, job.starts), kept)


def weight_rows(job: OfflineJob, scores: Scores) -> CloneRows:
    """``bc-weight``'s rows: every pair, each weighted by its episode's score (:func:`episode_weights`)."""
    w = episode_weights(job.demos, scores, job.cfg.score_temperature)
    return CloneRows(job.obs, job.act, w, job.starts, {"score/weight_ess": effective_sample_fraction(w)})


def fit_bc_method(job: OfflineJob) -> dict[str, Any]:
    """``bc`` (and ``bc-rnn``, ``bc-chunk``: the same with their architecture): one clone by maximum likelihood
    on every pair."""
    return bc_rows(job).fit(job)


def fit_bcnd_method(job: OfflineJob) -> dict[str, Any]:
    """``bcnd``: BCND's ensemble, ``BCND_ROUNDS`` rounds of ``BCND_ENSEMBLE`` members."""
    per_round = max(1, job.cfg.bc_steps // BCND_ROUNDS)
    members, _ = fit_bcnd(
        job.make_policy,
        job.obs,
        job.act,
        ensemble=BCND_ENSEMBLE,
        iterations=BCND_ROUNDS,
        steps_per_iteration=per_round,
        seed=job.cfg.seed,
        callback=lambda r, ms, m: job.evaluate(
            r * per_round,
            EnsemblePolicy(ms),
            m,
            {"policy": ms[0].state_dict(), "ensemble": [x.state_dict() for x in ms]},
            final=r == BCND_ROUNDS,
        ),
    )
    return {"policy": members[0].state_dict(), "ensemble": [m.state_dict() for m in members]}


def fit_cobc_method(job: OfflineJob) -> dict[str, Any]:
    """``cobc``: co-teaching BC (:func:`uidil.algorithms.bc.fit_cobc`), two clones with their own seeds
    (:func:`_clone_seed` 0 and 1) on every pair, each stepping on the pairs its peer finds easiest; the first is
    played. Early stopping as every clone here (``bc_holdout``; 0 is VILD's, which trains the whole budget)."""
    cfg = job.cfg
    data = _split(job, job.obs, job.act, None, None)
    obs, act, validation = data.obs, data.act, data.validation
    clones = []
    for k in range(2):
        torch.manual_seed(_clone_seed(cfg.seed, k))
        clones.append(job.make_policy())
    pair = (clones[0], clones[1])

    def on_eval(step: int, m: dict[str, float]) -> None:
        job.evaluate(step, NumpyActor(pair[0]), m, _state([pair[0]]))

    info = fit_cobc(
        pair,
        obs,
        act,
        steps=cfg.bc_steps,
        forget_rate=float(cfg.cobc_forget),
        seed=cfg.seed,
        validation=validation,
        callback=on_eval,
        eval_every=job.every,
    )
    state = {**_state([pair[0]]), "peer": pair[1].state_dict()}
    job.evaluate(cfg.bc_steps, NumpyActor(pair[0]), info, state, final=True)
    return state


def _scores(job: OfflineJob) -> Scores:
    return scores_for(job.cfg, job.demos, job.low, job.high)


def fit_bc_filter_method(job: OfflineJob) -> dict[str, Any]:
    """``bc-filter``: BC on the best-scoring whole episodes holding ``keep_share`` of the transitions."""
    return filter_rows(job, _scores(job)).fit(job)


def fit_bc_weight_method(job: OfflineJob) -> dict[str, Any]:
    """``bc-weight``: BC on every pair, each weighted by its episode's score (:func:`episode_weights`)."""
    return weight_rows(job, _scores(job)).fit(job)


#: the candidates' kinds of ``bc-select``, the cloning methods it chooses among, each with the rows its fit takes:
#: BC on every pair, on the score-weighted pairs, on the kept episodes
SELECT_KINDS: tuple[tuple[str, Callable[[OfflineJob, Scores], CloneRows]], ...] = (
    ("bc", bc_rows),
    ("bc-weight", weight_rows),
    ("bc-filter", filter_rows),
)
#: seeds of the selection rollouts start here (the evaluations' at 10,000: never the same episodes)
SELECT_SEED = 50_000


def fit_bc_select_method(job: OfflineJob) -> dict[str, Any]:
    """``bc-select``: ``select_clones`` clones (of the run's architecture, ``bc_policy``) of each kind of
    :data:`SELECT_KINDS` and each kind's ensemble of them, the one chosen whose ``select_episodes`` rollouts lie nearest the best-scoring episodes' states
    (:mod:`uidil.algorithms.selection`). Each candidate's criterion and, for analysis only, its rollouts'
    mean return are in the final metrics row (``select/<kind>/<k>/criterion``, ``.../return``)."""
    cfg = job.cfg
    scores = _scores(job)
    kept = top_episodes(job.demos, scores, cfg.keep_share)  # the reference states of the choice
    k_total, n_kinds = int(cfg.select_clones), len(SELECT_KINDS)
    candidates: list[tuple[str, Any, dict[str, Any]]] = []
    every_member: list[Any] = []
    for i, (kind, rows_of) in enumerate(SELECT_KINDS):
        rows = rows_of(job, scores)  # the rows that kind's own fit takes
        data = _split(job, rows.obs, rows.act, rows.weights, rows.starts)
        members = [_clone(job, data, k) for k in range(k_total)]
        every_member += members
        candidates += [(f"{kind}/{k}", _actor([p]), _state([p])) for k, p in enumerate(members)]
        if k_total > 1:
            candidates.append((f"{kind}/ensemble", _actor(members), _state(members)))
        job.evaluate(
            round(cfg.bc_steps * (i + 1) / (n_kinds + 1)),
            candidates[-1][1],
            {"select/kind": float(i)},
            candidates[-1][2],
        )
    horizon = task_spec(cfg.task, cfg.env_kwargs).max_episode_steps
    reference = job.obs[kept]
    scale = state_scale(job.obs)
    venv = SerialVecEnv(cfg.task, cfg.select_episodes, cfg.env_kwargs)
    visits, returns = [], []
    env_steps = 0
    try:
        for done, (_, actor, _) in enumerate(candidates):
            job.note(f"selection rollouts {done}/{len(candidates)}")
            states, rets, lengths = record_episodes(venv, actor, cfg.seed + SELECT_SEED)
            visits.append([nearest_distances(s, reference, scale) for s in states])
            returns.append(float(rets.mean()))
            env_steps += int(lengths.sum())
        # analysis only, never read by the choice and not counted in the method's environment steps: the mean
        # ensemble of every candidate clone on the same selection episodes (what choosing adds beyond averaging)
        _, all_rets, _ = record_episodes(venv, _actor(every_member), cfg.seed + SELECT_SEED)
    finally:
        venv.close()
    d_max = max(float(d.max()) for v in visits for d in v)
    criteria = [occupancy_distance(v, horizon, d_max) for v in visits]
    best = choose(criteria)
    name, actor, state = candidates[best]
    metrics: dict[str, float] = {
        "select/chosen": float(best),
        "select/criterion": criteria[best],
        "select/env_steps": float(env_steps),
        SETUP_ENV_STEPS: float(env_steps),
        "select/d_max": d_max,
        "score/kept_share": kept.size / job.demos.n,
    }
    for (cname, _, _), c, r in zip(candidates, criteria, returns, strict=True):
        metrics[f"select/{cname}/criterion"] = c
        metrics[f"select/{cname}/return"] = r  # analysis only: the choice above never read it
    metrics["select/all-ensemble/return"] = float(all_rets.mean())
    job.evaluate(cfg.bc_steps, actor, metrics, state, final=True)
    return {**state, "selected": name}
