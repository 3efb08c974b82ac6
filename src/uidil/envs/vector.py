"""Vectorised environments and rollout collection.

``SerialVecEnv`` steps N copies of a task in this process. ``Collector`` gathers a rollout of T
steps of N copies with a frozen policy (:class:`~uidil.nets.NumpyActor`), and evaluates episodes
with the mean action. With ``num_workers > 0`` the copies are split over worker processes that
each run the policy themselves and write their slice of the rollout into shared memory: one
message per rollout instead of one per step, so that two cores simulate nearly twice as fast.

HalfCheetah-v5 and Walker2d-v5 are stepped without gymnasium's per-step Python where that gives the
same results bit for bit (:mod:`uidil.envs.fast`; ``UIDIL_DIRECT_STEP=0`` turns it off).

Copies auto-reset: when an episode ends, the rollout's ``next_obs`` holds its last observation
(needed to bootstrap the value at a time-limit truncation) and the next step starts the next
episode. Actions are clipped to the action space before stepping, since gymnasium's MuJoCo tasks
charge their control cost on the action they are given; the rollout keeps the sampled actions.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
from dataclasses import dataclass, field
from multiprocessing import shared_memory
from typing import Any, cast

import numpy as np

from uidil.envs.fast import DirectStepper, direct_stepper
from uidil.envs.registry import make_env, task_spec
from uidil.envs.snapshot import set_venv_state, venv_state
from uidil.history import start_episodes


def bookkeeping_stripped(env: Any) -> Any:
    """``env`` less the outer wrappers that ``gym.make`` adds for bookkeeping (the time limit, which
    :class:`SerialVecEnv` applies itself, the order check and the passive checker): the first wrapper of
    any other kind (a task's reward or observation wrapper) is kept with everything inside it."""
    from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

    while isinstance(env, (TimeLimit, OrderEnforcing, PassiveEnvChecker)):
        env = env.env
    return env


@dataclass
class StepResult:
    """One vectorised step. Shapes: obs/final_obs ``[N, obs_dim]``, the rest ``[N]``."""

    obs: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    final_obs: np.ndarray
    #: (env index, return, length) of every episode that ended at this step.
    episodes: list[tuple[int, float, int]]
    #: each ended episode's task metrics (its last step's ``info["task/NAME"]`` values: :func:`task_metrics`),
    #: in the order of ``episodes``; empty dicts for a task that reports none
    episode_task: list[dict[str, float]] = field(default_factory=list)


TASK_PREFIX = "task/"


def task_means(task: dict[str, np.ndarray]) -> dict[str, float]:
    """An evaluation's task metrics for its log: each metric's mean over the episodes that reported it (NaN
    values, e.g. the first reach of an episode that never reached, left out); metrics no episode reported are
    left out."""
    return {k: float(np.nanmean(v)) for k, v in task.items() if np.isfinite(v).any()}


def task_metrics(info: dict[str, Any]) -> dict[str, float]:
    """The task metrics of a step's ``info``: its ``task/NAME`` entries as floats (an environment reports a
    metric of the whole episode so far, e.g. whether the arm has reached the handle yet; the value at the
    episode's last step is the episode's)."""
    return {k[len(TASK_PREFIX) :]: float(v) for k, v in info.items() if k.startswith(TASK_PREFIX)}


class SerialVecEnv:
    """``num_envs`` copies of a task, stepped one after another in this process.

    Where :mod:`uidil.envs.fast` reproduces the task (HalfCheetah-v5, Walker2d-v5 with their usual
    keyword arguments), the copies' MuJoCo models are stepped directly, with results bit-identical
    to gymnasium's ``env.step``; otherwise (or with ``direct=False``) gymnasium steps them.
    """

    def __init__(
        self,
        task: str,
        num_envs: int,
        env_kwargs: dict[str, Any] | None = None,
        seed: int = 0,
        index_offset: int = 0,
        direct: bool = True,
    ) -> None:
        self.spec = task_spec(task, env_kwargs)
        self.num_envs = num_envs
        self.envs = [make_env(task, env_kwargs) for _ in range(num_envs)]
        # Step the bare environments and apply the time limit here: gymnasium's wrappers cost
        # several microseconds a step, a sizeable share of a MuJoCo step (about 35 us).
        self._raw = [env.unwrapped for env in self.envs]
        # what step() calls: each copy less gymnasium's bookkeeping wrappers only, so a task's own wrappers (a
        # reward or observation wrapper of a module:EnvId task) still act; for gymnasium's tasks it is the bare env
        self._stepped = [bookkeeping_stripped(env) for env in self.envs]
        bare = all(e is r for e, r in zip(self._stepped, self._raw, strict=True))
        self._direct = direct_stepper(task, self.spec.kwargs, self._raw) if direct and bare and num_envs > 0 else None
        self._limit = self.spec.max_episode_steps
        self.low = np.asarray(self.spec.action_low, dtype=np.float64)
        self.high = np.asarray(self.spec.action_high, dtype=np.float64)
        self._seed = seed
        self._offset = index_offset
        self._ret = np.zeros(num_envs)
        self._len = np.zeros(num_envs, dtype=np.int64)

    @property
    def obs_dim(self) -> int:
        return self.spec.obs_dim

    @property
    def act_dim(self) -> int:
        return self.spec.act_dim

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Reset every copy; copy ``i`` is seeded with ``seed + offset + i`` (later resets continue its RNG)."""
        base = self._seed if seed is None else seed
        self._ret[:] = 0.0
        self._len[:] = 0
        return np.stack([env.reset(seed=base + self._offset + i)[0] for i, env in enumerate(self.envs)]).astype(
            np.float32
        )

    @property
    def direct(self) -> bool:
        """Whether the copies are stepped directly (:mod:`uidil.envs.fast`) rather than by gymnasium."""
        return self._direct is not None

    def step(self, actions: np.ndarray) -> StepResult:
        actions = np.clip(np.asarray(actions, dtype=np.float64), self.low, self.high)
        if self._direct is not None:
            return self._step_direct(actions)
        n, d = self.num_envs, self.spec.obs_dim
        obs = np.empty((n, d), np.float32)
        final = np.empty((n, d), np.float32)
        rew = np.empty(n, np.float32)
        term = np.zeros(n, bool)
        trunc = np.zeros(n, bool)
        episodes: list[tuple[int, float, int]] = []
        episode_task: list[dict[str, float]] = []
        for i, env in enumerate(self._stepped):
            o, r, te, tr, info = env.step(actions[i])
            rew[i] = r
            self._ret[i] += r
            self._len[i] += 1
            tr = tr or self._len[i] >= self._limit
            final[i] = o
            if te or tr:
                term[i], trunc[i] = te, (tr and not te)
                episodes.append((self._offset + i, float(self._ret[i]), int(self._len[i])))
                episode_task.append(task_metrics(info))
                self._ret[i] = 0.0
                self._len[i] = 0
                o, _ = self.envs[i].reset()
            obs[i] = o
        return StepResult(obs, rew, term, trunc, final, episodes, episode_task)

    def _step_direct(self, actions: np.ndarray) -> StepResult:
        """``step`` through :class:`~uidil.envs.fast.DirectStepper`: the same bookkeeping, vectorised."""
        o, r, te = cast(DirectStepper, self._direct).step(actions)  # step() calls this only with one
        final = o.astype(np.float32)
        rew = r.astype(np.float32)
        self._ret += r
        self._len += 1
        tr = self._len >= self._limit
        done = te | tr
        episodes: list[tuple[int, float, int]] = []
        if not done.any():
            return StepResult(final, rew, te, np.zeros(self.num_envs, bool), final.copy(), episodes)
        obs = final.copy()
        for i in np.flatnonzero(done):
            episodes.append((self._offset + int(i), float(self._ret[i]), int(self._len[i])))
            self._ret[i] = 0.0
            self._len[i] = 0
            obs[i] = self.envs[i].reset()[0]
        # the directly stepped tasks (HalfCheetah, Walker2d) report no task metrics
        return StepResult(obs, rew, te, tr & ~te, final, episodes, [{} for _ in episodes])

    def close(self) -> None:
        """Close every copy and let them go (a second call does nothing)."""
        for env in self.envs:
            env.close()
        self.envs, self._raw, self._stepped, self._direct = [], [], [], None


# ----------------------------------------------------------------------------- rollouts

ROLLOUT_FIELDS = ("obs", "actions", "log_probs", "next_obs", "env_rewards", "terminated", "truncated")


def rollout_shapes(T: int, N: int, obs_dim: int, act_dim: int) -> dict[str, tuple[tuple[int, ...], Any]]:
    return {
        "obs": ((T, N, obs_dim), np.float32),
        "actions": ((T, N, act_dim), np.float32),
        "log_probs": ((T, N), np.float32),
        "next_obs": ((T, N, obs_dim), np.float32),
        "env_rewards": ((T, N), np.float32),
        "terminated": ((T, N), np.bool_),
        "truncated": ((T, N), np.bool_),
    }


def run_rollout(
    venv: SerialVecEnv, actor, rng: np.random.Generator, obs: np.ndarray, out: dict[str, np.ndarray]
) -> tuple[np.ndarray, list[tuple[int, float, int]]]:
    """Fill ``out`` (arrays ``[T, n, ...]``, see ``rollout_shapes``) with T steps from ``obs``.
    Returns the observation after the last step and the episodes that ended."""
    episodes: list[tuple[int, float, int]] = []
    for t in range(out["obs"].shape[0]):
        act, logp = actor.act(obs, rng)
        res = venv.step(act)
        out["obs"][t], out["actions"][t], out["log_probs"][t] = obs, act, logp
        out["next_obs"][t], out["env_rewards"][t] = res.final_obs, res.rewards
        out["terminated"][t], out["truncated"][t] = res.terminated, res.truncated
        episodes.extend(res.episodes)
        obs = res.obs
    return obs, episodes


def run_episodes(
    venv: SerialVecEnv, actor, seed: int, task: dict[str, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """One episode per copy with the mean action; returns (returns, lengths) ``[n]``. ``task``: a dict to fill
    with each task metric the environment reports (:func:`task_metrics`), name -> ``[n]`` (NaN where an episode
    did not report it)."""
    _, returns, lengths = _episodes(venv, actor, seed, keep_states=False, task=task)
    return returns, lengths


def run_episodes_in_rounds(
    task: str,
    episodes: int,
    env_kwargs: dict | None,
    actor,
    seed: int,
    task_out: dict[str, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``episodes`` episodes of the mean action (episode ``i`` reset with ``seed + i``), on as many copies at once
    as the task allows (:func:`uidil.envs.registry.copies_at_once`: one per episode, or rounds of a few where each
    copy holds a heavy simulation such as robosuite's); returns (returns, lengths) ``[episodes]``. ``task_out``:
    filled with the task metrics, as :func:`run_episodes`' ``task``."""
    from uidil.envs.registry import copies_at_once

    at_once = copies_at_once(task, episodes)
    parts = []
    metrics: list[dict[str, np.ndarray]] = []
    for start in range(0, episodes, at_once):
        venv = SerialVecEnv(task, min(at_once, episodes - start), env_kwargs)
        try:
            metrics.append({})
            parts.append(run_episodes(venv, actor, seed + start, metrics[-1]))
        finally:
            venv.close()
    returns, lengths = (np.concatenate(x) for x in zip(*parts, strict=True))
    if task_out is not None:
        task_out.update(join_task_metrics(metrics, [p[0].size for p in parts]))
    return returns, lengths


def join_task_metrics(parts: list[dict[str, np.ndarray]], sizes: list[int]) -> dict[str, np.ndarray]:
    """Task metrics of consecutive groups of episodes as one: name -> ``[sum(sizes)]``, NaN where a group did
    not report the name."""
    names = sorted({k for p in parts for k in p})
    return {k: np.concatenate([p.get(k, np.full(n, np.nan)) for p, n in zip(parts, sizes, strict=True)]) for k in names}


def record_episodes(venv: SerialVecEnv, actor, seed: int) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Like :func:`run_episodes`, also returning each copy's visited observations ``[T_i, obs_dim]`` (the
    states its actions were chosen at, the reset state first)."""
    return _episodes(venv, actor, seed, keep_states=True)


def _episodes(
    venv: SerialVecEnv, actor, seed: int, keep_states: bool, task: dict[str, np.ndarray] | None = None
) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    obs = venv.reset(seed)
    start_episodes(actor)  # an actor with an observation history (uidil.history) starts afresh
    n = venv.num_envs
    returns = np.full(n, np.nan)
    lengths = np.zeros(n, dtype=np.int64)
    seen: list[list[np.ndarray]] = [[] for _ in range(n)]
    ended: list[dict[str, float]] = [{} for _ in range(n)]
    while np.isnan(returns).any():
        if keep_states:
            for i in np.flatnonzero(np.isnan(returns)):
                seen[i].append(np.array(obs[i], np.float64))
        res = venv.step(actor.mean_action(obs))
        for k, (i, ret, length) in enumerate(res.episodes):
            i -= venv._offset
            if np.isnan(returns[i]):
                returns[i], lengths[i] = ret, length
                ended[i] = res.episode_task[k] if k < len(res.episode_task) else {}
        obs = res.obs
    if task is not None:
        for name in sorted({k for e in ended for k in e}):
            task[name] = np.array([e.get(name, np.nan) for e in ended], np.float64)
    return [np.stack(x) for x in seen] if keep_states else [], returns, lengths


_COLLECT, _EVAL, _CLOSE, _GET_STATE, _SET_STATE = 0, 1, 2, 3, 4


def _worker(
    conn, task, env_kwargs, lo, hi, eval_lo, eval_hi, shm_names, shapes, seed, rng_seed, direct=True
) -> None:  # pragma: no cover - runs in a subprocess
    # Ctrl-C reaches the whole process group: the main process stops the run at an iteration's end
    # and still needs its workers to snapshot the environments for the checkpoint
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from uidil.fileio import die_with_parent

    die_with_parent()  # a kill -9 of the run takes its workers with it (they would wait forever)
    blocks = {k: shared_memory.SharedMemory(name=v) for k, v in shm_names.items()}
    full: dict[str, np.ndarray] = {k: np.ndarray(shapes[k][0], shapes[k][1], blocks[k].buf) for k in ROLLOUT_FIELDS}
    out = {k: v[:, lo:hi] for k, v in full.items()}
    venv = SerialVecEnv(task, hi - lo, env_kwargs, seed=seed, index_offset=lo, direct=direct)
    eval_venv = (
        SerialVecEnv(task, eval_hi - eval_lo, env_kwargs, index_offset=eval_lo, direct=direct)
        if eval_hi > eval_lo
        else None
    )
    rng = np.random.default_rng(rng_seed)
    obs = venv.reset()
    try:
        while True:
            cmd, payload = conn.recv()
            if cmd == _COLLECT:
                obs, episodes = run_rollout(venv, payload, rng, obs, out)
                conn.send(episodes)
            elif cmd == _EVAL:
                actor, eval_seed = payload
                metrics: dict[str, np.ndarray] = {}
                rets, lens = (
                    run_episodes(eval_venv, actor, eval_seed, metrics) if eval_venv else (np.zeros(0), np.zeros(0, int))
                )
                conn.send((rets, lens, metrics))
            elif cmd == _GET_STATE:
                conn.send(venv_state(venv, obs, rng))
            elif cmd == _SET_STATE:
                obs = set_venv_state(venv, payload, rng)
                conn.send(True)
            else:
                break
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        venv.close()
        if eval_venv:
            eval_venv.close()
        for b in blocks.values():
            b.close()
        conn.close()


class Collector:
    """Rollouts of ``horizon`` steps from ``num_envs`` copies, and evaluation episodes, optionally
    on ``num_workers`` processes. Copy ``i`` of the training environments is seeded ``seed + i``;
    evaluation ``k`` seeds its episodes from ``eval_seed + k * eval_episodes``; the policy's noise
    comes from one generator per worker seeded from ``(seed, worker)``, so runs are reproducible
    for a given seed and worker count. ``direct=False`` makes gymnasium step every copy (see
    :class:`SerialVecEnv`; the results are the same either way)."""

    def __init__(
        self,
        task: str,
        num_envs: int,
        horizon: int,
        eval_episodes: int = 0,
        env_kwargs: dict[str, Any] | None = None,
        seed: int = 0,
        eval_seed: int = 10_000,
        num_workers: int = 0,
        direct: bool = True,
    ) -> None:
        self.spec = task_spec(task, env_kwargs)
        self.num_envs, self.horizon, self.eval_episodes = num_envs, horizon, eval_episodes
        self.eval_seed, self.eval_calls = eval_seed, 0
        shapes = rollout_shapes(horizon, num_envs, self.spec.obs_dim, self.spec.act_dim)
        self.workers = min(num_workers, num_envs)
        self._closed = False
        if self.workers <= 0:
            self.buffers = {k: np.zeros(s, dt) for k, (s, dt) in shapes.items()}
            self.venv = SerialVecEnv(task, num_envs, env_kwargs, seed=seed, direct=direct)
            self.eval_venv = SerialVecEnv(task, eval_episodes, env_kwargs, direct=direct) if eval_episodes else None
            self.rng = np.random.default_rng([seed, 0])
            self.obs = self.venv.reset()
            return
        self._blocks = {
            k: shared_memory.SharedMemory(create=True, size=max(int(np.prod(s)) * np.dtype(dt).itemsize, 1))
            for k, (s, dt) in shapes.items()
        }
        self.buffers = {k: np.ndarray(s, dt, self._blocks[k].buf) for k, (s, dt) in shapes.items()}
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context("spawn")
        b = np.linspace(0, num_envs, self.workers + 1).astype(int)
        eb = np.linspace(0, eval_episodes, self.workers + 1).astype(int)
        names = {k: blk.name for k, blk in self._blocks.items()}
        self._conns, self._procs = [], []
        for w in range(self.workers):
            parent, child = ctx.Pipe()
            p = ctx.Process(
                target=_worker,
                daemon=True,
                args=(
                    child,
                    task,
                    env_kwargs,
                    int(b[w]),
                    int(b[w + 1]),
                    int(eb[w]),
                    int(eb[w + 1]),
                    names,
                    shapes,
                    seed,
                    [seed, w],
                    direct,
                ),
            )
            p.start()
            child.close()
            self._conns.append(parent)
            self._procs.append(p)

    def collect(self, actor) -> tuple[dict[str, np.ndarray], list[tuple[int, float, int]]]:
        """A rollout with the frozen policy ``actor``: arrays ``[T, N, ...]`` (copies) and ended episodes."""
        if self.workers <= 0:
            self.obs, episodes = run_rollout(self.venv, actor, self.rng, self.obs, self.buffers)
        else:
            for c in self._conns:
                c.send((_COLLECT, actor))
            episodes = [e for c in self._conns for e in c.recv()]
        return {k: v.copy() for k, v in self.buffers.items()}, episodes

    def evaluate(
        self, actor, task: dict[str, np.ndarray] | None = None, seed: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``eval_episodes`` episodes with the mean action: (returns, lengths); ``task`` filled with the
        episodes' task metrics (:func:`run_episodes`). ``seed``: the first episode's seed (a run's recorder gives
        it: :func:`uidil.algorithms.protocol.evaluation_seed`); None counts this collector's calls from
        ``eval_seed``."""
        if seed is None:
            seed = self.eval_seed + self.eval_calls * self.eval_episodes
        self.eval_calls += 1
        if self.workers <= 0:
            assert self.eval_venv is not None, "Collector built with eval_episodes=0"
            return run_episodes(self.eval_venv, actor, seed, task)
        for c in self._conns:
            c.send((_EVAL, (actor, seed)))
        parts = [c.recv() for c in self._conns]
        if task is not None:
            task.update(join_task_metrics([p[2] for p in parts], [p[0].size for p in parts]))
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def get_state(self) -> list[dict[str, Any]]:
        """Snapshots of the training environments mid-rollout (one per worker), for exact resume."""
        if self.workers <= 0:
            return [venv_state(self.venv, self.obs, self.rng)]
        for c in self._conns:
            c.send((_GET_STATE, None))
        return [c.recv() for c in self._conns]

    def set_state(self, states: list[dict[str, Any]]) -> None:
        """Continue from :meth:`get_state`'s snapshots (same task, copies and worker count)."""
        if len(states) != max(self.workers, 1):
            raise ValueError(f"snapshot of {len(states)} worker(s), this collector has {max(self.workers, 1)}")
        if self.workers <= 0:
            self.obs = set_venv_state(self.venv, states[0], self.rng)
            return
        for c, st in zip(self._conns, states):
            c.send((_SET_STATE, st))
        for c in self._conns:
            c.recv()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.workers <= 0:
            self.venv.close()
            if self.eval_venv:
                self.eval_venv.close()
            return
        for c in self._conns:
            try:
                c.send((_CLOSE, None))
            except (BrokenPipeError, OSError):
                pass
        for p in self._procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()
        for blk in self._blocks.values():
            blk.close()
            blk.unlink()

    def __enter__(self) -> Collector:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
