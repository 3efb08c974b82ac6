"""What do T-REX's and D-REX's learned rewards pay for on HalfCheetah-v5, and what do their agents do?

    python results/table2-baselines/rex_extrapolation.py --run RUN [--d1 FILE]
    python results/table2-baselines/rex_extrapolation.py [--method t-rex|d-rex] [--seed 0] [--d2 FILE] [--d1 FILE]

The learned reward: with ``--run RUN`` (a ``uid train --method t-rex`` or ``d-rex`` run folder) the
one its checkpoint keeps, or, for a run made before checkpoints kept it, the one its config gives,
fitted again as the run did (its seeds, in its order: the same network on the same machine, which the
training loss printed against the run's metrics confirms); without ``--run`` the reward of a fresh
config (``--method``, ``--seed``, the D2 file ``--d2``). T-REX fits
it on the D2 file's four authors'-mixing trajectories ranked by their demonstrator's return; D-REX
on noise-injected rollouts of a behaviour-cloned policy. Then it asks what the training pairs did not:

1. **Held-out ranking**: the predicted return (sum of the standardised reward the RL stage gets) of
   every D2 episode (the optimal file holds 10) and of the D1 file's episodes (RL checkpoints),
   against their true returns (Pearson and Spearman).
2. **Forward speed**: HalfCheetah's reward is the forward velocity (observation index 8, qvel[0])
   minus 0.1 |a|^2. Index 8 of every demonstration state (the training set's rows, which are T-REX's
   training states) is set to v, other entries kept, and the mean learned reward per v printed.
3. **Other states**: the demonstrations per source, rollouts of the zero action and of uniform random
   actions, and with ``--run`` the run's policy (mean action and sampled action), with true returns.
4. With ``--run``: per observation entry, the agent's mean and the share of its states outside the
   demonstration states' range, and the median distance to the nearest demonstration state.

Default files: the sweep's imported copies (``sweeps/table2/demos/``, made by ``uid sweep
experiments/table2.toml``). About two minutes (D-REX: more, it rolls out its BC policy first).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.stats import spearmanr

from uidil.algorithms.online import OnlineTrainer
from uidil.algorithms.rex import LearnedReward
from uidil.algorithms.run import validate
from uidil.config import TrainConfig
from uidil.data.formats import load
from uidil.envs.vector import SerialVecEnv
from uidil.evaluate import load_policy
from uidil.runs import RunDir

ROOT = Path(__file__).resolve().parents[2]
TASK = "HalfCheetah-v5"
VEL = 8  # HalfCheetah observation: qpos[1:] (8 values), then qvel (9): index 8 is the forward velocity
NAMES = [
    "rootz",
    "rootangle",
    "bthigh",
    "bshin",
    "bfoot",
    "fthigh",
    "fshin",
    "ffoot",
    "vx",
    "vz",
    "vangle",
    "vbthigh",
    "vbshin",
    "vbfoot",
    "vfthigh",
    "vfshin",
    "vffoot",
]


def rollouts(kind: str, n: int, seed: int, policy=None) -> tuple[np.ndarray, np.ndarray, float]:
    """States, actions and mean true return of n 1,000-step episodes: ``kind`` "zero" (the zero action),
    "random" (uniform in the bounds), or with ``policy`` "mean" (its mean action) / "sampled" (a draw,
    as in training); actions clipped to the bounds."""
    env = SerialVecEnv(TASK, n, None, seed=seed)
    rng = np.random.default_rng(seed)
    obs, states, actions, ret = env.reset(seed), [], [], np.zeros(n)
    for _ in range(1000):
        if policy is not None:
            act = policy.predict(obs.astype(np.float32), deterministic=kind == "mean")[0]
        elif kind == "zero":
            act = np.zeros((n, env.low.size))
        else:
            act = rng.uniform(env.low, env.high, (n, env.low.size))
        states.append(obs)
        actions.append(act)
        res = env.step(act)
        ret += res.rewards
        obs = res.obs
    env.close()
    return np.concatenate(states), np.concatenate(actions), float(ret.mean())


#: the learned reward of states (and actions: zeros when not given), as the RL stage gets it
Reward = Callable[..., np.ndarray]


def parse_args() -> argparse.Namespace:
    """The command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--run",
        type=Path,
        default=None,
        help="a t-rex or d-rex run folder: rebuild its reward from its config and roll out its policy",
    )
    ap.add_argument("--method", default="t-rex", choices=["t-rex", "d-rex"], help="without --run")
    ap.add_argument("--seed", type=int, default=0, help="without --run")
    ap.add_argument(
        "--d2",
        type=Path,
        default=ROOT / "sweeps/table2/demos/D2-HalfCheetah-v5.h5",
        help="without --run: the training file",
    )
    ap.add_argument(
        "--d1",
        type=Path,
        default=ROOT / "sweeps/table2/demos/D1-HalfCheetah-v5.h5",
        help="held-out episodes besides the training file's",
    )
    return ap.parse_args()


def learned_reward(args: argparse.Namespace) -> tuple[TrainConfig, Any, LearnedReward]:
    """The config, labelled training set and learned reward of ``--run`` (or of a fresh config), with the fit's
    training pairs accuracy and loss printed."""
    if args.run is not None:
        cfg = TrainConfig.from_dict(RunDir(args.run).read_config())
        if cfg.method not in ("t-rex", "d-rex") or cfg.task != TASK:
            raise SystemExit(
                f"{args.run} is a {cfg.method} run on {cfg.task}; this script reads t-rex or d-rex runs on {TASK}"
            )
    else:
        cfg = TrainConfig(task=TASK, method=args.method, seed=args.seed, demos=str(args.d2))
    labelled, _, _ = validate(cfg)
    ckpt = args.run / "checkpoints" / "latest.pt" if args.run is not None else None
    state = torch.load(ckpt, weights_only=False, map_location="cpu") if ckpt is not None and ckpt.exists() else None
    if state is not None and "learned_reward" in state:  # the run's own reward, kept in its checkpoint
        reward, fit = LearnedReward.from_state_dict(state["learned_reward"]), state["prepare_metrics"]
    else:  # fitted again as the run did (the same seeds, in the same order: the same on the same machine)
        trainer = OnlineTrainer(cfg, labelled, labelled.without_labels())
        reward, fit = trainer.fixed_reward, trainer.prepare_metrics
    print(
        f"{cfg.method} reward of {args.run or f'seed {cfg.seed}'} ({cfg.demos}): training pairs accuracy "
        f"{fit['rex/accuracy']:.3f}, loss {fit['rex/loss']:.4f}"
    )
    for key in sorted(k for k in fit if k.startswith("drex/return_eps")):
        print(f"   D-REX ranked rollouts, epsilon {key.removeprefix('drex/return_eps')}: true return {fit[key]:.0f}")
    return cfg, labelled, reward


def held_out_ranking(args: argparse.Namespace, cfg: TrainConfig, r: Reward) -> None:
    """1.: every episode's predicted return (the training file's and D1's) against its true return."""
    print("\n1. Episodes: predicted return (sum of the RL stage's reward) against the true return")
    print("| set | source | true return | predicted return |")
    print("|---|---|---|---|")
    true, pred = [], []
    for name, path in (("D2" if args.run is None else cfg.demos_name or "training file", cfg.demos), ("D1", args.d1)):
        eps = load(path)
        for (a, b), s, ret in zip(eps.episode_bounds(), eps.episode_sources(), eps.episode_returns()):
            p = float(r(eps.observations[a:b], eps.actions[a:b]).sum())
            true.append(float(ret))
            pred.append(p)
            print(f"| {name} | {eps.source_names[int(s)].split('_')[-1]} | {ret:.0f} | {p:.0f} |")
    true_a, pred_a = np.array(true), np.array(pred)
    print(
        f"\nAll {len(true)} episodes: Pearson {np.corrcoef(true_a, pred_a)[0, 1]:.2f}, "
        f"Spearman {spearmanr(true_a, pred_a).statistic:.2f}"
    )


def forward_speed(states: np.ndarray, acts: np.ndarray, r: Reward) -> None:
    """2.: the mean learned reward of the demonstration states with their forward velocity set to each v."""
    vel = states[:, VEL]
    grid = (-6, -3, -1, 0, 1, 3, 6, 9, 12)
    print("\n2. Forward speed: index 8 of every demonstration state set to v, mean learned reward")
    print(
        f"   (the demonstration states' forward velocity: mean {vel.mean():.2f}, range {vel.min():.2f} to "
        f"{vel.max():.2f})"
    )
    print("| v | " + " | ".join(f"{v:g}" for v in grid) + " |")
    print("|---|" + "---|" * len(grid))
    cells = []
    for v in grid:
        x = states.copy()
        x[:, VEL] = v
        cells.append(f"{r(x, acts).mean():.2f}")
    print("| mean reward | " + " | ".join(cells) + " |")
    print(
        f"   correlation of the learned reward with the forward velocity over the demonstration states: "
        f"{np.corrcoef(r(states, acts), vel)[0, 1]:.2f}"
    )


def other_states(
    args: argparse.Namespace, cfg: TrainConfig, labelled: Any, states: np.ndarray, acts: np.ndarray, r: Reward
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """3.: the mean learned reward per step of each demonstrator's states, of zero and random actions' rollouts
    and with ``--run`` of its agent's; returns the agent's rollouts (name, states, actions), none without it."""
    print("\n3. Mean learned reward per step (10 episodes for each rollout)")
    print("| states | true return | mean learned reward per step |")
    print("|---|---|---|")
    ep_src, ep_ret = labelled.episode_sources(), labelled.episode_returns()
    for src in range(len(labelled.source_names)):
        rows = labelled.source == src
        print(
            f"| demonstrations {labelled.source_names[src].split('_')[-1]} | {ep_ret[ep_src == src].mean():.0f} | "
            f"{r(states[rows], acts[rows]).mean():.2f} |"
        )
    for kind in ("zero", "random"):
        obs, act, ret = rollouts(kind, 10, cfg.seed)
        print(f"| {kind} action | {ret:.0f} | {r(obs, act).mean():.2f} |")
    agents = []
    if args.run is not None:
        _, policy = load_policy(args.run)
        for kind in ("mean", "sampled"):
            obs, act, ret = rollouts(kind, 10, cfg.seed, policy)
            agents.append((f"agent, {kind} action", obs, act))
            print(f"| the agent of {args.run.name}, {kind} action | {ret:.0f} | {r(obs, act).mean():.2f} |")
    return agents


def agent_states(states: np.ndarray, agents: list[tuple[str, np.ndarray, np.ndarray]]) -> None:
    """4.: per observation entry, the agents' mean and share of states outside the demonstration states' range;
    their speed and action size; the median distance of their states to the nearest demonstration state."""
    lo, hi = states.min(0), states.max(0)
    print(
        "\n4. Where the agent's states leave the demonstration states: per observation entry, the agent's mean "
        "and the share of its states outside the demonstration states' [min, max]"
    )
    print(
        "| entry | demonstrations' mean | demonstrations' range | "
        + " | ".join(f"{name} | outside" for name, _, _ in agents)
        + " |"
    )
    print("|---|---|---|" + "---|---|" * len(agents))
    for d in range(states.shape[1]):
        cells = [f"{o[:, d].mean():.2f} | {((o[:, d] < lo[d]) | (o[:, d] > hi[d])).mean():.0%}" for _, o, _ in agents]
        print(
            f"| {d} {NAMES[d]} | {states[:, d].mean():.2f} | {lo[d]:.2f} to {hi[d]:.2f} | " + " | ".join(cells) + " |"
        )
    for name, obs, act in agents:
        clipped = np.clip(act, -1, 1)
        print(
            f"   {name}: |forward velocity| {np.abs(obs[:, VEL]).mean():.3f} on average, mean |a|^2 "
            f"{(clipped**2).sum(1).mean():.2f} (at most {act.shape[1]})"
        )
    sd = states.std(0) + 1e-6
    z = states / sd
    rng = np.random.default_rng(0)
    probe = rng.choice(len(states), 500, replace=False)

    def nearest(x: np.ndarray, exclude: np.ndarray | None = None) -> float:
        d = np.sqrt(((x[:, None, :] - z[None, :, :]) ** 2).sum(-1))
        if exclude is not None:  # a demonstration state's distance to the *other* demonstration states
            d[np.arange(len(x)), exclude] = np.inf
        return float(np.median(d.min(1)))

    print(
        "   median distance to the nearest demonstration state (entries scaled by the demonstrations' std): "
        f"demonstration states {nearest(z[probe], probe):.2f}, "
        + ", ".join(f"{name} {nearest(o[rng.choice(len(o), 500, replace=False)] / sd):.2f}" for name, o, _ in agents)
    )


def main() -> None:
    """Print the four analyses of the module docstring (the fourth with ``--run`` only)."""
    args = parse_args()
    torch.set_num_threads(1)
    cfg, labelled, reward = learned_reward(args)

    def r(obs: np.ndarray, act: np.ndarray | None = None) -> np.ndarray:
        return reward(obs, np.zeros((len(obs), labelled.act_dim), np.float32) if act is None else act)

    held_out_ranking(args, cfg, r)
    states, acts = labelled.observations.astype(np.float32), labelled.actions.astype(np.float32)
    forward_speed(states, acts, r)
    agents = other_states(args, cfg, labelled, states, acts, r)
    if not agents:
        return
    agent_states(states, agents)


if __name__ == "__main__":
    main()
