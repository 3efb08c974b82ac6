"""The one online loop: every method that trains a policy by interacting with the environment.

Each iteration: collect a batch from the vectorised environments with the current policy; reward
it; one generator update (TRPO or PPO). Where the reward comes from is the method family's:

- ``adversarial`` (UID, GAIL, WAIL, PU-GAIL, 2IWIL, IC-GAIL, WGAIL): the discriminator of
  :class:`uidil.algorithms.adversarial.AdversarialImitation`, updated on the batch first;
- ``reward`` (T-REX, D-REX): a reward function learned once before training (``Method.prepare``);
- ``rl`` (expert training): the environment's own reward.

Evaluations (``eval_episodes`` episodes with the mean action) follow the schedule of
:func:`uidil.config.next_eval_step`, and always happen at the end of training; each writes a row of
``metrics.jsonl`` (mirrored to TensorBoard) and the ``progress.json`` heartbeat.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import threading
import time
from typing import Any, cast

import numpy as np
import torch

from uidil.algorithms.adversarial import AdversarialImitation
from uidil.algorithms.method_types import SETUP_ENV_STEPS
from uidil.algorithms.methods import get_method
from uidil.algorithms.pairs import PairView, clip_actions
from uidil.algorithms.progress import ProgressReporter
from uidil.algorithms.protocol import Learner, RunRecorder
from uidil.algorithms.rex import LearnedReward
from uidil.config import TrainConfig, check_choice, next_eval_step
from uidil.data import Demonstrations
from uidil.device import resolve_device
from uidil.envs.registry import task_spec
from uidil.envs.vector import Collector
from uidil.errors import RunInterrupted, TrainingDiverged, UidError
from uidil.nets import GaussianPolicy, NumpyActor, RunningNorm, ValueNet
from uidil.rl import GENERATORS, PPO, TRPO, Rollout
from uidil.rl.bc_term import BCTerm, bc_weight
from uidil.runs import RunDir, atomic_torch_save, atomic_write_text


class OnlineTrainer:
    """Policy, value function, generator learner and the family's reward source, with every piece
    of training state (step counters, the random generator, evaluation returns) for checkpoints.

    ``labelled``: the training set with its hidden labels (analyses, and methods that declare
    ``reads_quality``); ``demos``: the same rows without labels (None for ``rl``).
    """

    def __init__(
        self,
        cfg: TrainConfig,
        labelled: Demonstrations | None,
        demos: Demonstrations | None,
        checkpoint: dict[str, Any] | None = None,
    ) -> None:
        """``checkpoint``: the state a resumed run will load (:meth:`load_state_dict`, still to be called);
        a reward method then takes its learned reward from it instead of fitting one again."""
        self.cfg = cfg
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        self.spec = task_spec(cfg.task, cfg.env_kwargs)
        d, a = self.spec.obs_dim, self.spec.act_dim
        self.method = get_method(cfg.method)
        #: where the networks live and update (--device); environments and rollouts stay on the CPU
        self.device = resolve_device(cfg.device)
        self.policy = GaussianPolicy(d, a, cfg.hidden, cfg.log_std_init, cfg.obs_norm, cfg.policy_mean == "tanh").to(
            self.device
        )
        self.value = ValueNet(d, cfg.hidden, norm=self.policy.norm).to(self.device)
        #: metrics of the policy's initialisation (--init-policy bc), logged with every evaluation
        self.init_metrics: dict[str, float] = {}
        if cfg.init_policy == "bc" and checkpoint is None:  # resuming: the checkpoint's policy instead
            assert demos is not None
            self.init_metrics = init_policy_by_bc(self.policy, demos, cfg, self.spec.action_low, self.spec.action_high)
        #: the pairs as the discriminator sees them (--disc-obs, --disc-actions)
        self.pairs = PairView.of(cfg, d, self.spec.action_low, self.spec.action_high)
        #: adversarial methods: the discriminator and the method's pieces
        self.imitation: AdversarialImitation | None = None
        if self.method.adversarial:
            assert demos is not None
            self.imitation = AdversarialImitation(cfg, self.method, labelled, demos, self.disc_input, self.rng)
        check_choice(cfg, "learner")
        self.learner: TRPO | PPO = GENERATORS[cfg.learner].build(self.policy, self.value, cfg, cfg.seed)
        #: --bc-term: a BC term of the demonstrations kept in the policy objective (uidil.rl.bc_term)
        self.bc_term: BCTerm | None = None
        if cfg.bc_term > 0:
            if demos is None:
                raise UidError(
                    f"--bc-term {cfg.bc_term} keeps a cloning term of the demonstrations in the policy objective; "
                    f"{cfg.method} has none: give an imitation method (gail, uid-gail, ...) with --demos"
                )
            self.bc_term = BCTerm(
                self.policy,
                demos.observations,
                clip_actions(demos.actions, self.spec.action_low, self.spec.action_high),
                cfg.bc_term,
                cfg.bc_term_decay,
                seed=cfg.seed,
            )
        #: reward-learning methods: the learned reward (obs, act) -> r, from ``prepare``
        self.fixed_reward = None
        self.prepare_metrics: dict[str, float] = {}
        if self.method.prepare is not None and checkpoint is not None and "learned_reward" in checkpoint:
            # resuming: the reward this run has been optimising (a new fit may differ on other hardware)
            self.fixed_reward = LearnedReward.from_state_dict(checkpoint["learned_reward"])
            self.prepare_metrics = dict(checkpoint.get("prepare_metrics", {}))
        elif self.method.prepare is not None:
            # the labelled set only for methods that declare they read demonstration quality (T-REX)
            quality = labelled if self.method.reads_quality else None
            self.fixed_reward, self.prepare_metrics = self.method.prepare(cfg, quality, demos)
        # With worker processes the cores are idle during updates, so torch may use them all;
        # in-process runs (tests, the fast preset) stay on one thread.
        self.update_threads = cfg.torch_threads or (max(1, os.cpu_count() or 1) if cfg.num_workers > 0 else 1)
        self.horizon = max(1, math.ceil(cfg.batch_size / cfg.num_envs))
        self.step = 0
        self.iteration = 0
        self.train_time = 0.0
        #: CPU seconds of this process in the training iterations (with in-process environments, num_workers 0,
        #: the whole cost of training, whatever else the machine runs: benchmarks/label_free_speed.py)
        self.train_cpu = 0.0
        #: wall seconds of earlier sessions of this run (resume adds them up)
        self.wall_time = 0.0
        self.eval_returns: list[float] = []
        self.next_eval = next_eval_step(cfg, 0)
        self.next_ckpt = cfg.checkpoint_every
        self.train_episode_returns: list[float] = []
        self.collector_state: list[dict[str, Any]] | None = None

    # ------------------------------------------------------------------ pieces of one iteration
    def disc_input(self, obs: np.ndarray, actions: np.ndarray) -> torch.Tensor:
        """(s, a) pairs ``[B, k + act_dim]`` as the discriminator sees them (:attr:`pairs`), on the networks' device."""
        return self.pairs.tensor(obs, actions, self.device)

    def collect(self, collector: Collector) -> Rollout:
        arrays, episodes = collector.collect(NumpyActor(self.policy))
        self.train_episode_returns.extend(r for _, r, _ in episodes)
        return Rollout(**arrays)

    def reward(self, buf: Rollout) -> dict[str, float]:
        """Set ``buf.rewards`` from the family's reward source (updating the discriminator first)."""
        shape = buf.env_rewards.shape
        if self.imitation is not None:
            agent_x = self.disc_input(buf.flat("obs"), buf.flat("actions"))
            metrics = self.imitation.update(agent_x, self.policy, self.step)
            buf.rewards = self.imitation.reward(agent_x).reshape(shape)
            return metrics
        if self.fixed_reward is not None:
            buf.rewards = self.fixed_reward(buf.flat("obs"), buf.flat("actions")).reshape(shape)
        else:
            buf.rewards = buf.env_rewards
        return {}

    def iterate(self, collector: Collector) -> dict[str, float]:
        torch.set_num_threads(1)
        buf = self.collect(collector)
        # The environment workers are idle during the updates: let torch use every core.
        torch.set_num_threads(self.update_threads)
        metrics = self.reward(buf)
        aux = self.bc_term(self.iteration) if self.bc_term is not None else None
        metrics.update(self.learner.update(buf, aux))
        if self.bc_term is not None:
            metrics["bc_term/weight"] = bc_weight(self.iteration, self.cfg.bc_term, self.cfg.bc_term_decay)
        if self.cfg.obs_norm:
            cast(RunningNorm, self.policy.norm).update(buf.flat("obs"))  # the policy was built with cfg.obs_norm
        metrics["reward/mean"] = float(cast(np.ndarray, buf.rewards).mean())  # self.reward(buf) set it
        self.step += buf.num_steps
        self.iteration += 1
        return metrics

    def evaluation_metrics(self) -> dict[str, float]:
        """What every evaluation row adds besides the returns: analyses and setup metrics."""
        out = self.imitation.evaluation_metrics() if self.imitation is not None else {}
        return {**out, **self.prepare_metrics, **self.init_metrics}

    @property
    def steps_per_second(self) -> float:
        return self.step / max(self.train_time, 1e-9)

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        s = {
            "task": self.cfg.task,  # checked against config.json when the run is loaded (uidil.load_policy)
            "policy": self.policy.state_dict(),
            "value": self.value.state_dict(),
            "learner": self.learner.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "step": self.step,
            "iteration": self.iteration,
            "train_time": self.train_time,
            "train_cpu": self.train_cpu,
            "wall_time": self.wall_time,
            "eval_returns": self.eval_returns,
            "next_eval": self.next_eval,
            "next_ckpt": self.next_ckpt,
            "config": dataclasses.asdict(self.cfg),
            "train_episode_returns": self.train_episode_returns[-20:],
        }
        if self.imitation is not None:
            s.update(self.imitation.state_dict())
        if isinstance(self.fixed_reward, LearnedReward):
            s["learned_reward"] = self.fixed_reward.state_dict()
            s["prepare_metrics"] = dict(self.prepare_metrics)
        if self.init_metrics:
            s["init_metrics"] = dict(self.init_metrics)
        if self.bc_term is not None:
            s["bc_term"] = self.bc_term.state_dict()
        return s

    def load_state_dict(self, s: dict[str, Any]) -> None:
        self.policy.load_state_dict(s["policy"])
        self.value.load_state_dict(s["value"])
        self.learner.load_state_dict(s["learner"])
        if self.imitation is not None:
            self.imitation.load_state_dict(s)
        self.rng.bit_generator.state = s["rng"]
        torch.set_rng_state(s["torch_rng"])
        self.wall_time = s.get("wall_time", 0.0)
        self.train_cpu = s.get("train_cpu", 0.0)
        for k in ("step", "iteration", "train_time", "eval_returns", "next_ckpt"):
            setattr(self, k, s[k])
        self.train_episode_returns = list(s.get("train_episode_returns", []))
        self.init_metrics = dict(s.get("init_metrics", {}))
        if self.bc_term is not None:
            self.bc_term.load_state_dict(s["bc_term"])
        #: the environments' snapshot (``Collector.get_state``), restored by the loop
        self.collector_state = s.get("collector")
        # the schedule may depend on the budget, which a resumed run may extend
        self.next_eval = next_eval_step(self.cfg, self.step)


class OnlineLearner(Learner):
    """The online methods' learner (adversarial, reward-learning, RL): an :class:`OnlineTrainer` run by
    :func:`train_online`, resumable from its checkpoint; ``step`` counts environment steps, and the reported
    number is the mean of the last ``final_window`` evaluations."""

    resumable = True
    unit = "step"
    final_measure = "mean of the last final_window evaluations"

    def prepare(self) -> None:
        self.trainer = OnlineTrainer(self.cfg, self.labelled, self.demos, checkpoint=self.checkpoint)
        if self.checkpoint is not None:
            self.trainer.load_state_dict(self.checkpoint)

    @property
    def budget(self) -> int:
        return self.cfg.steps

    @classmethod
    def final_evaluations(cls, cfg: TrainConfig) -> tuple[int, int]:
        return cfg.final_window, cfg.eval_window

    @classmethod
    def summary_fields(cls, cfg: TrainConfig) -> dict[str, Any]:
        return {"eval_schedule": cfg.eval_schedule, "learner": cfg.learner}

    def check_resume(self, run: RunDir) -> None:
        step, cfg = self.trainer.step, self.cfg
        if step >= cfg.steps and run.summary_path.exists():
            raise UidError(
                f"{run.path} already finished ({step:,} steps); pass a larger --steps with --resume to train it longer"
            )
        if cfg.steps < step:
            raise UidError(
                f"--steps {cfg.steps:,} is below {run.path}'s progress ({step:,} steps trained): give at least "
                f"{step:,}, or leave --steps out to finish the run"
            )
        run.truncate_metrics(step)
        if run.read_config().get("steps") != cfg.steps:  # --resume --steps N: the folder says N
            atomic_write_text(run.config_path, cfg.to_json() + "\n")

    def train(self, run: RunDir, reporter: ProgressReporter, resumed: bool = False) -> dict[str, Any]:
        return train_online(self.trainer, run, reporter, resumed=resumed)


#: share of the demonstrations held out (blocks of 50 rows) to stop the cloning of --init-policy bc
INIT_HOLDOUT = 0.2


def init_split(
    demos: Demonstrations, seed: int, low: Any, high: Any
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """``--init-policy bc``'s pairs: (training obs, actions clipped to [low, high], the held-out (obs, act) or None),
    :data:`INIT_HOLDOUT` of the blocks held out by the run's ``seed``."""
    from uidil.algorithms.offline import split_holdout

    obs, act, _, validation = split_holdout(
        demos.observations, clip_actions(demos.actions, low, high), INIT_HOLDOUT, seed
    )
    return obs, act, validation


def init_policy_by_bc(
    policy: GaussianPolicy, demos: Demonstrations, cfg: TrainConfig, low: Any, high: Any
) -> dict[str, float]:
    """``--init-policy bc``: fit ``policy``'s mean (and observation normaliser) to the demonstrations by
    behavioural cloning (:func:`uidil.algorithms.bc.fit_bc`, ``bc_steps`` steps, early stopping on
    :data:`INIT_HOLDOUT` of the blocks), then put its log std back where it started, so that the learner
    explores as it would from a random policy. Returns ``init/val_mse`` and ``init/selected_step``."""
    from uidil.algorithms.bc import fit_bc

    obs, act, validation = init_split(demos, cfg.seed, low, high)
    start_std = policy.log_std.detach().clone()
    device = policy.log_std.device
    policy.to("cpu")
    info = fit_bc(policy, obs, act, steps=cfg.bc_steps, seed=cfg.seed, validation=validation)
    with torch.no_grad():
        policy.log_std.copy_(start_std.cpu())
    policy.to(device)
    return {
        "init/val_mse": float(info.get("bc/val_mse", float("nan"))),
        "init/selected_step": float(info.get("bc/selected_step", cfg.bc_steps)),
    }


def train_online(
    trainer: OnlineTrainer, run: RunDir, reporter: ProgressReporter, resumed: bool = False
) -> dict[str, Any]:
    """The loop: train ``trainer`` (fresh, or ``resumed`` from its checkpoint) up to its budget into
    the run folder ``run``; returns the summary fields of the training itself."""
    cfg = trainer.cfg
    record = RunRecorder(run, cfg, cfg.steps, trainer.eval_returns, resume_step=trainer.step if resumed else None)
    collector = Collector(
        cfg.task,
        cfg.num_envs,
        trainer.horizon,
        cfg.eval_episodes,
        cfg.env_kwargs,
        seed=cfg.seed + 1000 * trainer.iteration,
        num_workers=cfg.num_workers,
    )
    if resumed and trainer.collector_state is not None:
        # continue the environments mid-episode, exactly where the checkpoint left them
        collector.set_state(trainer.collector_state)
    started = record.started
    wall_before = trainer.wall_time
    eval_time = 0.0

    finished = False
    stop = _StopSignals()
    try:
        reporter.start(trainer.step)
        while trainer.step < cfg.steps:
            if stop.signum is not None:
                _stop_with_checkpoint(trainer, collector, run, wall_before + time.perf_counter() - started, stop.signum)
            t0, c0 = time.perf_counter(), time.process_time()
            metrics = trainer.iterate(collector)
            trainer.train_time += time.perf_counter() - t0
            trainer.train_cpu += time.process_time() - c0
            check_finite(trainer, metrics, run)
            if trainer.step >= trainer.next_eval or trainer.step >= cfg.steps:
                t1 = time.perf_counter()
                task: dict[str, np.ndarray] = {}
                returns, lengths = collector.evaluate(NumpyActor(trainer.policy), task, seed=record.next_seed)
                tail = {
                    "train/episode_return": float(np.mean(trainer.train_episode_returns[-20:]))
                    if trainer.train_episode_returns
                    else None,
                    "train/steps_per_second": trainer.steps_per_second,
                    **metrics,
                    **trainer.evaluation_metrics(),
                }
                state = {"policy": trainer.policy.state_dict()}
                record.evaluation(trainer.step, returns, lengths, task, state, {"iteration": trainer.iteration}, tail)
                trainer.next_eval = next_eval_step(cfg, trainer.step)
                eval_time += time.perf_counter() - t1
            if trainer.step >= trainer.next_ckpt or trainer.step >= cfg.steps:
                while trainer.next_ckpt <= trainer.step:
                    trainer.next_ckpt += cfg.checkpoint_every
                trainer.wall_time = wall_before + time.perf_counter() - started
                record.checkpoint({**trainer.state_dict(), "collector": collector.get_state()})
                if not trainer.method.takes_demos:  # RL on the environment's reward: an expert
                    _expert_snapshot(run, trainer)
            reporter.update(trainer.step, record.last_return, trainer.steps_per_second)
        finished = True
    finally:
        stop.restore()
        reporter.stop(trainer.step, record.last_return, trainer.steps_per_second, finished=finished)
        collector.close()
        record.close()
    setup = int(trainer.evaluation_metrics().get(SETUP_ENV_STEPS, 0))
    return {
        "steps": trainer.step,
        # outside evaluation: the loop's steps and any setup's rollouts (uid-ref's reference, D-REX's)
        "env_steps": trainer.step + setup,
        "eval_returns": list(trainer.eval_returns),
        "steps_per_second": trainer.steps_per_second,
        "train_seconds": trainer.train_time,
        "train_cpu_seconds": trainer.train_cpu,
        "wall_seconds": wall_before + time.perf_counter() - started,
        "eval_seconds": eval_time,
    }


def check_finite(trainer: OnlineTrainer, metrics: dict[str, Any], run: RunDir) -> None:
    """Divergence guard: a NaN or infinity in a loss, the reward or the networks' parameters stops the
    run, naming the step and the quantity; the last checkpoint (from before) is kept as it was."""
    bad = next(((k, v) for k, v in metrics.items() if isinstance(v, float) and not math.isfinite(v)), None)
    if bad is None:
        for name, net in (("policy", trainer.policy), ("value", trainer.value)):
            for pname, p in net.named_parameters():
                if not torch.isfinite(p).all():
                    bad = (f"{name} parameter {pname}", float("nan"))
                    break
            if bad:
                break
    if bad is None:
        return
    kept = (
        f"the last good checkpoint ({run.checkpoint_path}) is kept"
        if run.checkpoint_path.exists()
        else "no checkpoint had been written yet"
    )
    raise TrainingDiverged(
        f"training diverged at step {trainer.step:,} (iteration {trainer.iteration}): {bad[0]} is "
        f"{bad[1]}; {kept}. Try a smaller learning rate or step size, or a gradient penalty"
    )


class _StopSignals:
    """SIGINT / SIGTERM during training ask the loop to stop at the end of the current iteration, where
    the state is whole, and to checkpoint first; a second signal stops at once."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old: dict[int, Any] = {}
        if threading.current_thread() is not threading.main_thread():
            return  # signal handlers can only be set in the main thread
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum: int, frame: Any) -> None:
        if self.signum is not None:
            self.restore()
            raise KeyboardInterrupt
        self.signum = signum

    def restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}


def _stop_with_checkpoint(trainer: OnlineTrainer, collector: Collector, run: RunDir, wall: float, signum: int) -> None:
    name = signal.Signals(signum).name
    resume = f"uid train --out {run.path} --resume"
    try:
        state = collector.get_state()
    except (OSError, EOFError, ValueError):  # the environment workers got the signal too and are gone
        raise RunInterrupted(
            f"stopped by {name} at step {trainer.step:,}; the environment workers had stopped, so the "
            f"last periodic checkpoint is kept; continue with: {resume}",
            128 + signum,
        ) from None
    trainer.wall_time = wall
    atomic_torch_save({**trainer.state_dict(), "collector": state}, run.checkpoint_path)
    raise RunInterrupted(
        f"stopped by {name} at step {trainer.step:,}, checkpoint saved; continue with: {resume}", 128 + signum
    )


def _expert_snapshot(run: RunDir, trainer: OnlineTrainer) -> None:
    """Expert training keeps every checkpoint's policy with its evaluation return (for D1) and
    ``expert.json`` listing them; the last one is the expert."""
    import json

    ret = trainer.eval_returns[-1] if trainer.eval_returns else None
    rel = f"checkpoints/step_{trainer.step}.pt"
    atomic_torch_save({"policy": trainer.policy.state_dict(), "step": trainer.step, "eval_return": ret}, run.path / rel)
    index = run.path / "expert.json"
    info = json.loads(index.read_text()) if index.exists() else {"checkpoints": []}
    info["checkpoints"] = [c for c in info["checkpoints"] if c["step"] < trainer.step]
    info["checkpoints"].append({"path": rel, "step": trainer.step, "eval_return": ret})
    info.update(task=trainer.cfg.task, env_kwargs=trainer.cfg.env_kwargs, final=rel)
    atomic_write_text(index, json.dumps(info, indent=2) + "\n")
