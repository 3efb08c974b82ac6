"""The Python API: train from a :class:`TrainConfig`, load and use a trained policy.

```python
import uidil

demos = uidil.load_demonstrations("d2.h5")           # or uidil.Demonstrations.from_arrays(...)
cfg = uidil.TrainConfig(method="uid-gail", task="HalfCheetah-v5", steps=1_000_000, out="runs/uid0")
summary = uidil.train(cfg, demos)                    # the run folder is summary["run_dir"]
policy = uidil.load_policy(summary["run_dir"])       # checkpoint="best" for the best evaluation
action, _ = policy.predict(obs)                      # one observation or a batch, as in SB3
policy.save("uid0-policy.pt")                        # weights with the observation normaliser
```
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

from uidil.algorithms.methods import clone_policy
from uidil.algorithms.sequence import (
    ChunkGaussianPolicy,
    ClonePolicy,
    RecurrentGaussianPolicy,
    actor_for,
    make_clone,
    policy_kind,
)
from uidil.config import BC_POLICIES, TrainConfig
from uidil.data.demos import Demonstrations
from uidil.data.formats import load as _load_file
from uidil.data.formats import save as _save_file
from uidil.errors import UidError
from uidil.fileio import atomic_path
from uidil.history import ObservationHistory
from uidil.nets import GaussianPolicy

#: ``format`` key of a policy file written by :meth:`Policy.save`
POLICY_FORMAT = "uidil-policy"
CHECKPOINTS = ("latest", "best")


def load_demonstrations(path: str | Path) -> Demonstrations:
    """A demonstration set from a uidil file (``uid demos import`` / ``collect`` / ``mix`` make them),
    or one shipped with the package by name: ``halfcheetah-v5-d2``, ``halfcheetah-v5-d1``."""
    if not isinstance(path, (str, Path)):
        raise UidError(
            f"load_demonstrations takes a file path or a shipped set's name (e.g. 'halfcheetah-v5-d2'), "
            f"got {type(path).__name__}"
        )
    return _load_file(path)  # formats.load resolves a shipped set's name (uidil.data.shipped)


def train(
    config: TrainConfig,
    demos: Demonstrations | str | Path | None = None,
    *,
    overwrite: bool = False,
    resume: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Train one run into ``config.out`` (a run folder, as ``uid train`` writes it).

    ``demos``: a :class:`Demonstrations` object (saved into the run folder as ``demos.h5``, so that
    the run can be resumed), a path to a demonstration file, or None to use ``config.demos``
    (RL on the environment's reward needs none). Every check happens before training. Returns the
    summary (``summary.json``) with ``run_dir``, the run folder.
    """
    from uidil.algorithms.run import train_run
    from uidil.data.shipped import resolve as shipped_or_path

    if not isinstance(config, TrainConfig):
        raise UidError(f"config must be a uidil.TrainConfig, got {type(config).__name__}")
    config = _with_preset(config)
    for name, example in (("task", "HalfCheetah-v5"), ("method", "uid-gail")):
        value = getattr(config, name)
        if not isinstance(value, str) or not value:
            raise UidError(f"config.{name} must be a name such as {example!r}, got {value!r}")
    if demos is not None and not isinstance(demos, (Demonstrations, str, Path)):
        raise UidError(f"demos must be a uidil.Demonstrations, a file path or None, got {type(demos).__name__}")
    _check_explicit_reads(config)
    if not config.out:
        raise UidError("config.out is required: the run folder to create, e.g. TrainConfig(..., out='runs/uid0')")
    out = Path(config.out).expanduser().resolve()
    existed = out.exists()
    had_marker = (out / ".uidil-run").exists()
    made: Path | None = None
    if isinstance(demos, Demonstrations):
        if resume:
            raise UidError("resume continues the run folder's own demonstrations: pass demos=None with resume=True")
        from uidil.runs import RunDir

        RunDir(out).check_new(overwrite)
        from uidil.runs import RUN_MARKER, write_marker

        out.mkdir(parents=True, exist_ok=True)
        write_marker(out, RUN_MARKER)  # before demos.h5: the folder is uidil's from its first file
        made = _save_file(demos, out / "demos.h5", overwrite=True)
        cfg = dataclasses.replace(config, out=str(out), demos=str(made))
    elif demos is not None:
        cfg = dataclasses.replace(config, out=str(out), demos=str(shipped_or_path(demos).expanduser().resolve()))
    else:
        demos_path = str(shipped_or_path(config.demos).expanduser().resolve()) if config.demos else ""
        cfg = dataclasses.replace(config, out=str(out), demos=demos_path)
    try:
        summary = train_run(cfg, overwrite=overwrite, resume=resume, progress=progress)
    except UidError:
        if made is not None and not (out / "config.json").exists():  # refused before training: leave nothing
            made.unlink(missing_ok=True)
            if not existed:
                shutil.rmtree(out, ignore_errors=True)
            elif not had_marker:
                (out / ".uidil-run").unlink(missing_ok=True)
        raise
    return {**summary, "run_dir": str(out)}


def _with_preset(config: TrainConfig) -> TrainConfig:
    """``config`` with its ``preset`` applied to every field still at its default (what
    :meth:`TrainConfig.from_preset` and ``uid train --preset`` do), so that ``TrainConfig(preset="fast", ...)`` runs
    the fast preset it records; an unknown preset is refused."""
    from uidil.config import apply_preset  # which refuses an unknown preset

    default = TrainConfig()
    explicit = {f.name for f in dataclasses.fields(config) if getattr(config, f.name) != getattr(default, f.name)}
    return apply_preset(config, config.preset, explicit - {"preset"})


def _check_explicit_reads(config: TrainConfig) -> None:
    """The command line's rule for a configuration built in Python: a field the method does not read
    may not be set (to a value other than its default and its preset's), e.g. ``divergence="kl"`` with
    ``gail``; and ``hidden`` must be layer sizes."""
    from uidil.algorithms.reads import check_reads
    from uidil.config import FIELDS, PRESETS

    hidden = config.hidden
    if (
        not isinstance(hidden, (tuple, list))
        or not hidden
        or not all(isinstance(h, int) and not isinstance(h, bool) and h > 0 for h in hidden)
    ):
        raise UidError(f"hidden must be layer sizes such as (100, 100), got {hidden!r}")
    preset = PRESETS.get(config.preset, {})
    explicit = set()
    for name, f in FIELDS.items():
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default  # type: ignore[misc]
        value = getattr(config, name)
        if value != default and value != preset.get(name, default):
            explicit.add(name)
    check_reads(config, explicit, where="in the TrainConfig")


class Policy:
    """A trained policy: its network(s) with the observation normaliser, and its task's action bounds.

    ``predict(observation, deterministic=True)`` takes one observation ``[obs_dim]`` or a batch
    ``[B, obs_dim]`` and returns ``(action, None)`` like Stable-Baselines3's ``predict`` (the second
    item is the recurrent state, which these policies keep themselves, see below): the mean action, or a
    sample with ``deterministic=False``, clipped to the action space as the simulator receives it. A BCND
    policy is its ensemble: the members' mean, or one member's sample per row.

    A policy trained with an observation history (``history`` = K > 0, ``--bc-history``) keeps each row's last
    K observations itself (:class:`uidil.history.ObservationHistory`), and a recurrent or chunking clone
    (``kind`` ``rnn`` / ``chunk``: bc-rnn, bc-chunk, ``--bc-policy``) each row's LSTM state or pending chunks
    (:mod:`uidil.algorithms.sequence`; in an ensemble every member its own): pass ``episode_start`` (a bool, or
    [B] bools) to ``predict`` at each episode's first observation, or call :meth:`start_episodes` after resetting.
    A call with a batch of another size than the last starts every row afresh.
    """

    def __init__(
        self,
        networks: list[ClonePolicy],
        *,
        task: str,
        env_kwargs: dict[str, Any] | None,
        action_low: np.ndarray,
        action_high: np.ndarray,
        info: dict[str, Any] | None = None,
        seed: int | None = None,
        history: int = 0,
    ) -> None:
        if not networks:
            raise UidError("a policy needs at least one network")
        kinds = {policy_kind(net) for net in networks}
        if len(kinds) > 1:
            raise UidError(f"an ensemble's members must share one architecture, got {', '.join(sorted(kinds))}")
        if history < 0 or int(networks[0].obs_dim) % (history + 1):
            raise UidError(f"a history of {history} steps does not fit networks of input size {networks[0].obs_dim}")
        self.networks = networks
        self.task = task
        self.env_kwargs = dict(env_kwargs or {})
        self.action_low = np.asarray(action_low, np.float32)
        self.action_high = np.asarray(action_high, np.float32)
        self.info = dict(info or {})
        #: ``mlp``, ``rnn`` or ``chunk`` (:data:`uidil.config.BC_POLICIES`): what the networks are
        self.kind = kinds.pop()
        self._actors = [actor_for(net) for net in networks]
        self._rng = np.random.default_rng(seed)
        first = networks[0]
        self.history = int(history)
        self.obs_dim = int(first.obs_dim) // (self.history + 1)
        self.act_dim = int(first.log_std.shape[0])
        self._stack = ObservationHistory(self.history) if self.history else None

    def start_episodes(self) -> None:
        """Forget the observation history and the recurrent state or chunks: the next call starts new episodes."""
        if self._stack is not None:
            self._stack.start_episodes()
        if self.kind != "mlp":
            for actor in self._actors:
                actor.start_episodes()

    def _flags(self, starts: Any, n: int) -> np.ndarray | None:
        """``episode_start`` as [n] bools (None: no row starts an episode here), refused unless one or n of them."""
        if starts is None:
            return None
        given = np.asarray(starts)
        if given.ndim > 1 or (given.ndim == 1 and given.shape[0] not in (1, n)):
            raise UidError(
                f"episode_start must be one bool or {n} (one per observation of the batch), got shape {given.shape}"
            )
        return np.broadcast_to(given.astype(bool), (n,))

    def _rows(self, obs: np.ndarray, flags: np.ndarray | None = None) -> np.ndarray:
        """The networks' input rows for observations ``obs`` [B, obs_dim] (themselves, or with the history), the
        rows flagged in ``flags`` [B] starting their episodes (their history, recurrent state or chunks forgotten)."""
        if self.kind != "mlp":
            for actor in self._actors:
                actor.restart(flags)
        if self._stack is None:
            return obs
        return self._stack.push(obs, flags)

    def __repr__(self) -> str:
        members = f", ensemble of {len(self.networks)}" if len(self.networks) > 1 else ""
        past = f", history={self.history}" if self.history else ""
        first = self.networks[0]
        kind = ""
        if isinstance(first, RecurrentGaussianPolicy):
            kind = f", policy=rnn (window {first.seq_len})"
        elif isinstance(first, ChunkGaussianPolicy):
            kind = f", policy=chunk ({first.chunk} actions, decay {first.decay:g})"
        return f"Policy(task={self.task!r}, obs_dim={self.obs_dim}, act_dim={self.act_dim}{members}{past}{kind})"

    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        """The mean action of a batch [B, obs_dim] (the members' mean for an ensemble), not clipped; a policy with
        a history or a recurrent state or chunks takes it as the next step of its episodes."""
        return self._mean(self._rows(self._batch(obs, "mean_action")[1]))

    def _batch(self, observation: Any, what: str) -> tuple[bool, np.ndarray]:
        """(single, batch [B, obs_dim] float32) of an observation or a batch, refused (:class:`UidError`) unless
        it is real finite numbers of the policy's observation size."""
        if np.iscomplexobj(observation):
            raise UidError(f"{what} got complex numbers: observations are real ({self.task}, size {self.obs_dim})")
        try:
            obs = np.asarray(observation, dtype=np.float32)
        except (TypeError, ValueError):
            raise UidError(
                f"{what} expects numbers: an observation of size {self.obs_dim} or a batch "
                f"[B, {self.obs_dim}], got {type(observation).__name__} {observation!r:.60}"
            ) from None
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        if batch.ndim != 2 or batch.shape[1] != self.obs_dim:
            raise UidError(
                f"{what} expects an observation of size {self.obs_dim} or a batch [B, {self.obs_dim}] "
                f"({self.task}), got shape {obs.shape}"
            )
        if not np.isfinite(batch).all():
            raise UidError(f"{what} got an observation with NaN or infinite values")
        return single, batch

    def _mean(self, rows: np.ndarray) -> np.ndarray:
        return np.mean([a.mean_action(rows) for a in self._actors], axis=0)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        single, batch = self._batch(observation, "predict")
        rows = self._rows(batch, self._flags(episode_start, batch.shape[0]))
        if deterministic:
            act = self._mean(rows)
        elif self.kind != "mlp":  # every member steps on every row (each keeps its state); one samples each row
            means = [a.mean_action(rows) for a in self._actors]
            pick = self._rng.integers(len(self._actors), size=batch.shape[0])
            act = np.empty((batch.shape[0], self.act_dim), np.float32)
            for k, (actor, mean) in enumerate(zip(self._actors, means, strict=True)):
                mine = pick == k
                if mine.any():
                    act[mine] = mean[mine] + actor.std * self._rng.standard_normal(mean[mine].shape)
        else:
            pick = self._rng.integers(len(self._actors), size=batch.shape[0])
            act = np.empty((batch.shape[0], self.act_dim), np.float32)
            for k, actor in enumerate(self._actors):
                mine = pick == k
                if mine.any():
                    act[mine] = actor.act(rows[mine], self._rng)[0]
        act = np.clip(act, self.action_low, self.action_high).astype(np.float32)
        return (act[0] if single else act), None

    def save(self, path: str | Path) -> Path:
        """Write the policy to one file (atomically): weights, observation normaliser, sizes and bounds;
        :func:`load_policy` reads it back without the run folder or the environment."""
        path = Path(path)
        first = self.networks[0]
        if isinstance(first, GaussianPolicy):
            hidden = tuple(int(m.out_features) for m in first.mu if isinstance(m, torch.nn.Linear))[:-1]
        else:
            hidden = first.hidden
        blob = {
            "format": POLICY_FORMAT,
            "version": 1,
            "task": self.task,
            "env_kwargs": self.env_kwargs,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "hidden": hidden,
            "obs_norm": not isinstance(first.norm, torch.nn.Identity),
            "tanh_mean": first.tanh_mean,
            "history": self.history,
            **_architecture(first),
            "action_low": self.action_low.tolist(),
            "action_high": self.action_high.tolist(),
            "networks": [net.state_dict() for net in self.networks],
            "info": self.info,
        }
        try:
            with atomic_path(path) as tmp:
                torch.save(blob, tmp)
        except OSError as exc:
            raise UidError(f"cannot write {path}: {exc.strerror or exc}") from None
        return path


def load_policy(path: str | Path, checkpoint: str = "latest", seed: int | None = None) -> Policy:
    """A trained policy from a run folder (``checkpoint``: ``latest``, the end of training, or
    ``best``, the best evaluation), or from a file written by :meth:`Policy.save`."""
    if not isinstance(path, (str, Path)):
        raise UidError(f"load_policy takes a run folder or a policy file's path, got {type(path).__name__}")
    path = Path(path)
    try:
        is_dir = path.is_dir()
    except OSError as exc:  # a name longer than the file system allows, say
        raise UidError(f"cannot read {path}: {exc.strerror or exc}") from None
    if is_dir:
        return _from_run(path, checkpoint, seed)
    if not path.exists():
        raise UidError(f"{path} does not exist: not a run folder or a policy file")
    blob = _torch_load(path)
    if not isinstance(blob, dict) or blob.get("format") != POLICY_FORMAT:
        raise UidError(f"{path} is not a policy file written by Policy.save (for a run folder, pass the folder)")
    history = int(blob.get("history", 0))
    inputs = blob["obs_dim"] * (history + 1)
    arch = _read_architecture(blob, path)  # a file written before sequence clones: a feed-forward one
    nets = [
        _network(inputs, blob["act_dim"], tuple(blob["hidden"]), blob["obs_norm"], blob["tanh_mean"], sd, path, arch)
        for sd in blob["networks"]
    ]
    return Policy(
        nets,
        task=blob["task"],
        env_kwargs=blob.get("env_kwargs"),
        action_low=blob["action_low"],
        action_high=blob["action_high"],
        info=blob.get("info"),
        seed=seed,
        history=history,
    )


def _from_run(run_dir: Path, checkpoint: str, seed: int | None) -> Policy:
    from uidil.envs.registry import task_spec
    from uidil.errors import unknown_name
    from uidil.runs import RunDir

    if checkpoint not in CHECKPOINTS:
        raise unknown_name("checkpoint", checkpoint, CHECKPOINTS)
    run = RunDir(run_dir)
    if not run.config_path.exists():
        raise UidError(f"{run_dir} is not a run folder (no config.json)")
    cfg = TrainConfig.from_dict(run.read_config())
    file = run.checkpoint_path if checkpoint == "latest" else run.best_path
    if not file.exists():
        raise UidError(
            f"{run_dir} has no checkpoints/{file.name} yet"
            + (" (best.pt is written at each evaluation that beats the earlier ones)" if checkpoint == "best" else "")
        )
    state = _torch_load(file)
    if not isinstance(state, dict):
        raise UidError(f"{file} is not a uidil checkpoint (it holds a {type(state).__name__}, not a dict)")
    _check_task(run_dir, cfg.task, state, run.read_summary() if run.summary_path.exists() else None)
    spec = task_spec(cfg.task, cfg.env_kwargs)
    sds = state["ensemble"] if "ensemble" in state else [state["policy"]]
    history = int(cfg.bc_history)
    arch = {"policy": clone_policy(cfg), "seq_len": cfg.bc_seq_len, "chunk": cfg.bc_chunk, "decay": cfg.bc_chunk_decay}
    nets = [
        _network(
            spec.obs_dim * (history + 1),
            spec.act_dim,
            cfg.hidden,
            cfg.obs_norm,
            cfg.policy_mean == "tanh",
            sd,
            file,
            arch,
        )
        for sd in sds
    ]
    info = {
        "run_dir": str(run_dir),
        "checkpoint": checkpoint,
        "method": cfg.method,
        "seed": cfg.seed,
        "step": state.get("step"),
        "eval_return": state.get("eval_return"),
    }
    return Policy(
        nets,
        task=cfg.task,
        env_kwargs=cfg.env_kwargs,
        action_low=np.asarray(spec.action_low),
        action_high=np.asarray(spec.action_high),
        info=info,
        seed=seed,
        history=history,
    )


def _check_task(run_dir: Path, task: str, state: dict[str, Any], summary: Any) -> None:
    """Refuse a run folder whose config.json names another task than the one its checkpoint or summary was made
    on (an edited config.json would run a policy on a task it never saw, whenever the sizes happen to fit)."""
    recorded = [
        (where, t)
        for where, t in (
            ("its checkpoint", state.get("task") or (state.get("config") or {}).get("task")),
            ("summary.json", summary.get("task") if isinstance(summary, dict) else None),
        )
        if t
    ]
    for where, t in recorded:
        if t != task:
            raise UidError(
                f"{run_dir}/config.json names task {task!r}, but {where} was made on {t!r}: the folder was edited "
                f"or mixed up; restore its config.json (task {t!r})"
            )


def _torch_load(path: Path) -> Any:
    from uidil.fileio import load_torch_data

    return load_torch_data(path, "a policy or checkpoint")


def _architecture(net: ClonePolicy) -> dict[str, Any]:
    """What a policy file records of a clone's architecture beside its sizes: ``policy`` (``mlp``, ``rnn``,
    ``chunk``) and the settings that play it (the recurrent window; the chunk and its ensembling decay)."""
    out: dict[str, Any] = {"policy": policy_kind(net)}
    if isinstance(net, RecurrentGaussianPolicy):
        out["seq_len"] = net.seq_len
    elif isinstance(net, ChunkGaussianPolicy):
        out |= {"chunk": net.chunk, "decay": net.decay}
    return out


def _read_architecture(blob: dict[str, Any], where: Path) -> dict[str, Any]:
    """A policy file's architecture (:func:`_architecture`), refused in one line unless it is one uidil writes."""
    arch = {"policy": blob.get("policy", "mlp"), "seq_len": blob.get("seq_len", 1), "chunk": blob.get("chunk", 1)}
    arch["decay"] = blob.get("decay", 0.0)
    if arch["policy"] not in BC_POLICIES:
        raise UidError(
            f"{where}: unknown policy architecture {arch['policy']!r} (uidil writes {', '.join(BC_POLICIES)})"
        )
    for name in ("seq_len", "chunk"):
        value = arch[name]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise UidError(f"{where}: the policy's {name} must be a whole number >= 1, got {value!r}")
    decay = arch["decay"]
    if isinstance(decay, bool) or not isinstance(decay, (int, float)) or not decay >= 0 or decay == float("inf"):
        raise UidError(f"{where}: the policy's chunk decay must be a finite number >= 0, got {decay!r}")
    return arch


def _network(
    obs_dim: int,
    act_dim: int,
    hidden: tuple[int, ...],
    obs_norm: bool,
    tanh_mean: bool,
    state_dict: dict[str, Any],
    where: Path,
    arch: dict[str, Any] | None = None,
) -> ClonePolicy:
    """A clone of architecture ``arch`` (:func:`_read_architecture`; None: feed-forward) with ``state_dict``'s
    weights, refused in one line where they do not fit."""
    a = arch or {"policy": "mlp"}
    net = make_clone(
        a["policy"],
        obs_dim,
        act_dim,
        hidden,
        0.0,
        obs_norm,
        tanh_mean,
        seq_len=int(a.get("seq_len", 1)),
        chunk=int(a.get("chunk", 1)),
        decay=float(a.get("decay", 0.0)),
    )
    if not isinstance(state_dict, dict):
        raise UidError(f"{where}: its policy entry is a {type(state_dict).__name__}, not a network's weights")
    try:
        net.load_state_dict(state_dict)
    except (RuntimeError, TypeError, AttributeError) as exc:
        raise UidError(
            f"{where}: the weights do not fit a policy of sizes {obs_dim} -> {hidden} -> {act_dim}"
            f"{'' if a['policy'] == 'mlp' else ' (' + a['policy'] + ')'}: "
            f"{str(exc).splitlines()[0]}"
        ) from None
    return net.eval()
