"""Imperfect demonstrations collected from an expert folder, the way the UID paper built D1 and D2.

Paper, "Source of Demonstrations": an optimal TRPO policy pi_o and 3 non-optimal demonstrators,
equal amounts of data from each, mixed without labels.

- **D2**: Gaussian noise on pi_o's action, a ~ N(a*, xi^2), xi in {0.25, 0.4, 0.6}
  (:func:`collect_d2`). ``noise_model="paper"`` does exactly that around the *mean* action;
  ``noise_model="authors"`` adds N(0, xi^2) to a *sampled* policy action, as the authors' files
  were made (NOTES.md section 5, item 6), so the effective noise is N(mu, sigma_pi^2 + xi^2).
- **D1**: 3 checkpoints saved during pi_o's RL training (:func:`collect_d1`), chosen by their
  evaluation return or listed explicitly.

The optimal demonstrator (and every D1 checkpoint by default) acts with its policy's **mean**
action, the action the expert was evaluated with (``eval_return`` is the return of the mean
action). The authors' ``normal0.00`` file was probably made with sampled actions; pass
``optimal_action="sample"`` (D2) or ``action="sample"`` (D1) for that.

Actions are stored **as the demonstrator produced them, unclipped** (the simulator receives them
clipped to the action space, see :class:`~uidil.envs.vector.SerialVecEnv`), as in the authors'
files; :attr:`TrainConfig.disc_actions` decides what the discriminator sees.

Every demonstrator plays whole episodes from the *same* start states (the environment is seeded
with ``seed`` for each of them; their action noise has its own stream per source name), so the
differences in the quality report come from the demonstrators, not from luck of the starts.
Collection stops after the episode that reaches ``transitions_per_demonstrator``, so the amounts
are equal only up to one episode; :mod:`uidil.data.mixing` (``ratio_mix``, ``share_mix``,
``authors_mix``) makes them exact.

``metadata["quality"]`` of the result holds a report per demonstrator (mean/std return over its
episodes, episodes, transitions, noise level or checkpoint step and return), as the paper's
appendix Table 1; ``uid demos info`` shows it. Like ``source`` and ``rewards`` it is a hidden label.

Expert folder (written by ``uid expert train``; :func:`write_expert_folder` writes one as well)::

    DIR/config.json               TrainConfig as JSON (task, env_kwargs, hidden, log_std_init, obs_norm, ...)
    DIR/checkpoints/step_<N>.pt   torch.save({"policy": GaussianPolicy state_dict, "step": N, "eval_return": R})
    DIR/expert.json               {"task": ..., "env_kwargs": {...}, "final": "checkpoints/step_N.pt",
                                   "checkpoints": [{"path": "checkpoints/step_N.pt", "step": N, "eval_return": R}, ...]}
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
from torch import nn

from uidil.config import TrainConfig
from uidil.data.demos import Demonstrations
from uidil.envs.registry import task_spec
from uidil.envs.vector import SerialVecEnv
from uidil.errors import UidError, unknown_name
from uidil.nets import GaussianPolicy, NumpyActor, RunningNorm

#: ``actor_fn(obs [B, obs_dim], rng) -> actions [B, act_dim]``
ActorFn = Callable[[np.ndarray, np.random.Generator], np.ndarray]
#: ``progress(source_name, transitions_so_far, target)``, called after every step.
ProgressFn = Callable[[str, int, int], None]

NOISE_MODELS = ("paper", "authors")
ACTIONS = ("mean", "sample")
PAPER_NOISE = (0.25, 0.4, 0.6)
PAPER_FRACTIONS = (0.1, 0.35, 0.6)
OPTIMAL = "optimal"
#: second seed word of the noise stream in :func:`collect_episodes` (keeps it apart from the env's)
_NOISE_STREAM = 0x5EED

PathLike = str | os.PathLike[str]


# ----------------------------------------------------------------------------- expert folders


@dataclass(frozen=True)
class Checkpoint:
    """One saved policy of an expert folder. ``name`` is its path as listed in expert.json."""

    name: str
    path: Path
    step: int
    eval_return: float | None


@dataclass(frozen=True)
class ExpertFolder:
    """An expert folder read by :func:`load_expert`; ``checkpoints`` are sorted by step and
    include ``final`` (the expert, pi_o)."""

    path: Path
    task: str
    env_kwargs: dict[str, Any]
    checkpoints: tuple[Checkpoint, ...]
    final: Checkpoint
    hidden: tuple[int, ...] = (100, 100)
    log_std_init: float = 0.0
    obs_norm: bool = True
    tanh_mean: bool = False
    config: dict[str, Any] = field(default_factory=dict)

    @property
    def spec(self):
        return task_spec(self.task, self.env_kwargs)

    def find(self, which: Checkpoint | PathLike | int | None = None) -> Checkpoint:
        """A checkpoint by step (int), path (as listed, absolute, or file name such as
        ``step_5000.pt`` / ``step_5000``), or ``None`` for the final one."""
        if which is None:
            return self.final
        if isinstance(which, Checkpoint):
            return which
        if isinstance(which, int | np.integer):
            for c in self.checkpoints:
                if c.step == int(which):
                    return c
            raise unknown_name("checkpoint step", str(which), [str(c.step) for c in self.checkpoints])
        text = str(which)
        for c in self.checkpoints:
            if text in (c.name, c.path.name, c.path.stem, str(c.path)):
                return c
        p = Path(text)
        for cand in (p, self.path / p):
            if cand.exists():
                for c in self.checkpoints:
                    if c.path.resolve() == cand.resolve():
                        return c
        raise unknown_name(f"checkpoint of {self.path}", text, [c.name for c in self.checkpoints])

    def policy(self, which: Checkpoint | PathLike | int | None = None) -> GaussianPolicy:
        """The GaussianPolicy of a checkpoint (sizes from the task, layers from config.json)."""
        ckpt = self.find(which)
        spec = self.spec
        policy = GaussianPolicy(
            spec.obs_dim, spec.act_dim, self.hidden, self.log_std_init, self.obs_norm, self.tanh_mean
        )
        state = _torch_load(ckpt.path)
        try:
            policy.load_state_dict(state["policy"])
        except (RuntimeError, KeyError, TypeError) as exc:
            raise UidError(
                f"{ckpt.path} does not fit the policy that {self.path / 'config.json'} describes (task {self.task}, "
                f"hidden {list(self.hidden)}, obs_norm {self.obs_norm}): {str(exc).splitlines()[0]}"
            ) from exc
        policy.eval()
        return policy

    def actor(self, which: Checkpoint | PathLike | int | None = None) -> NumpyActor:
        return NumpyActor(self.policy(which))


def _read_json(path: Path, what: str) -> Any:
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise UidError(f"{path} ({what}) is not valid JSON: {exc}") from exc
    except OSError as exc:
        raise UidError(f"cannot read {path} ({what}): {exc}") from exc


def _torch_load(path: Path) -> dict[str, Any]:
    if not path.exists():
        raise UidError(f"checkpoint {path} does not exist")
    from uidil.fileio import load_torch_data

    state = load_torch_data(path, "an expert checkpoint")
    if not isinstance(state, dict) or "policy" not in state:
        raise UidError(f"checkpoint {path} has no 'policy' entry (expected a dict with policy, step, eval_return)")
    return state


def _opt_float(value: Any, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise UidError(f"{where}: eval_return must be a finite number or null, got {value!r}")
    return float(value)


def load_expert(path: PathLike) -> ExpertFolder:
    """Read an expert folder (see the module docstring), checking that every listed checkpoint exists."""
    root = Path(path)
    if not root.exists():
        raise UidError(f"expert folder {root} does not exist")
    if not root.is_dir():
        raise UidError(f"{root} is a file, not an expert folder")
    index, cfg = _read_expert_files(root)
    task, env_kwargs = _expert_task(root / "expert.json", index, cfg)
    ckpts, final_name = _expert_checkpoints(root, index)
    cfg_path = root / "config.json"
    defaults = TrainConfig()
    hidden = cfg.get("hidden", defaults.hidden)
    if not isinstance(hidden, list | tuple) or not all(isinstance(h, int) and h > 0 for h in hidden):
        raise UidError(f"{cfg_path}: hidden must be a list of positive integers, got {hidden!r}")
    return ExpertFolder(
        path=root, task=task, env_kwargs=dict(env_kwargs),
        checkpoints=tuple(sorted(ckpts.values(), key=lambda c: (c.step, c.name))), final=ckpts[final_name],
        hidden=tuple(hidden), log_std_init=float(cfg.get("log_std_init", defaults.log_std_init)),
        obs_norm=bool(cfg.get("obs_norm", defaults.obs_norm)), tanh_mean=cfg.get("policy_mean") == "tanh", config=cfg,
    )  # fmt: skip


def _read_expert_files(root: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The index (expert.json) and training configuration (config.json) of the expert folder ``root``, each a
    JSON object; a folder without its index gets a hint at what it is and what makes one."""
    index_path = root / "expert.json"
    if not index_path.exists():
        if (root / "config.json").exists():
            hint = "; `uid expert train` writes it with its first checkpoint (a run folder, or an expert just started?)"
        else:
            hint = f"; `uid expert train --out {root}` makes one"
        raise UidError(f"{root} is not an expert folder: it has no expert.json{hint}")
    index = _read_json(index_path, "expert index")
    cfg_path = root / "config.json"
    if not cfg_path.exists():
        raise UidError(f"expert folder {root} has no config.json (the policy's layer sizes are read from it)")
    cfg = _read_json(cfg_path, "training configuration")
    if not isinstance(index, dict) or not isinstance(cfg, dict):
        raise UidError(f"{index_path} and {cfg_path} must each hold a JSON object")
    return index, cfg


def _expert_task(index_path: Path, index: dict[str, Any], cfg: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """An expert's task and environment keyword arguments: the index's, else its config's."""
    task = index.get("task") or cfg.get("task")
    if not isinstance(task, str):
        raise UidError(f"{index_path} names no task")
    env_kwargs = index.get("env_kwargs", cfg.get("env_kwargs")) or {}
    if not isinstance(env_kwargs, dict):
        raise UidError(f"{index_path}: env_kwargs must be an object, got {env_kwargs!r}")
    task_spec(task, env_kwargs)  # unknown task or bad keyword arguments: a clear error now
    return task, env_kwargs


def _expert_checkpoints(root: Path, index: dict[str, Any]) -> tuple[dict[str, Checkpoint], str]:
    """The checkpoints an expert folder's ``index`` lists, by path, and the final one's path (read from its file
    when the list leaves it out); every file must exist."""
    index_path = root / "expert.json"
    entries = index.get("checkpoints")
    if not isinstance(entries, list) or not entries:
        raise UidError(f"{index_path} lists no checkpoints")
    ckpts: dict[str, Checkpoint] = {}
    for k, e in enumerate(entries):
        where = f"{index_path} checkpoint {k}"
        if not isinstance(e, dict) or not isinstance(e.get("path"), str):
            raise UidError(f"{where} must be an object with a 'path'")
        step = e.get("step")
        if isinstance(step, bool) or not isinstance(step, int):
            raise UidError(f"{where} ({e['path']}): step must be an integer, got {step!r}")
        ckpts[e["path"]] = Checkpoint(e["path"], root / e["path"], step, _opt_float(e.get("eval_return"), where))
    final_name = index.get("final")
    if not isinstance(final_name, str):
        raise UidError(f"{index_path} has no 'final' checkpoint path")
    if final_name not in ckpts:
        state = _torch_load(root / final_name)
        ckpts[final_name] = Checkpoint(
            final_name,
            root / final_name,
            int(state.get("step", -1)),
            _opt_float(state.get("eval_return"), f"{root / final_name}"),
        )
    missing = [c.name for c in ckpts.values() if not c.path.is_file()]
    if missing:
        raise UidError(f"expert folder {root} lists checkpoint file(s) that do not exist: {', '.join(missing)}")
    return ckpts, final_name


def _policy_layout(policy: GaussianPolicy) -> dict[str, Any]:
    lins = [m for m in policy.mu if isinstance(m, nn.Linear)]
    return {"hidden": [m.out_features for m in lins[:-1]], "obs_norm": isinstance(policy.norm, RunningNorm)}


def write_expert_folder(
    path: PathLike,
    task: str,
    policies: Sequence[tuple[GaussianPolicy, int, float | None]],
    config: TrainConfig | dict[str, Any] | None = None,
    env_kwargs: dict[str, Any] | None = None,
    overwrite: bool = False,
) -> ExpertFolder:
    """Write an expert folder from ``(policy, step, eval_return)`` triples; the largest step is
    the final expert. Without ``config`` the layer sizes are read off the first policy. Every
    policy is checked to load into the policy the config describes before anything is written."""
    from uidil.runs import atomic_torch_save, atomic_write_text

    root = Path(path)
    if (root / "expert.json").exists() and not overwrite:
        raise UidError(f"{root} already holds an expert (expert.json); pass overwrite=True to replace it")
    if not policies:
        raise UidError("write_expert_folder needs at least one (policy, step, eval_return)")
    steps = [int(s) for _, s, _ in policies]
    if len(set(steps)) != len(steps):
        raise UidError(f"checkpoint steps must be unique, got {steps}")
    if isinstance(config, TrainConfig):
        cfg = dataclasses.asdict(config)
    elif isinstance(config, dict):
        cfg = dict(config)
    else:
        cfg = dataclasses.asdict(
            TrainConfig(method="rl", task=task, env_kwargs=dict(env_kwargs or {}), **_policy_layout(policies[0][0]))
        )
    if cfg.get("task", task) != task:
        raise UidError(f"config is for task {cfg['task']!r} but the expert is for {task!r}")
    cfg["task"] = task
    env_kwargs = dict(env_kwargs if env_kwargs is not None else cfg.get("env_kwargs") or {})
    cfg["env_kwargs"] = env_kwargs
    spec = task_spec(task, env_kwargs)
    defaults = TrainConfig()
    hidden = tuple(cfg.get("hidden", defaults.hidden))
    check = GaussianPolicy(
        spec.obs_dim,
        spec.act_dim,
        hidden,
        float(cfg.get("log_std_init", defaults.log_std_init)),
        bool(cfg.get("obs_norm", defaults.obs_norm)),
        cfg.get("policy_mean") == "tanh",
    )
    for policy, step, _ in policies:
        try:
            check.load_state_dict(policy.state_dict())
        except RuntimeError as exc:
            raise UidError(
                f"the policy of step {step} does not fit task {task} with hidden {list(hidden)}: "
                f"{str(exc).splitlines()[0]}"
            ) from exc
    entries = []
    for policy, step, ret in sorted(policies, key=lambda t: int(t[1])):
        rel = f"checkpoints/step_{int(step)}.pt"
        ret = None if ret is None else float(ret)
        atomic_torch_save({"policy": policy.state_dict(), "step": int(step), "eval_return": ret}, root / rel)
        entries.append({"path": rel, "step": int(step), "eval_return": ret})
    atomic_write_text(root / "config.json", json.dumps(cfg, indent=2, sort_keys=True) + "\n")
    index = {"task": task, "env_kwargs": env_kwargs, "checkpoints": entries, "final": entries[-1]["path"]}
    atomic_write_text(root / "expert.json", json.dumps(index, indent=2) + "\n")
    return load_expert(root)


def _as_expert(expert: ExpertFolder | PathLike) -> ExpertFolder:
    return expert if isinstance(expert, ExpertFolder) else load_expert(expert)


# ----------------------------------------------------------------------------- collection


def quality_stats(demos: Demonstrations) -> dict[str, Any]:
    """Episodes, transitions and mean/std/min/max episode return (std over episodes, ddof 0)."""
    r = demos.episode_returns()
    return {
        "episodes": int(r.size),
        "transitions": demos.n,
        "mean_return": float(r.mean()),
        "std_return": float(r.std()),
        "min_return": float(r.min()),
        "max_return": float(r.max()),
    }


def collect_episodes(
    actor_fn: ActorFn,
    task: str,
    env_kwargs: dict[str, Any] | None = None,
    transitions: int = 1000,
    seed: int = 0,
    source_name: str = "demonstrator",
    noise_seed: int | Sequence[int] | None = None,
    progress: ProgressFn | None = None,
) -> Demonstrations:
    """Whole episodes of ``actor_fn`` on one environment until at least ``transitions``
    transitions (the episode that crosses the target is finished, then collection stops).

    ``actor_fn(obs [1, obs_dim], rng) -> actions [1, act_dim]``; its actions are stored as given,
    unclipped (the environment step clips them). The environment is seeded with ``seed``; ``rng``
    is ``np.random.default_rng(noise_seed)`` (default ``[seed, 0x5EED]``, a stream apart from the
    environment's). The same arguments give the same arrays. Next observations are all recorded
    (``next_known``); time limits are ``truncated``, true ends ``terminated``. ``metadata["quality"]``
    holds :func:`quality_stats` of the one source."""
    if int(transitions) < 1:
        raise UidError(f"transitions must be at least 1, got {transitions}")
    transitions = int(transitions)
    venv = SerialVecEnv(task, 1, env_kwargs, seed=seed)
    rng = np.random.default_rng([seed, _NOISE_STREAM] if noise_seed is None else noise_seed)
    want = (1, venv.act_dim)
    obs_l: list[np.ndarray] = []
    act_l: list[np.ndarray] = []
    nxt_l: list[np.ndarray] = []
    rew_l: list[float] = []
    term_l: list[bool] = []
    trunc_l: list[bool] = []
    try:
        obs = venv.reset(seed)
        while True:
            act = np.asarray(actor_fn(obs, rng), dtype=np.float32)
            if act.shape != want:
                raise UidError(f"the demonstrator returned actions of shape {act.shape}, expected {want}")
            res = venv.step(act)
            obs_l.append(obs[0])
            act_l.append(act[0])
            nxt_l.append(res.final_obs[0])
            rew_l.append(float(res.rewards[0]))
            term_l.append(bool(res.terminated[0]))
            trunc_l.append(bool(res.truncated[0]))
            if progress is not None:
                progress(source_name, len(obs_l), transitions)
            if res.episodes and len(obs_l) >= transitions:
                break
            obs = res.obs
    finally:
        venv.close()
    n = len(obs_l)
    demos = Demonstrations(
        observations=np.stack(obs_l), actions=np.stack(act_l), next_observations=np.stack(nxt_l),
        next_known=np.ones(n, bool), terminated=np.array(term_l), truncated=np.array(trunc_l),
        rewards=np.array(rew_l, np.float32), source=np.zeros(n, np.int64), source_names=(source_name,), task=task,
        metadata={"task": task, "env_kwargs": dict(env_kwargs or {})},
    )  # fmt: skip
    return dataclasses.replace(
        demos, metadata={**demos.metadata, "quality": {source_name: {**quality_stats(demos), "env_seed": seed}}}
    )


def _noise_seed(seed: int, name: str) -> list[int]:
    return [int(seed), zlib.crc32(name.encode())]


def _noise_name(xi: float) -> str:
    s = f"{xi:.2f}"
    return f"xi{s if float(s) == xi else repr(float(xi))}"


def _collect_all(
    expert: ExpertFolder,
    demonstrators: list[tuple[str, ActorFn, dict[str, Any]]],
    transitions: int,
    seed: int,
    collection: dict[str, Any],
    progress: ProgressFn | None,
) -> Demonstrations:
    """Each demonstrator in turn (same start states, own noise stream), merged into one set."""
    names = [d[0] for d in demonstrators]
    if len(set(names)) != len(names):
        raise UidError(f"two demonstrators would get the same source name: {names}")
    parts, quality = [], {}
    for name, actor_fn, info in demonstrators:
        part = collect_episodes(
            actor_fn,
            expert.task,
            expert.env_kwargs,
            transitions,
            seed,
            name,
            noise_seed=_noise_seed(seed, name),
            progress=progress,
        )
        quality[name] = {**info, **part.metadata["quality"][name]}
        parts.append(part)
    demos = Demonstrations.concatenate(parts)
    sources = {
        name: {k: v for k, v in q.items() if k in ("kind", "demonstrator", "checkpoint")} for name, q in quality.items()
    }
    meta = {
        "task": expert.task,
        "env_kwargs": dict(expert.env_kwargs),
        "collection": {
            **collection,
            "expert": str(expert.path.resolve()),
            "seed": int(seed),
            "transitions_per_demonstrator": int(transitions),
        },
        "quality": quality,
        "sources": sources,
    }
    return dataclasses.replace(demos, metadata=meta)


def _ckpt_info(c: Checkpoint) -> dict[str, Any]:
    return {"checkpoint": c.name, "checkpoint_step": c.step, "checkpoint_return": c.eval_return}


def _check_choice(kind: str, value: str, valid: Sequence[str]) -> None:
    if value not in valid:
        raise unknown_name(kind, value, valid)


def collect_d2(
    expert: ExpertFolder | PathLike,
    noise_levels: Sequence[float] = PAPER_NOISE,
    noise_model: str = "paper",
    transitions_per_demonstrator: int = 1000,
    include_optimal: bool = True,
    seed: int = 0,
    optimal_action: str = "mean",
    checkpoint: PathLike | int | None = None,
    progress: ProgressFn | None = None,
) -> Demonstrations:
    """D2: the expert (``checkpoint``, default the final one) with Gaussian action noise.

    Sources ``optimal`` (the expert's ``optimal_action``: mean by default, or ``"sample"``) and
    ``xi0.25``, ``xi0.40``, ... per noise level, each acting with

    - ``noise_model="paper"``: a ~ N(mu(s), xi^2), the paper's a ~ N(a*, xi^2) with a* the mean action;
    - ``noise_model="authors"``: a = mu(s) + sigma_pi * z1 + xi * z2 (noise on a sampled action), as
      the authors' files were made; per dimension std sqrt(sigma_pi^2 + xi^2).
    """
    expert = _as_expert(expert)
    _check_choice("noise model", noise_model, NOISE_MODELS)
    _check_choice("optimal action", optimal_action, ACTIONS)
    levels = [float(x) for x in noise_levels]
    bad = [x for x in levels if not math.isfinite(x) or x < 0]
    if bad:
        raise UidError(f"noise levels must be finite and non-negative, got {bad}")
    if len(set(levels)) != len(levels):
        raise UidError(f"noise levels must be distinct, got {levels}")
    if not levels and not include_optimal:
        raise UidError("nothing to collect: no noise levels and include_optimal=False")
    ckpt = expert.find(checkpoint)
    actor = expert.actor(ckpt)
    sigma = [float(s) for s in actor.std_a]

    def optimal(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return actor.mean_action(obs) if optimal_action == "mean" else actor.act(obs, rng)[0]

    def noisy(xi: float) -> ActorFn:
        def act(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
            base = actor.mean_action(obs) if noise_model == "paper" else actor.act(obs, rng)[0]
            return base + np.float32(xi) * rng.standard_normal(base.shape).astype(np.float32)

        return act

    base = {"kind": "d2", **_ckpt_info(ckpt)}
    demonstrators: list[tuple[str, ActorFn, dict[str, Any]]] = []
    if include_optimal:
        demonstrators.append(
            (
                OPTIMAL,
                optimal,
                {**base, "demonstrator": f"{optimal_action} action", "noise": 0.0, "action": optimal_action},
            )
        )
    for xi in sorted(levels):
        what = f"mean + N(0, {xi:g}^2)" if noise_model == "paper" else f"sample + N(0, {xi:g}^2)"
        demonstrators.append(
            (_noise_name(xi), noisy(xi), {**base, "demonstrator": what, "noise": xi, "noise_model": noise_model})
        )
    collection = {
        "kind": "d2",
        "noise_model": noise_model,
        "noise_levels": sorted(levels),
        "optimal_action": optimal_action if include_optimal else None,
        "policy_std": sigma,
    }
    return _collect_all(expert, demonstrators, transitions_per_demonstrator, seed, collection, progress)


def choose_checkpoints(
    expert: ExpertFolder | PathLike,
    fractions: Sequence[float] = PAPER_FRACTIONS,
    baseline: float | str = 0.0,
) -> list[tuple[Checkpoint, float, float]]:
    """For each fraction f (in increasing order) the checkpoint, other than the final one and
    not already chosen, whose ``eval_return`` is closest to ``baseline + f * (R_final - baseline)``.
    ``baseline=0`` takes fractions of the final return (the paper's sense); ``"lowest"`` measures
    from the worst checkpoint, for tasks whose returns are negative. Returns ``(checkpoint,
    fraction, target return)`` triples."""
    expert = _as_expert(expert)
    fr = sorted(float(f) for f in fractions)
    if not fr:
        raise UidError("give at least one fraction")
    if any(not 0.0 <= f <= 1.0 for f in fr) or len(set(fr)) != len(fr):
        raise UidError(f"fractions must be distinct numbers in [0, 1], got {list(fractions)}")
    final = expert.final.eval_return
    if final is None:
        raise UidError(f"the final checkpoint {expert.final.name} has no eval_return; list checkpoints explicitly")
    cands = [c for c in expert.checkpoints if c != expert.final and c.eval_return is not None]
    if len(cands) < len(fr):
        raise UidError(
            f"{expert.path} has {len(cands)} evaluated checkpoint(s) besides the final one; "
            f"{len(fr)} are needed for fractions {fr}"
        )
    if baseline == "lowest":
        base = min(cast(float, c.eval_return) for c in cands)  # cands all have an eval_return
    else:
        try:
            base = float(baseline)
        except (TypeError, ValueError):
            raise UidError(f"baseline must be a number or 'lowest', got {baseline!r}") from None
    if final <= base:
        raise UidError(
            f"the final return {final:.1f} is not above the baseline {base:.1f}, so fractions of it do not "
            f"order the checkpoints; use baseline 'lowest' (--baseline lowest) or list checkpoints"
        )
    chosen: list[tuple[Checkpoint, float, float]] = []
    for f in fr:
        target = base + f * (final - base)
        left = [c for c in cands if c not in [x[0] for x in chosen]]
        best = min(left, key=lambda c: (abs(cast(float, c.eval_return) - target), c.step))  # as base
        chosen.append((best, f, target))
    return chosen


def collect_d1(
    expert: ExpertFolder | PathLike,
    fractions: Sequence[float] | None = None,
    checkpoints: Sequence[PathLike | int] | None = None,
    baseline: float | str = 0.0,
    action: str = "mean",
    transitions_per_demonstrator: int = 1000,
    include_optimal: bool = True,
    seed: int = 0,
    progress: ProgressFn | None = None,
) -> Demonstrations:
    """D1: checkpoints of the expert's training run as non-optimal demonstrators, plus the final expert.

    The checkpoints are listed (``checkpoints``: paths or steps) or chosen by
    :func:`choose_checkpoints` for ``fractions`` (default 0.1, 0.35, 0.6 of the final return).
    Sources ``optimal`` and ``step<N>``, best first. Each acts with its ``action``: ``"mean"``
    (default, the action its eval_return measures) or ``"sample"`` (its Gaussian policy)."""
    expert = _as_expert(expert)
    _check_choice("action", action, ACTIONS)
    if checkpoints is not None and fractions is not None:
        raise UidError("give either checkpoints or fractions, not both")
    picked: list[tuple[Checkpoint, float | None, float | None]]  # (checkpoint, fraction, target return)
    if checkpoints is not None:
        picked = [(expert.find(c), None, None) for c in checkpoints]
        if not picked and not include_optimal:
            raise UidError("nothing to collect: no checkpoints and include_optimal=False")
    else:
        picked = list(choose_checkpoints(expert, PAPER_FRACTIONS if fractions is None else fractions, baseline))
    if include_optimal and any(c == expert.final for c, _, _ in picked):
        raise UidError(f"{expert.final.name} is the final expert, already collected as 'optimal'")
    if len({c for c, _, _ in picked}) != len(picked):
        raise UidError(f"a checkpoint is listed twice: {[c.name for c, _, _ in picked]}")
    # best first, as D2 lists its sources; checkpoints without a return last, by step
    picked.sort(key=lambda t: (t[0].eval_return is None, -(t[0].eval_return or 0.0), -t[0].step))

    def make_actor(c: Checkpoint) -> ActorFn:
        actor = expert.actor(c)
        if action == "mean":
            return lambda obs, rng: actor.mean_action(obs)
        return lambda obs, rng: actor.act(obs, rng)[0]

    demonstrators: list[tuple[str, ActorFn, dict[str, Any]]] = []
    if include_optimal:
        demonstrators.append(
            (
                OPTIMAL,
                make_actor(expert.final),
                {
                    "kind": "d1",
                    "demonstrator": f"final expert, {action} action",
                    "action": action,
                    **_ckpt_info(expert.final),
                },
            )
        )
    for c, f, target in picked:
        info = {"kind": "d1", "demonstrator": f"checkpoint, {action} action", "action": action, **_ckpt_info(c)}
        if f is not None:
            info.update(fraction=f, target_return=target)
        demonstrators.append((f"step{c.step}", make_actor(c), info))
    collection = {
        "kind": "d1",
        "action": action,
        "baseline": baseline if checkpoints is None else None,
        "fractions": None
        if checkpoints is not None
        else sorted(PAPER_FRACTIONS if fractions is None else map(float, fractions)),
        "checkpoints": [c.name for c, _, _ in picked],
    }
    return _collect_all(expert, demonstrators, transitions_per_demonstrator, seed, collection, progress)
