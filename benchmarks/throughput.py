"""Throughput and memory benchmark: uidil's UID-GAIL (TRPO) against sb3-contrib's TRPO.

What is measured, all on HalfCheetah-v5 and the UID authors' D2 HalfCheetah demonstrations
(``<data>/uid-official/TRAJ_h5_D2/HalfCheetah-v2/*.h5``, imported into a temporary file):

A. Training throughput of UID-GAIL with TRPO at the paper's settings (``TrainConfig`` defaults:
   batch 5,000 steps, 20 environments, 2 worker processes) with evaluation effectively off.
   Reported: ``steps_per_second`` from the run summary, i.e. learner environment steps per second
   of training time (collection, discriminator updates, relabelling and the TRPO update; the
   evaluation at the end is excluded).
B. The reference: sb3-contrib's ``TRPO("MlpPolicy", ...)`` on the environment's own reward, with a
   network and hyperparameters mirroring the paper (100-100 tanh policy and value networks,
   5,000 steps per update, gamma 0.995, GAE lambda 0.97, max KL 0.01, 3 critic updates with
   minibatches of 128), one environment (SB3 wraps it in a DummyVecEnv), on the CPU.
   Reported: timesteps / seconds of ``model.learn``.
R. gymnasium's own ``env.step`` on one core, random actions (``table2_cost.reference_env_steps``), before A and
   after B: A's and B's throughputs are also printed as a ratio to it, figures that the VM's day moves much less
   than the steps/s themselves (both methods step the same simulator).
C. Wall time with the paper's evaluation protocol on (10 episodes with the mean action every 5,000
   steps): wall, training and evaluation seconds, and wall(C) / training time(A).

Peak resident memory of this process and of the largest child process (the environment workers)
is read from ``getrusage`` at the end.

Targets: training throughput (A) at least 15,000 steps/s and at least 6x sb3-contrib's TRPO (B);
peak memory of every process under 1 GiB.

Run (full budget, 200,000 steps each; takes a while)::

    python benchmarks/throughput.py

Quick check::

    python benchmarks/throughput.py --steps 10000 --sb3-steps 5000

The line before the last: ``per env.step: uid-gail X, sb3-contrib-trpo Y (env.step E steps/s on one core)``.
The last line is always ``uid-gail N steps/s, sb3-contrib-trpo M steps/s, ratio R``. Numbers
depend on the machine and on whatever else it runs: compare runs made on the same idle machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import resource
import sys
import tempfile
import time
import warnings
from pathlib import Path

import torch
from table2_cost import reference_env_steps  # benchmarks/ is on the path: this file runs as a script

#: torch's thread count before anything here changes it (``uidil`` training sets 1 thread).
DEFAULT_TORCH_THREADS = torch.get_num_threads()
REPO_ROOT = Path(__file__).resolve().parents[1]
TASK = "HalfCheetah-v5"
DEMO_GLOB = "uid-official/TRAJ_h5_D2/HalfCheetah-v2/*.h5"
GIB = 1024**3
#: steps of each env.step reference measurement
REF_STEPS = 20_000


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--steps", type=int, default=200_000, help="environment steps of each UID-GAIL run")
    p.add_argument(
        "--sb3-steps",
        type=int,
        default=None,
        help="environment steps of the sb3-contrib TRPO run (default: same as --steps)",
    )
    p.add_argument(
        "--data",
        type=Path,
        default=REPO_ROOT.parent / "shared" / "data",
        help="data folder holding uid-official/TRAJ_h5_D2/HalfCheetah-v2/*.h5",
    )
    p.add_argument("--skip-eval-run", action="store_true", help="skip run C (evaluation protocol on)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.sb3_steps is None:
        args.sb3_steps = args.steps
    if args.steps <= 0 or args.sb3_steps <= 0:
        p.error("--steps and --sb3-steps must be positive")
    return args


def maxrss_mib(who: int) -> float:
    """Peak resident set size in MiB (``ru_maxrss`` is in KiB on Linux)."""
    return resource.getrusage(who).ru_maxrss / 1024


def import_demos(data: Path, out: Path) -> tuple[Path, str]:
    from uidil.data import import_uid_h5, save

    files = sorted(data.glob(DEMO_GLOB))
    if not files:
        raise SystemExit(f"error: no demonstration files match {data / DEMO_GLOB} (set --data)")
    demos = import_uid_h5(files, task=TASK)
    path = save(demos, out / "demos.h5", overwrite=True)
    sources = ", ".join(f.stem for f in files)
    return path, f"{demos.n:,} transitions from {len(files)} files ({sources})"


def run_uid(demos: Path, out: Path, steps: int, seed: int, eval_every: int, eval_episodes: int) -> dict:
    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig

    cfg = TrainConfig(
        method="uid-gail",
        task=TASK,
        demos=str(demos),
        steps=steps,
        seed=seed,
        out=str(out),
        eval_every=eval_every,
        eval_episodes=eval_episodes,
    )
    summary = train_run(cfg, overwrite=False, resume=False, progress=False)
    summary["config"] = dataclasses.asdict(cfg)
    return summary


def run_sb3(steps: int, seed: int) -> dict:
    import gymnasium as gym
    from sb3_contrib import TRPO

    torch.set_num_threads(DEFAULT_TORCH_THREADS)  # uidil's train() set 1 thread; SB3 gets torch's default
    env = gym.make(TASK)
    with warnings.catch_warnings():
        # 5000 % 128 != 0: SB3 warns about one truncated critic minibatch per update, harmless here
        warnings.filterwarnings("ignore", message=".*mini-batch size.*")
        model = TRPO(
            "MlpPolicy",
            env,
            n_steps=5000,
            batch_size=128,
            n_critic_updates=3,
            gamma=0.995,
            gae_lambda=0.97,
            target_kl=0.01,
            seed=seed,
            verbose=0,
            device="cpu",
            policy_kwargs=dict(net_arch=dict(pi=[100, 100], vf=[100, 100]), activation_fn=torch.nn.Tanh),
        )
    threads = torch.get_num_threads()
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - t0
    done = model.num_timesteps
    env.close()
    return {"steps": done, "seconds": seconds, "steps_per_second": done / max(seconds, 1e-9), "threads": threads}


def versions() -> dict[str, str]:
    import gymnasium
    import mujoco
    import numpy
    import sb3_contrib
    import stable_baselines3

    return {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "mujoco": mujoco.__version__,
        "numpy": numpy.__version__,
        "stable-baselines3": stable_baselines3.__version__,
        "sb3-contrib": sb3_contrib.__version__,
    }


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    load_before = os.getloadavg()
    out = print
    out("uidil throughput benchmark")
    out(f"  task              {TASK}")
    out("  versions          " + ", ".join(f"{k} {v}" for k, v in versions().items()))
    out(
        f"  machine           {platform.machine()}, {os.cpu_count()} CPUs, load average {load_before[0]:.2f} "
        f"(1 min) at start"
    )
    out(
        f"  budgets           uid-gail {args.steps:,} steps per run, sb3-contrib TRPO {args.sb3_steps:,} steps, "
        f"seed {args.seed}"
    )

    with tempfile.TemporaryDirectory(prefix="uidil-bench-") as tmp:
        tmp = Path(tmp)
        demos, what = import_demos(args.data, tmp)
        out(f"  demonstrations    {what}")
        env_before = reference_env_steps(TASK, REF_STEPS, args.seed)
        out(f"\n[R] gymnasium env.step, 1 process, random actions: {env_before:,.0f} steps/s", flush=True)

        # A: training throughput, evaluation effectively off (only the final one, excluded anyway)
        out("\n[A] UID-GAIL + TRPO, evaluation off ...", flush=True)
        a = run_uid(demos, tmp / "run-a", args.steps, args.seed, eval_every=args.steps + 1, eval_episodes=1)
        rss_after_a = maxrss_mib(resource.RUSAGE_SELF)
        c_cfg = a["config"]
        out(
            f"    settings        batch {c_cfg['batch_size']}, {c_cfg['num_envs']} envs, "
            f"{c_cfg['num_workers']} workers, disc updates {c_cfg['disc_updates']}, hidden {c_cfg['hidden']}, "
            f"torch threads 1 collecting / {torch.get_num_threads()} updating (set by uidil)"
        )
        out(f"    steps           {a['steps']:,}")
        out(
            f"    training time   {a['train_seconds']:.2f} s (wall {a['wall_seconds']:.2f} s, "
            f"evaluation {a['eval_seconds']:.2f} s)"
        )
        out(f"    throughput      {a['steps_per_second']:,.0f} steps/s of training time")
        out(f"    final return    {a['final_return']:.1f} (mean action, 1 episode)")

        # B: the reference
        out("\n[B] sb3-contrib TRPO (MlpPolicy, 1 env in a DummyVecEnv, environment reward) ...", flush=True)
        b = run_sb3(args.sb3_steps, args.seed)
        out(
            f"    settings        n_steps 5000, batch_size 128, n_critic_updates 3, gamma 0.995, "
            f"gae_lambda 0.97, target_kl 0.01, pi/vf [100, 100] tanh, device cpu, torch threads {b['threads']} "
            f"(torch's default)"
        )
        out(f"    steps           {b['steps']:,}")
        out(f"    learn() time    {b['seconds']:.2f} s")
        out(f"    throughput      {b['steps_per_second']:,.0f} steps/s")

        env_after = reference_env_steps(TASK, REF_STEPS, args.seed)
        out(f"\n[R] gymnasium env.step again, after A and B: {env_after:,.0f} steps/s", flush=True)

        # C: the paper's evaluation protocol on
        c = None
        if not args.skip_eval_run:
            out("\n[C] UID-GAIL + TRPO, evaluation on (10 episodes every 5,000 steps) ...", flush=True)
            c = run_uid(demos, tmp / "run-c", args.steps, args.seed, eval_every=5000, eval_episodes=10)
            out(f"    steps           {c['steps']:,}")
            out(
                f"    wall time       {c['wall_seconds']:.2f} s "
                f"(training {c['train_seconds']:.2f} s, evaluation {c['eval_seconds']:.2f} s)"
            )
            out(f"    wall(C) / training time(A)  {c['wall_seconds'] / max(a['train_seconds'], 1e-9):.2f}")
            out(
                f"    wall throughput {c['steps'] / max(c['wall_seconds'], 1e-9):,.0f} steps/s "
                f"(training-time throughput {c['steps_per_second']:,.0f} steps/s)"
            )
            out(f"    final return    {c['final_return']:.1f} (mean of the last {c['final_window']} evaluations)")
        else:
            out("\n[C] skipped (--skip-eval-run)")

    # peak memory (children: the largest single terminated child, i.e. an environment worker)
    rss_self = maxrss_mib(resource.RUSAGE_SELF)
    rss_children = maxrss_mib(resource.RUSAGE_CHILDREN)
    largest = max(rss_self, rss_children)
    out("\nPeak resident memory")
    out(f"    main process    {rss_self:,.0f} MiB (after run A, before SB3: {rss_after_a:,.0f} MiB)")
    out(f"    largest child   {rss_children:,.0f} MiB")
    out(f"    largest < 1 GiB {'yes' if largest * 1024**2 < GIB else 'NO'} ({largest:,.0f} MiB)")

    n, m = a["steps_per_second"], b["steps_per_second"]
    ratio = n / max(m, 1e-9)
    load_after = os.getloadavg()
    out("\nTargets: uid-gail >= 15,000 steps/s and >= 6x sb3-contrib TRPO; peak memory < 1 GiB")
    out(f"    throughput >= 15,000 steps/s  {'yes' if n >= 15_000 else 'no'}")
    out(f"    ratio >= 6.0                  {'yes' if ratio >= 6.0 else 'no'}")
    out(f"    load average at end           {load_after[0]:.2f} (1 min); other work on the CPUs skews all numbers")
    env_step = (env_before + env_after) / 2
    out(
        f"per env.step: uid-gail {n / env_step:.3f}, sb3-contrib-trpo {m / env_step:.3f} "
        f"(env.step {env_step:,.0f} steps/s on one core, the mean of before and after)"
    )
    out(f"uid-gail {round(n)} steps/s, sb3-contrib-trpo {round(m)} steps/s, ratio {ratio:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
