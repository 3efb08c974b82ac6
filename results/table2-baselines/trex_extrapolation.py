"""Does T-REX's learned reward extrapolate? Why its HalfCheetah-v5 D2 agent runs backward.

    python results/table2-baselines/trex_extrapolation.py [--seed 0] [--d2 FILE] [--d1 FILE]

Fits T-REX's reward exactly as the Table 2 baseline run did (``uidil.algorithms.reward_learning``:
the four authors'-mixing trajectories of the D2 file ranked by their demonstrator's return, 5,000
snippet pairs of 50 steps, 5,000 iterations, the seed's generator) and then asks it three things
the training pairs did not:

1. **Held-out ranking**: the predicted return (sum of the standardised reward the RL stage gets)
   of every D2 episode (the optimal file holds 10; training saw the first) and of the four D1
   episodes (RL checkpoints, returns 391-3,263), against their true returns (Pearson and Spearman).
2. **Forward speed**: HalfCheetah's reward is the forward velocity (observation index 8, qvel[0])
   minus 0.1 |a|^2. The script sets index 8 of every training state to v (other entries kept) and
   prints the mean learned reward per v: a reward that pays for running forward rises with v.
3. **States off the demonstrations**: rollouts of the zero action and of uniform random actions
   (true returns printed), against the demonstrations' mean reward per step.

Default files: the sweep's imported copies (``sweeps/table2/demos/``, made by ``uid sweep
experiments/table2.toml``); any ``uid demos import``-ed HalfCheetah file works. ``--run RUN``
(repeatable) rolls out the mean action of a T-REX run folder's policy (``uid train --method t-rex
... --out RUN``, same seed) under the reward and prints, per observation entry, how far its states
leave the training states. About two minutes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from uidil.algorithms.online import OnlineTrainer
from uidil.algorithms.rex import trex_trajectories
from uidil.algorithms.run import validate
from uidil.config import TrainConfig
from uidil.data.formats import load
from uidil.envs.vector import SerialVecEnv
from uidil.evaluate import load_policy
from uidil.runs import RunDir

ROOT = Path(__file__).resolve().parents[2]
VEL = 8  # HalfCheetah observation: qpos[1:] (8 values), then qvel (9): index 8 is the forward velocity


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    rx, ry = np.argsort(np.argsort(x)), np.argsort(np.argsort(y))
    return float(np.corrcoef(rx, ry)[0, 1])


def rollouts(kind: str, n: int, seed: int, policy=None) -> tuple[np.ndarray, float]:
    """States and mean true return of n episodes of the zero action, uniform random actions or a
    trained policy's action (``kind`` "mean": its mean action; "sampled": a draw, as in training;
    clipped to the bounds)."""
    env = SerialVecEnv("HalfCheetah-v5", n, None, seed=seed)
    rng = np.random.default_rng(seed)
    obs, rows, ret = env.reset(seed), [], np.zeros(n)
    for _ in range(1000):
        if policy is not None:
            act = policy.predict(obs.astype(np.float32), deterministic=kind == "mean")[0]
        elif kind == "zero":
            act = np.zeros((n, env.low.size))
        else:
            act = rng.uniform(env.low, env.high, (n, env.low.size))
        rows.append(obs)
        res = env.step(act)
        ret += res.rewards
        obs = res.obs
    env.close()
    return np.concatenate(rows), float(ret.mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--d2", type=Path, default=ROOT / "sweeps/table2/demos/D2-HalfCheetah-v5.h5")
    ap.add_argument("--d1", type=Path, default=ROOT / "sweeps/table2/demos/D1-HalfCheetah-v5.h5")
    ap.add_argument("--run", type=Path, default=None,
                    help="a T-REX run folder: rebuild its reward from its config and roll out its policy")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.run is not None:  # the very reward that run's agent was trained on: its config, rebuilt
        cfg = TrainConfig.from_dict(RunDir(args.run).read_config())
        if cfg.method != "t-rex":
            raise SystemExit(f"{args.run} is a {cfg.method} run, not t-rex")
    else:
        cfg = TrainConfig(task="HalfCheetah-v5", method="t-rex", seed=args.seed, demos=str(args.d2))
    labelled, demos = validate(cfg)
    trainer = OnlineTrainer(cfg, labelled, demos)  # fits the reward as the run does, same seeds and order
    reward, fit = trainer.fixed_reward, trainer.prepare_metrics
    d2 = load(cfg.demos)
    trajectories, _ = trex_trajectories(labelled)
    print(f"T-REX reward of {args.run or f'seed {cfg.seed}'} ({cfg.demos}): training pairs accuracy "
          f"{fit['rex/accuracy']:.3f}, loss {fit['rex/loss']:.4f}")

    def r(obs: np.ndarray) -> np.ndarray:
        return reward(obs, np.zeros((len(obs), d2.act_dim), np.float32))

    print("\n1. Held-out episodes: predicted return (sum of the RL stage's reward) against the true return")
    print("| set | episode | true return | predicted return | in training |")
    print("|---|---|---|---|---|")
    true, pred = [], []
    seen = {trajectories[k].tobytes()[:4096] for k in range(len(trajectories))}
    for name, path in (("D2", args.d2), ("D1", args.d1)):
        eps = d2 if name == "D2" else load(path)
        names = eps.source_names
        for (a, b), s, ret in zip(eps.episode_bounds(), eps.episode_sources(), eps.episode_returns()):
            p = float(r(eps.observations[a:b]).sum())
            train = eps.observations[a:b][:1000].astype(np.float32).tobytes()[:4096] in seen
            true.append(float(ret))
            pred.append(p)
            print(f"| {name} | {names[int(s)].split('_')[-1]} | {ret:.0f} | {p:.0f} | {'yes' if train else 'no'} |")
    true_a, pred_a = np.array(true), np.array(pred)
    print(f"\nAll {len(true)} episodes: Pearson {np.corrcoef(true_a, pred_a)[0, 1]:.2f}, "
          f"Spearman {spearman(true_a, pred_a):.2f}")

    print("\n2. Forward speed: index 8 of every training state set to v, mean learned reward")
    states = np.concatenate(trajectories)
    vel = states[:, VEL]
    print(f"   (the training states' forward velocity: mean {vel.mean():.2f}, range {vel.min():.2f} to {vel.max():.2f})")
    print("| v | " + " | ".join(f"{v:g}" for v in (-6, -3, -1, 0, 1, 3, 6, 9, 12)) + " |")
    print("|---|" + "---|" * 9)
    cells = []
    for v in (-6, -3, -1, 0, 1, 3, 6, 9, 12):
        x = states.copy()
        x[:, VEL] = v
        cells.append(f"{r(x).mean():.2f}")
    print("| mean reward | " + " | ".join(cells) + " |")
    per_state = r(states)
    print(f"   correlation of the learned reward with the forward velocity over the training states: "
          f"{np.corrcoef(per_state, vel)[0, 1]:.2f}")

    print("\n3. States off the demonstrations (10 episodes each)")
    print("| states | true return | mean learned reward per step |")
    print("|---|---|---|")
    for src in range(len(labelled.source_names)):  # the training trajectories
        rows = labelled.observations[labelled.source == src]
        print(f"| demonstrations {labelled.source_names[src].split('_')[-1]} | "
              f"{labelled.episode_returns()[labelled.episode_sources() == src].mean():.0f} | {r(rows).mean():.2f} |")
    for kind in ("zero", "random"):
        obs, ret = rollouts(kind, 10, cfg.seed)
        print(f"| {kind} action | {ret:.0f} | {r(obs).mean():.2f} |")
    agents = []
    if args.run is not None:
        _, policy = load_policy(args.run)
        for kind in ("mean", "sampled"):
            obs, ret = rollouts(kind, 10, cfg.seed, policy)
            agents.append((f"agent, {kind} action", obs))
            print(f"| the agent of {args.run.name}, {kind} action | {ret:.0f} | {r(obs).mean():.2f} |")
    if agents:
        names = ["rootz", "rootangle", "bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot", "vx", "vz",
                 "vangle", "vbthigh", "vbshin", "vbfoot", "vfthigh", "vfshin", "vffoot"]
        lo, hi = states.min(0), states.max(0)
        print("\n4. Where the agents' states leave the training states: per observation entry, the agents' mean "
              "and the share of their states outside the training states' [min, max]")
        print("| entry | training mean | training range | " + " | ".join(f"{name} | outside" for name, _ in agents) + " |")
        print("|---|---|---|" + "---|---|" * len(agents))
        for d in range(states.shape[1]):
            cells = [f"{o[:, d].mean():.2f} | {((o[:, d] < lo[d]) | (o[:, d] > hi[d])).mean():.0%}" for _, o in agents]
            print(f"| {d} {names[d]} | {states[:, d].mean():.2f} | {lo[d]:.2f} to {hi[d]:.2f} | " + " | ".join(cells) + " |")

        sd = states.std(0) + 1e-6
        z_train = states / sd
        rng = np.random.default_rng(0)
        probe = rng.choice(len(states), 500, replace=False)

        def nearest(x: np.ndarray, exclude_self: bool = False) -> float:
            d = np.sqrt(((x[:, None, :] - z_train[None, :, :]) ** 2).sum(-1))
            if exclude_self:  # a training state's distance to the *other* training states
                d[np.arange(len(x)), probe] = np.inf
            return float(np.median(d.min(1)))

        print(f"\n   median distance to the nearest training state (entries scaled by the training std): "
              f"training states {nearest(z_train[probe], True):.2f}, " + ", ".join(
                  f"{name} {nearest(o[rng.choice(len(o), 500, replace=False)] / sd):.2f}" for name, o in agents))


if __name__ == "__main__":
    main()
