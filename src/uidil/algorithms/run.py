"""One training run, start to end: :func:`train_run` checks the configuration, builds the learner its method
names (:data:`uidil.algorithms.trainers.TRAINERS`, one protocol: :class:`uidil.algorithms.protocol.Learner`), writes
the run folder and trains:

- online methods (adversarial, reward-learning, RL): :class:`uidil.algorithms.online.OnlineLearner`;
- offline methods (BC, BCND, ...): :class:`uidil.algorithms.offline.OfflineLearner`.

Every check that can fail on bad input happens in :func:`validate`, before anything is written.
The run folder ends with ``summary.json``: the reported numbers, the settings the method read
(:func:`uidil.algorithms.reads.settings_read`) and the demonstration sources of the training set.
"""

from __future__ import annotations

import functools
import os
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from uidil.algorithms.method_types import Method
from uidil.algorithms.methods import (
    build_objective,
    build_reward,
    correction_of,
    get_method,
    grad_penalty_weight,
    resolve_defaults,
)
from uidil.algorithms.pairs import obs_columns
from uidil.algorithms.progress import ProgressReporter, log_seconds
from uidil.algorithms.reads import fields_read, settings_read
from uidil.algorithms.trainers import learner_of
from uidil.config import TrainConfig, check_ranges
from uidil.data import Demonstrations, build_training_set, load
from uidil.device import resolve_device
from uidil.envs.registry import check_fits, check_steps, not_finite, task_spec
from uidil.errors import UidError
from uidil.fileio import load_torch_data
from uidil.objectives.losses import check_alpha
from uidil.runs import LOCK_FILE, RunDir
from uidil.version import record_stamp


def validate(
    cfg: TrainConfig, demos: bool = True
) -> tuple[Demonstrations | None, Demonstrations | None, Demonstrations | None]:
    """Every check that can fail on bad input, before anything is built or written.

    Returns (training set with its hidden labels, for analyses; the same, unlabeled, for learners;
    the whole demonstration file it was drawn from, for the summary's per-source returns), all None
    for RL on the environment's reward, and all None without ``demos`` (the settings and the task
    checked, the demonstration file not read: a sweep's plan before its files are made).
    """
    method = get_method(cfg.method)
    check_ranges(cfg)  # every number against its field's declared range, every name against its choices
    check_alpha(cfg.alpha)
    if not isinstance(cfg.env_kwargs, dict) or not_finite(cfg.env_kwargs):
        raise UidError(f"env_kwargs must be a dict of keyword arguments with finite numbers, got {cfg.env_kwargs!r}")
    resolve_device(cfg.device)  # an unknown device, or cuda on a machine without one
    if cfg.init_policy == "bc" and (method.offline or not method.takes_demos):
        raise UidError(
            f"--init-policy bc clones the demonstrations into an online imitation learner's policy; "
            f"{cfg.method} has " + ("no demonstrations" if not method.takes_demos else "no online policy")
        )
    # only the tail schedule spaces evaluations by eval_sparse_every (a run that evaluates once at the
    # end, eval_every > steps, stays valid under the paper schedule)
    if cfg.eval_schedule == "tail" and cfg.eval_sparse_every < cfg.eval_every:
        raise UidError(
            f"eval-sparse-every ({cfg.eval_sparse_every}) must be >= eval-every ({cfg.eval_every}): "
            "the tail schedule evaluates sparsely before its final window"
        )
    if method.adversarial and cfg.disc_updates == 0:
        raise UidError(
            f"disc-updates 0 would leave {cfg.method}'s discriminator untrained; give at least 1 (the paper: 5)"
        )
    build_objective(cfg)  # the method's loss and its penalty, built once to fail here
    build_reward(cfg)
    warn_unbounded(cfg)
    log_seconds()  # a bad UIDIL_LOG_SECONDS fails here, not after the run folder exists
    spec = task_spec(cfg.task, cfg.env_kwargs)
    check_steps(cfg.task, cfg.env_kwargs)
    if cfg.disc_obs:
        obs_columns(cfg.disc_obs, spec.obs_dim)  # names columns the task's observations have
    if not method.takes_demos or not demos:
        return None, None, None  # the environment's reward: no demonstrations
    if not cfg.demos:
        raise UidError("--demos is required: a demonstration file made by 'uid demos import' or 'uid demos collect'")
    whole = load(cfg.demos)
    check_fits(spec, whole.obs_dim, whole.act_dim, what=f"demonstration set {cfg.demos}")
    if whole.task and whole.task != cfg.task:
        raise UidError(
            f"demonstration set {cfg.demos} was recorded on {whole.task}, but this run's task is "
            f"{cfg.task}: pass --task {whole.task}, or leave --task out to use the file's task"
        )
    train = build_training_set(whole, cfg.mixing, cfg.per_source)
    return train, train.without_labels(), whole


def warn_unbounded(cfg: TrainConfig) -> bool:
    """Warn (on stderr) about UID's uncorrected risk without a gradient penalty, which diverges (it is
    linear in the agent's logits: results/ablation-discriminator, HalfCheetah-v5 D2 595 +- 247 against
    3626 +- 517 with a penalty of 10). Returns whether it warned."""
    read = fields_read(cfg.method, cfg.learner)
    if "correction" not in read or correction_of(cfg) != "none" or grad_penalty_weight(cfg) > 0:
        return False
    if not get_method(cfg.method).diverges_uncorrected(cfg):
        return False  # measured for the Jensen-Shannon form only
    print(
        f"warning: {cfg.method} with --correction none and no gradient penalty is unbounded in the agent's "
        f"logits and diverged in results/ablation-discriminator; add --grad-penalty 10 (the default) or use "
        f"--correction nnpu",
        file=sys.stderr,
    )
    return True


def train_run(cfg: TrainConfig, overwrite: bool = False, resume: bool = False, progress: bool = True) -> dict[str, Any]:
    """Train one run into ``cfg.out`` and return its summary (also written to ``summary.json``).

    ``overwrite`` replaces a run already there; ``resume`` continues it from
    ``checkpoints/latest.pt`` (online methods); ``progress`` shows progress on stderr (a bar on a
    terminal, plain lines elsewhere). All input checks happen before any file is written.
    """
    if not cfg.out:
        raise UidError("--out is required: the run folder to create")
    run = RunDir(cfg.out)
    method = get_method(cfg.method)
    cfg = resolve_defaults(cfg)  # the folder records the values used, not "the default"
    if resume:
        if not learner_of(method).resumable:
            raise UidError(f"{cfg.method} trains offline in one go and cannot be resumed; rerun it with --overwrite")
        if not run.checkpoint_path.exists():
            raise UidError(f"nothing to resume in {run.path}: no checkpoints/latest.pt")
        run.acquire()  # one writer: a run still training in this folder is not resumed twice
        run.check_inputs(cfg.demos)  # the same demonstrations, by content
    else:
        run.check_new(overwrite)  # refuses a folder another process is writing, even with --overwrite
    had_files = run.path.is_dir() and any(p.name != LOCK_FILE for p in run.path.iterdir())
    try:
        return _train(cfg, run, method, overwrite, resume, progress)
    except Exception:
        if not resume:  # a start that failed before it had anything to keep does not block the next try
            run.discard_failed_start(had_files)
        raise
    finally:
        run.release()


def _train(
    cfg: TrainConfig, run: RunDir, method: Method, overwrite: bool, resume: bool, progress: bool
) -> dict[str, Any]:
    labelled, demos, whole = validate(cfg)
    torch.set_num_threads(1)
    kind = learner_of(method)
    # loaded on the CPU, then copied onto the run's device: a checkpoint resumes on any device
    state = load_torch_data(run.checkpoint_path, "the run's checkpoint") if resume else None
    # built before the folder is written: a method's setup (2IWIL's classifier, T-REX's reward, a clone's windows)
    # can still refuse the demonstrations
    learner = kind(cfg, method, labelled, demos, checkpoint=state)
    if resume:
        learner.check_resume(run)
    else:
        run.create(cfg.to_json(), overwrite)
        run.write_inputs(cfg.demos)
    reporter = ProgressReporter(progress, _label(cfg), learner.budget, unit=kind.unit)
    body = learner.train(run, reporter, resumed=resume)
    summary = make_summary(cfg, body, labelled, whole)
    task = task_summary(run.read_metrics(), kind.final_evaluations(cfg)[0])
    if task:
        summary["task_metrics"] = task
    run.write_summary(summary)
    return summary


def task_summary(rows: list[dict[str, Any]], window: int) -> dict[str, float] | None:
    """The run's task metrics (``eval/task/NAME`` in its metrics: e.g. Nut Assembly's share of episodes that
    reach the handle, ``reached``, and the step of the first reach, ``first_reach_step``) over the evaluations
    its ``final_return`` averages: the last ``window`` (:meth:`~uidil.algorithms.protocol.Learner.final_evaluations`;
    an offline run: its final policy's, 1). None without any."""
    evals = [r for r in rows if "eval/return_mean" in r][-window:]
    names = sorted({k for r in evals for k in r if k.startswith("eval/task/")})
    out = {}
    for k in names:
        vals = np.array([np.nan if r.get(k) is None else float(r[k]) for r in evals])
        if np.isfinite(vals).any():
            out[k[len("eval/task/") :]] = float(np.nanmean(vals))
    return out or None


def make_summary(
    cfg: TrainConfig, body: dict[str, Any], labelled: Demonstrations | None, whole: Demonstrations | None = None
) -> dict[str, Any]:
    """``summary.json`` from the trainer's fields (``body``: steps, eval_returns, timings, ...).

    - ``final_return``: mean of the last ``final_window`` evaluations (offline methods: the final
      policy's evaluation, of ``final_window`` x ``eval_episodes`` episodes);
    - ``return_last100``: mean of the last ``eval_window`` evaluations (all of them if fewer; the
      paper's number with the default window of 100; offline: the final policy's); ``evaluations``:
      how many there were;
    - ``settings``: exactly the fields the method read; ``demo_sources``: the training set's sources
      with their transitions and mean episode return (from the hidden labels; never fed to training),
      and with ``whole`` (the demonstration file) each source's mean return over all the file's episodes.
    """
    body = dict(body)
    returns = body.pop("eval_returns")
    kind = learner_of(get_method(cfg.method))
    # which evaluations the numbers average (offline methods: the final policy's, of final_window x eval_episodes
    # episodes; the evaluations before it are of policies still training)
    n_final, n_last = kind.final_evaluations(cfg)
    final, last = returns[-n_final:], returns[-n_last:]
    own = kind.summary_fields(cfg)
    summary: dict[str, Any] = {
        "method": cfg.method,
        "task": cfg.task,
        "seed": cfg.seed,
        "steps": body.pop("steps"),
        "final_return": float(np.mean(final)) if final else None,
        "final_window": len(final),
        "final_measure": kind.final_measure,
        "return_last100": float(np.mean(last)) if last else None,
        "evaluations": len(returns),
        "eval_schedule": own["eval_schedule"],
        "last_return": returns[-1] if returns else None,
        **body,
        "learner": own["learner"],
        "demos": str(Path(cfg.demos)) if cfg.demos else None,
        "demos_name": (cfg.demos_name or Path(cfg.demos).stem) if cfg.demos else None,
        "mixing": cfg.mixing,
        "env_kwargs": cfg.env_kwargs,
        "settings": settings_read(cfg),
        "demo_sources": demo_sources(labelled, whole) if labelled is not None else None,
        "versions": _versions(),
        "host_cpus": os.cpu_count(),
        **record_stamp(),
    }
    return summary


def demo_sources(labelled: Demonstrations, whole: Demonstrations | None = None) -> list[dict[str, Any]]:
    """Per source of the training set: name, transitions, mean episode return (None where unknown)
    and, given ``whole`` (the file the training set was drawn from), ``file_mean_return``: the mean
    over all the file's episodes of that source. The training set may hold only the start of each
    source (the authors' 1,000 transitions: one episode, or a fallen one), so the file's number is
    the one that says which demonstrator is best. An analysis of the hidden labels, for reports;
    training never sees it."""
    full = {r["name"]: r["mean_return"] for r in whole.source_table()} if whole is not None else {}
    rows = []
    for r in labelled.source_table():
        row = {"name": r["name"], "transitions": r["transitions"], "mean_return": r["mean_return"]}
        if whole is not None:
            row["file_mean_return"] = full.get(r["name"])
        rows.append(row)
    return rows


@functools.lru_cache(maxsize=16)
def file_demo_sources(path: str, mixing: str, per_source: int | None) -> tuple[dict[str, Any], ...] | None:
    """:func:`demo_sources` of the training set that ``mixing`` and ``per_source`` draw from the file
    at ``path``, with the file's per-source returns, as a run's summary records them; None when the
    file cannot be read or mixed."""
    try:
        demos = load(path)
        return tuple(demo_sources(build_training_set(demos, mixing, per_source), demos))
    except (OSError, UidError, ValueError, KeyError):
        return None


def training_set_key(sources: list[dict[str, Any]]) -> list[tuple]:
    """What identifies a training set in a ``demo_sources`` list: each source's name, transitions and
    training-set return (to 3 decimals); not ``file_mean_return``, which only some summaries record."""
    return [
        (
            d.get("name"),
            d.get("transitions"),
            None if d.get("mean_return") is None else round(float(d["mean_return"]), 3),
        )
        for d in sources
    ]


def same_training_set(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> bool:
    """Whether two ``demo_sources`` lists describe the same training set (:func:`training_set_key`)."""
    return training_set_key(a) == training_set_key(b)


def _label(cfg: TrainConfig) -> str:
    return f"{cfg.method} {cfg.task} seed {cfg.seed}"


def _versions() -> dict[str, str]:
    import gymnasium
    import mujoco

    return {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
    }
