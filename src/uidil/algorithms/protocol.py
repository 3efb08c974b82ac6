"""The trainer protocol: what every learner of a run (:mod:`uidil.algorithms.online`'s loop, :mod:`uidil.algorithms.
offline`'s fits) is to :func:`uidil.algorithms.run.train_run`, and the run recorder they share.

- :class:`Learner`: one run's training behind one interface. It is built before the run folder is written (a
  method's setup can still refuse the demonstrations), checks a resume against the folder, trains into it, and says
  which of its evaluations the run's reported numbers average (:meth:`Learner.final_evaluations`).
- :class:`RunRecorder`: the run folder's record of training. Each evaluation's episodes are seeded by
  :func:`evaluation_seed` (the same episodes for every method of a seed), its row goes to ``metrics.jsonl`` (and
  TensorBoard), its policy to ``best.pt`` when it beats the earlier ones, and the ``progress.json`` heartbeat is
  written; checkpoints go through it too.

The learners are listed by name in :data:`uidil.algorithms.trainers.TRAINERS`; a method's row names its own
(:attr:`uidil.algorithms.method_types.Method.trainer`).
"""

from __future__ import annotations

import abc
import time
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from uidil.config import TrainConfig
from uidil.envs.vector import task_means
from uidil.errors import UidError
from uidil.runs import MetricsLog, RunDir, atomic_torch_save

if TYPE_CHECKING:
    from uidil.algorithms.method_types import Method
    from uidil.algorithms.progress import ProgressReporter
    from uidil.data import Demonstrations

#: evaluation k of a run of seed s seeds its episodes from s + EVAL_SEED + k * eval_episodes
EVAL_SEED = 10_000


def evaluation_seed(cfg: TrainConfig, k: int) -> int:
    """The first episode seed of a run's evaluation ``k`` (0-based): the evaluations of every method of one seed
    play the same episodes, and never a training episode's seed."""
    return cfg.seed + EVAL_SEED + k * cfg.eval_episodes


class RunRecorder:
    """Writes a run's training record into its folder ``run``, for a budget of ``budget`` steps (the heartbeat's
    denominator). ``returns``: the evaluations' mean returns so far, extended in place (a resumed online run passes
    its checkpoint's list); ``resume_step``: a resumed run's step (TensorBoard hides later rows of the session
    before). ``time`` in each row counts from the recorder's creation."""

    def __init__(
        self,
        run: RunDir,
        cfg: TrainConfig,
        budget: int,
        returns: list[float] | None = None,
        resume_step: int | None = None,
    ) -> None:
        self.run, self.cfg, self.budget = run, cfg, int(budget)
        self.returns: list[float] = returns if returns is not None else []
        self.log = MetricsLog(run, resume_step=resume_step)
        self.started = time.perf_counter()

    @property
    def next_seed(self) -> int:
        """The episode seed of the next evaluation (:func:`evaluation_seed`)."""
        return evaluation_seed(self.cfg, len(self.returns))

    @property
    def last_return(self) -> float | None:
        return self.returns[-1] if self.returns else None

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.started

    def evaluation(
        self,
        step: int,
        returns: np.ndarray,
        lengths: np.ndarray,
        task: dict[str, np.ndarray],
        state: dict[str, Any],
        head: dict[str, Any] | None = None,
        tail: dict[str, Any] | None = None,
    ) -> float:
        """Record one evaluation at ``step``: episode ``returns`` [E] and ``lengths`` [E], the task's own metrics
        ``task`` (name -> [E]), the evaluated policy's checkpoint entries ``state`` (kept as ``best.pt`` when its
        mean return beats every earlier one); ``head`` fields go right after ``step`` in the row, ``tail`` after
        the evaluation's. Returns the mean return."""
        mean = float(returns.mean())
        self.run.save_best(state, step, mean, self.returns)
        self.returns.append(mean)
        self.log.append(
            {
                "step": step,
                **(head or {}),
                "eval/return_mean": mean,
                "eval/return_std": float(returns.std()),
                "eval/length_mean": float(lengths.mean()),
                **{f"eval/task/{k}": v for k, v in task_means(task).items()},
                **(tail or {}),
                "time": self.elapsed,
            }
        )
        self.run.write_progress(step, self.budget, mean)
        return mean

    def checkpoint(self, state: dict[str, Any]) -> None:
        """Write ``checkpoints/latest.pt`` atomically (a crash leaves the previous one)."""
        atomic_torch_save(state, self.run.checkpoint_path)

    def close(self) -> None:
        self.log.close()


class Learner(abc.ABC):
    """One run's training, as :func:`uidil.algorithms.run.train_run` drives it: built (``__init__``) before the run
    folder is written, so that a method's setup can refuse its inputs first; then :meth:`check_resume` (a resumed
    run) and :meth:`train`. Subclasses: :class:`uidil.algorithms.online.OnlineLearner`,
    :class:`uidil.algorithms.offline.OfflineLearner`."""

    #: whether a run can continue from ``checkpoints/latest.pt`` (``uid train --resume``)
    resumable: ClassVar[bool] = False
    #: what the budget counts (the progress line's unit)
    unit: ClassVar[str] = "step"
    #: the summary's ``final_measure``: what ``final_return`` is
    final_measure: ClassVar[str] = ""

    def __init__(
        self,
        cfg: TrainConfig,
        method: Method,
        labelled: Demonstrations | None,
        demos: Demonstrations | None,
        checkpoint: dict[str, Any] | None = None,
    ) -> None:
        """``labelled``: the training set with its hidden labels (analyses, and methods that declare
        ``reads_quality``); ``demos``: the same rows unlabeled (None for RL on the environment's reward);
        ``checkpoint``: the state of the run being resumed. Then :meth:`prepare`."""
        self.cfg, self.method, self.labelled, self.demos, self.checkpoint = cfg, method, labelled, demos, checkpoint
        self.prepare()

    @abc.abstractmethod
    def prepare(self) -> None:
        """Build what training needs (a method's setup, the networks; a resumed run's state), refusing inputs the
        method cannot use: this runs before the run folder is written."""

    def check_resume(self, run: RunDir) -> None:
        """Refuse a resume that cannot continue (a finished run, a budget below its progress); may update the
        folder's configuration to the new budget. A learner that cannot resume refuses every one."""
        raise UidError(f"{self.__class__.__name__} cannot resume {run.path}")

    @property
    @abc.abstractmethod
    def budget(self) -> int:
        """The steps the run trains for (its method's :attr:`~uidil.algorithms.method_types.Method.budget`)."""

    @abc.abstractmethod
    def train(self, run: RunDir, reporter: ProgressReporter, resumed: bool = False) -> dict[str, Any]:
        """Train into ``run``; returns the summary fields of the training itself: ``steps``, ``env_steps``,
        ``eval_returns`` and the timings."""

    @classmethod
    @abc.abstractmethod
    def final_evaluations(cls, cfg: TrainConfig) -> tuple[int, int]:
        """How many of the last evaluations ``final_return`` and ``return_last100`` average."""

    @classmethod
    def summary_fields(cls, cfg: TrainConfig) -> dict[str, Any]:
        """The learner's own summary fields: ``eval_schedule`` and ``learner`` (None where they mean nothing)."""
        return {"eval_schedule": None, "learner": None}
