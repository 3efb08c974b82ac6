"""What the paper's Table 2 grid costs on this machine: measured throughput, projected hours.

The grid: HalfCheetah-v5 and Walker2d-v5 x demonstration sets D1 and D2 x methods gail, uid-gail,
wail, uid-wail x 5 seeds x 5,000,000 environment steps = 80 runs, each evaluated with 10 episodes
of the mean action (up to 1,000 steps each); the reported number is the mean of the last 100
evaluations. Two evaluation schedules:

* ``paper``: every 5,000 steps throughout (1,000 evaluations per 5M run);
* ``tail``: every 5,000 steps inside the final window of 100 x 5,000 = 500,000 steps, every 50,000
  steps before it (4.5M / 50k = 90 + 100 = 190 evaluations per 5M run).

What is measured, for each task (the UID authors' D2 files ``TRAJ_h5_D2/<Task>-v2/*.h5``,
imported into a temporary file):

1. Reference: gymnasium's own ``env.step`` (``gym.make``, with its wrappers) in this process on
   one core, uniform random actions, reset at every episode end: environment steps per second.
2. Training throughput of each method (gail, uid-gail, wail, uid-wail) at the default settings
   (``TrainConfig``: batch 5,000, 20 environments, 2 worker processes, torch threads 0 = every
   core for the updates), ``--steps`` steps each, evaluation off except the final one:
   ``summary['steps_per_second']`` = learner steps per second of training time (collection,
   discriminator updates, relabelling, TRPO update; evaluation and checkpoints excluded). It
   includes the first iteration, which also waits for the workers to build their environments.
   With ``--repeats N`` each is trained N times and the fastest kept: other jobs on a shared
   machine slow some measurements several-fold (two torch threads waiting for a busy core).
3. Evaluation throughput: ``Collector(...).evaluate(actor)`` (10 episodes split over the 2 worker
   processes, as in training) with the policy trained in 2. The rate counts the steps actually
   simulated: a worker steps all its copies until its last episode ends, so it simulates
   (longest episode of the worker) x (its copies) steps; the median of ``--evals`` evaluations.
   Where an episode ended before 1,000 steps (Walker2d falls early under a briefly trained
   policy), the same policy is timed again with termination off (``terminate_when_unhealthy=False``:
   every episode runs 1,000 steps of the same simulation, a fallen walker's steps included, which
   cost somewhat more than a walking one's), and that rate is the one the projection uses.
4. With ``--concurrent``: two runs at the same time (seeds s and s + 1), each on one core
   (``num_workers 0``: collection in the training process; one torch thread), for each method;
   printed as an extra projection of the grid run two at a time. Such runs draw other random
   streams than 2-worker runs (as reproducible, not the same numbers).

The projection assumes full 1,000-step evaluation episodes (an upper bound: Walker2d episodes that
fall end early), the same throughput for D1 as for D2 (same networks and batch; only the
demonstration pairs sampled differ) and over the whole 5M steps as over the measured ``--steps``,
and the 80 runs executed one after another, each using both cores. Per run: training seconds
(5M / training throughput) + evaluation seconds (evaluations x 10 x 1,000 / evaluation
throughput) + the run's fixed overhead measured in 2 (start-up, demonstration loading, final
checkpoint: wall time of the ``train`` call - training - evaluation).

Run (about 2.5 minutes on 2 idle cores, each repeat adds as much)::

    python benchmarks/table2_cost.py
    python benchmarks/table2_cost.py --repeats 2  # on a machine shared with other work
    python benchmarks/table2_cost.py --concurrent # also: two one-core runs at a time
    UIDIL_DIRECT_STEP=0 python benchmarks/table2_cost.py   # gymnasium steps MuJoCo (the old path)
    python benchmarks/table2_cost.py --quick      # smoke run, seconds; numbers meaningless

The last line is always ``table2 80x5M: paper H1 h, tail H2 h``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
TASKS = ("HalfCheetah-v5", "Walker2d-v5")
METHODS = ("gail", "uid-gail", "wail", "uid-wail")
FAMILY = {"gail": "GAIL-type", "uid-gail": "GAIL-type", "wail": "WAIL-type", "uid-wail": "WAIL-type"}
SCHEDULES = ("paper", "tail")
# the grid
RUN_STEPS = 5_000_000
DEMO_SETS = ("D1", "D2")
SEEDS = 5
EVAL_EVERY = 5000
EVAL_WINDOW = 100
SPARSE_EVERY = 50_000
EVAL_EPISODES = 10
EPISODE_STEPS = 1000
#: keyword arguments that make every episode of a task last the full time limit
NO_TERMINATION = {"Walker2d-v5": {"terminate_when_unhealthy": False}}


def evaluation_steps(
    steps: int, schedule: str, eval_every: int = EVAL_EVERY, window: int = EVAL_WINDOW, sparse_every: int = SPARSE_EVERY
) -> list[int]:
    """The learner steps at which a run of ``steps`` steps evaluates.

    ``paper``: every ``eval_every`` steps (``eval_every, 2 eval_every, ... <= steps``).
    ``tail``: the final window is the last ``window * eval_every`` steps, after
    ``start = steps - window * eval_every``: every ``eval_every`` steps inside it (the multiples of
    ``eval_every`` above ``start``), every ``sparse_every`` steps before it (the multiples of
    ``sparse_every`` up to ``start``); so the last ``window`` evaluations are ``eval_every`` apart,
    as in ``paper``. Both: one more at ``steps`` when the last one falls short of it (training
    always ends with an evaluation).
    """
    if steps <= 0:
        return []
    if min(eval_every, window, sparse_every) <= 0:
        raise ValueError("eval_every, window and sparse_every must be positive")
    if schedule == "paper":
        start = 0
    elif schedule == "tail":
        start = max(0, steps - window * eval_every)
    else:
        raise ValueError(f"unknown evaluation schedule {schedule!r} (known: {', '.join(SCHEDULES)})")
    at = list(range(sparse_every, start + 1, sparse_every))
    at += list(range((start // eval_every + 1) * eval_every, steps + 1, eval_every))
    if not at or at[-1] != steps:
        at.append(steps)
    return at


def evaluations(
    steps: int, schedule: str, eval_every: int = EVAL_EVERY, window: int = EVAL_WINDOW, sparse_every: int = SPARSE_EVERY
) -> int:
    """How many evaluations a run of ``steps`` steps makes (5M steps: paper 1,000, tail 190)."""
    return len(evaluation_steps(steps, schedule, eval_every, window, sparse_every))


def config_evaluations(steps: int, schedule: str) -> int | None:
    """The same count from uidil's own schedule (``TrainConfig.eval_schedule``), where it exists."""
    try:
        from uidil.config import TrainConfig
        from uidil.config import evaluations as count
    except ImportError:
        return None
    try:
        return int(
            count(
                TrainConfig(
                    steps=steps,
                    eval_schedule=schedule,
                    eval_every=EVAL_EVERY,
                    eval_window=EVAL_WINDOW,
                    eval_sparse_every=SPARSE_EVERY,
                )
            )
        )
    except TypeError:  # an older TrainConfig without these fields
        return None


def train_function():
    """uidil's training entry point: ``train(cfg, overwrite, resume, progress) -> summary``."""
    try:
        from uidil.algorithms.run import train_run as train
    except ImportError:  # older trees: uidil.algorithms.adversarial.train
        from uidil.algorithms.adversarial import train
    return train


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--steps", type=int, default=100_000, help="training steps of each measurement (default 100,000)")
    p.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="train each (task, method) this many times and keep the fastest, the least disturbed by "
        "other work on the machine (default 1)",
    )
    p.add_argument(
        "--evals",
        type=int,
        default=3,
        help="evaluations (of 10 episodes) timed per task; the median rate is used (default 3)",
    )
    p.add_argument("--ref-steps", type=int, default=20_000, help="steps of the raw env.step reference (default 20,000)")
    p.add_argument("--quick", action="store_true", help="smoke run: 10,000 steps, 1 evaluation, 2,000 reference steps")
    p.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    p.add_argument(
        "--data",
        type=Path,
        default=REPO_ROOT.parent / "shared" / "data",
        help="data folder holding uid-official/TRAJ_h5_D2/<Task>-v2/*.h5",
    )
    p.add_argument(
        "--concurrent",
        action="store_true",
        help="also time two runs at once, each on one core (num_workers 0, torch threads 1), and "
        "project the grid run two at a time (printed before the last line, which stays the "
        "default settings one after another)",
    )
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.quick:
        args.steps, args.evals, args.ref_steps, args.repeats = 10_000, 1, 2_000, 1
    if min(args.steps, args.evals, args.ref_steps, args.repeats) <= 0:
        p.error("--steps, --repeats, --evals and --ref-steps must be positive")
    return args


def import_demos(data: Path, task: str, out: Path) -> tuple[Path, str]:
    from uidil.data import import_uid_h5, save

    pattern = f"uid-official/TRAJ_h5_D2/{task.split('-')[0]}-v2/*.h5"
    files = sorted(data.glob(pattern))
    if not files:
        raise SystemExit(f"error: no demonstration files match {data / pattern} (set --data)")
    demos = import_uid_h5(files, task=task)
    path = save(demos, out / f"{task}-d2.h5", overwrite=True)
    return path, f"{demos.n:,} transitions from {len(files)} files"


def reference_env_steps(task: str, steps: int, seed: int) -> float:
    """gymnasium's ``env.step`` (``gym.make``, wrappers included), one process: steps per second."""
    import gymnasium as gym

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make(task)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(env.action_space.low, env.action_space.high, (steps, env.action_space.shape[0]))
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    seconds = time.perf_counter() - t0
    env.close()
    return steps / seconds


def train_once(task: str, method: str, demos: Path, out: Path, steps: int, seed: int, **overrides) -> dict:
    from uidil.config import TrainConfig

    train = train_function()
    cfg = TrainConfig(
        method=method,
        task=task,
        demos=str(demos),
        steps=steps,
        seed=seed,
        out=str(out),
        eval_every=steps + 1,
        eval_episodes=1,
        checkpoint_every=10 * steps,
        **overrides,
    )
    t0 = time.perf_counter()
    summary = train(cfg, overwrite=False, resume=False, progress=False)
    summary["outer_seconds"] = time.perf_counter() - t0  # wall time of the call, start-up included
    return summary


#: ``--concurrent``: each of two simultaneous runs on one core (collection in-process, one torch thread)
CONCURRENT_SETTINGS = {"num_workers": 0, "torch_threads": 1}


def _concurrent_child(barrier, queue, task, method, demos, out, steps, seed) -> None:  # pragma: no cover
    import uidil.algorithms  # noqa: F401  (imports done before the start line)

    train_function()
    barrier.wait()
    s = train_once(task, method, demos, out, steps, seed, **CONCURRENT_SETTINGS)
    queue.put({k: s[k] for k in ("steps", "steps_per_second", "train_seconds", "outer_seconds", "eval_seconds")})


def train_pair(task: str, method: str, demos: Path, out: Path, steps: int, seed: int) -> list[dict]:
    """Two runs (seeds ``seed``, ``seed + 1``) at the same time, each with :data:`CONCURRENT_SETTINGS`."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    barrier, queue = ctx.Barrier(2), ctx.Queue()
    procs = [
        ctx.Process(
            target=_concurrent_child, args=(barrier, queue, task, method, demos, out / f"pair{k}", steps, seed + k)
        )
        for k in range(2)
    ]
    for p in procs:
        p.start()
    results = [queue.get() for _ in procs]
    for p in procs:
        p.join()
        if p.exitcode:
            raise SystemExit(f"error: a concurrent run of {method} on {task} failed (exit code {p.exitcode})")
    return results


def eval_throughput(task: str, run_dir: Path, evals: int, seed: int, env_kwargs: dict | None = None) -> dict:
    """Time ``evals`` evaluations of 10 episodes of a trained policy in 2 worker processes."""
    from uidil.config import TrainConfig
    from uidil.envs.vector import Collector
    from uidil.evaluate import load_policy

    _, actor = load_policy(run_dir)
    d = TrainConfig()
    workers = d.num_workers
    bounds = np.linspace(0, d.eval_episodes, workers + 1).astype(int)  # the Collector's split of the episodes
    with Collector(
        task,
        workers,
        1,
        eval_episodes=d.eval_episodes,
        env_kwargs=env_kwargs,
        seed=seed,
        eval_seed=seed + 10_000,
        num_workers=workers,
    ) as col:
        col.evaluate(actor)  # warm-up: the workers build their environments
        rates, seconds, lengths = [], [], []
        for _ in range(evals):
            t0 = time.perf_counter()
            _, length = col.evaluate(actor)
            seconds.append(time.perf_counter() - t0)
            simulated = sum(int(length[lo:hi].max()) * (hi - lo) for lo, hi in zip(bounds[:-1], bounds[1:]))
            rates.append(simulated / seconds[-1])
            lengths.extend(length.tolist())
    return {
        "steps_per_second": float(np.median(rates)),
        "rates": rates,
        "seconds_per_eval": float(np.median(seconds)),
        "mean_length": float(np.mean(lengths)),
        "min_length": int(np.min(lengths)),
        "episodes": d.eval_episodes,
        "workers": workers,
    }


def _rates(e: dict) -> str:
    return "[" + ", ".join(f"{r:,.0f}" for r in e["rates"]) + "]"


def load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def stepping() -> str:
    try:
        from uidil.envs import fast
    except ImportError:
        return "gymnasium env.step (no uidil.envs.fast)"
    if not fast.enabled():
        return "gymnasium env.step (UIDIL_DIRECT_STEP=0)"
    return (
        "direct MuJoCo stepping for "
        + ", ".join(fast.SUPPORTED_KWARGS)
        + " (uidil.envs.fast; UIDIL_DIRECT_STEP=0: gymnasium)"
    )


def versions() -> str:
    import gymnasium
    import mujoco
    import torch

    return (
        f"python {platform.python_version()}, torch {torch.__version__}, gymnasium {gymnasium.__version__}, "
        f"mujoco {mujoco.__version__}, numpy {np.__version__}"
    )


def measure_training(args: argparse.Namespace, task: str, method: str, demos: Path, tmp: Path) -> dict:
    """Train ``method`` on ``task`` ``--repeats`` times (run folders under ``tmp``), printing each; returns the
    summary of the fastest, with its overhead (wall time outside training and evaluation)."""
    tries = []
    for r in range(args.repeats):
        s = train_once(task, method, demos, tmp / f"{task}-{method}-{r}", args.steps, args.seed)
        s["overhead_seconds"] = max(0.0, s["outer_seconds"] - s["train_seconds"] - s["eval_seconds"])
        tries.append(s)
        print(
            f"  train {method:<9}{s['steps_per_second']:>8,.0f} steps/s  ({s['steps']:,} steps in "
            f"{s['train_seconds']:.1f} s, overhead {s['overhead_seconds']:.1f} s; {load()})",
            flush=True,
        )
    kept = max(tries, key=lambda x: x["steps_per_second"])
    if args.repeats > 1:
        print(f"  train {method:<9}{kept['steps_per_second']:>8,.0f} steps/s  kept (fastest of {args.repeats})")
    return kept


def measure_pair(args: argparse.Namespace, task: str, method: str, demos: Path, tmp: Path) -> list[dict]:
    """Train two one-core runs of ``method`` on ``task`` at once (``--concurrent``), printing their rates; returns
    their summaries."""
    pair = train_pair(task, method, demos, tmp / f"{task}-{method}-pair", args.steps, args.seed)
    print(
        f"  2 at once {method:<9}"
        + " + ".join(f"{x['steps_per_second']:,.0f}" for x in pair)
        + f" = {sum(x['steps_per_second'] for x in pair):,.0f} steps/s  (each: "
        + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in CONCURRENT_SETTINGS.items())
        + f"; {load()})",
        flush=True,
    )
    return pair


def measure_evaluation(args: argparse.Namespace, task: str, trained: Path) -> dict:
    """Time evaluations of the policy of run folder ``trained`` on ``task``, printing the rate; returns the
    measurement the projection uses (with termination off where an episode ended early)."""
    e = eval_throughput(task, trained, args.evals, args.seed)
    print(
        f"  evaluation   {e['steps_per_second']:>8,.0f} steps/s simulated, median of {_rates(e)}  "
        f"({e['seconds_per_eval']:.2f} s per "
        f"evaluation of {e['episodes']} episodes in {e['workers']} workers, {args.methods[-1]} policy after "
        f"{args.steps:,} steps: episode length mean {e['mean_length']:.0f}, min {e['min_length']}; {load()})",
        flush=True,
    )
    if e["min_length"] < EPISODE_STEPS and task in NO_TERMINATION:
        # episodes that end early cost resets and idle copies, not 1,000-step episodes: time
        # full episodes of the same policy with termination off (same physics per step)
        e = eval_throughput(task, trained, args.evals, args.seed, NO_TERMINATION[task])
        print(
            f"  eval, full   {e['steps_per_second']:>8,.0f} steps/s simulated, median of {_rates(e)}  "
            f"({e['seconds_per_eval']:.2f} s "
            f"per evaluation, {NO_TERMINATION[task]}: episode length mean {e['mean_length']:.0f}; "
            f"used for the projection; {load()})",
            flush=True,
        )
    return e


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    out = print
    out("Table 2 cost benchmark (uidil)")
    out(f"  versions     {versions()}")
    out(f"  machine      {platform.machine()}, {os.cpu_count()} CPUs, {load()} at start")
    out(
        f"  measurement  {args.steps:,} training steps per method, {args.evals} timed evaluations per task, "
        f"{args.ref_steps:,} reference steps, seed {args.seed}" + ("  [--quick: smoke run]" if args.quick else "")
    )
    n_eval = {s: evaluations(RUN_STEPS, s) for s in SCHEDULES}
    from_config = {s: config_evaluations(RUN_STEPS, s) for s in SCHEDULES}
    if all(v is not None for v in from_config.values()):
        agree = "agrees" if from_config == n_eval else f"DISAGREES: {from_config}"
        out(f"  schedules    uidil.config.evaluations {agree} with this script's evaluations()")
    out(f"  stepping     {stepping()}")
    out(
        f"  grid         {len(TASKS)} tasks x {len(DEMO_SETS)} demo sets x {len(METHODS)} methods x {SEEDS} seeds "
        f"x {RUN_STEPS:,} steps = {len(TASKS) * len(DEMO_SETS) * len(METHODS) * SEEDS} runs; evaluations per run: "
        + ", ".join(f"{s} {n:,}" for s, n in n_eval.items())
        + f" (x {EVAL_EPISODES} episodes x {EPISODE_STEPS:,} steps)"
    )

    ref: dict[str, float] = {}
    runs: dict[tuple[str, str], dict] = {}
    pairs: dict[tuple[str, str], list[dict]] = {}
    evals: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="uidil-table2-") as tmp:
        tmp = Path(tmp)
        for task in args.tasks:
            demos, what = import_demos(args.data, task, tmp)
            out(f"\n[{task}] demonstrations: {what}")
            ref[task] = reference_env_steps(task, args.ref_steps, args.seed)
            out(f"  reference    gymnasium env.step, 1 process, random actions: {ref[task]:,.0f} steps/s  ({load()})")
            for method in args.methods:
                runs[task, method] = measure_training(args, task, method, demos, tmp)
                if args.concurrent:
                    pairs[task, method] = measure_pair(args, task, method, demos, tmp)
            evals[task] = measure_evaluation(args, task, tmp / f"{task}-{args.methods[-1]}-0")

    # ----------------------------------------------------------------------------- tables
    out("\nThroughput (steps/s; ratio = / gymnasium env.step on 1 core)")
    out(f"  {'task':<15}{'method':<10}{'family':<11}{'train':>9}{'ratio':>7}{'eval':>9}{'ratio':>7}{'env.step':>10}")
    for (task, method), s in runs.items():
        sps, e = s["steps_per_second"], evals[task]["steps_per_second"]
        out(
            f"  {task:<15}{method:<10}{FAMILY[method]:<11}{sps:>9,.0f}{sps / ref[task]:>6.2f}x{e:>9,.0f}"
            f"{e / ref[task]:>6.2f}x{ref[task]:>10,.0f}"
        )

    per_run = len(DEMO_SETS) * SEEDS
    eval_steps = {s: n * EVAL_EPISODES * EPISODE_STEPS for s, n in n_eval.items()}
    out(
        f"\nProjected hours per 5M run (full {EPISODE_STEPS:,}-step evaluation episodes; training + evaluation "
        f"+ overhead)"
    )
    out(
        f"  {'task':<15}{'method':<10}{'train h':>9}"
        + "".join(f"{s + ' eval h':>14}{s + ' run h':>13}" for s in SCHEDULES)
    )
    total = {s: 0.0 for s in SCHEDULES}
    train_total = 0.0
    eval_total = {s: 0.0 for s in SCHEDULES}
    for (task, method), s in runs.items():
        train_h = RUN_STEPS / s["steps_per_second"] / 3600
        over_h = s["overhead_seconds"] / 3600
        row = f"  {task:<15}{method:<10}{train_h:>9.3f}"
        train_total += per_run * train_h
        for sched in SCHEDULES:
            ev_h = eval_steps[sched] / evals[task]["steps_per_second"] / 3600
            row += f"{ev_h:>14.3f}{train_h + ev_h + over_h:>13.3f}"
            total[sched] += per_run * (train_h + ev_h + over_h)
            eval_total[sched] += per_run * ev_h
        out(row)
    measured = len(runs)
    full = len(TASKS) * len(METHODS)
    out(
        f"\nGrid: {per_run} runs per (task, method) ({len(DEMO_SETS)} demo sets x {SEEDS} seeds), "
        f"{measured * per_run} runs, one after another"
    )
    if measured < full:
        out(f"  (only {measured} of {full} task-method pairs measured: the totals cover {measured * per_run} runs)")
    for sched in SCHEDULES:
        out(
            f"  {sched:<6} training {train_total:6.1f} h + evaluation {eval_total[sched]:6.1f} h "
            f"({n_eval[sched]:,} evaluations per run) + overhead = {total[sched]:6.1f} h"
        )
    out(f"  target: tail <= 8 h on this 2-core machine: {'met' if total['tail'] <= 8 else 'MISSED'}")
    if pairs:
        # two at a time: each run's training at its concurrent rate, two runs per slot; evaluation on
        # one core each while the other core evaluates or trains the other run: the same core-seconds
        # as the 2-worker evaluation measured above, so the same hours in total
        conc = {s: 0.0 for s in SCHEDULES}
        conc_train = 0.0
        for (task, method), pair in pairs.items():
            sps = float(np.mean([x["steps_per_second"] for x in pair]))
            t_h = per_run * RUN_STEPS / sps / 3600 / 2
            over_h = (
                per_run
                * float(np.mean([x["outer_seconds"] - x["train_seconds"] - x["eval_seconds"] for x in pair]))
                / 3600
                / 2
            )
            conc_train += t_h
            for sched in SCHEDULES:
                conc[sched] += t_h + over_h + per_run * eval_steps[sched] / evals[task]["steps_per_second"] / 3600
        out(
            f"  two runs at a time ({', '.join(f'{k} {v}' for k, v in CONCURRENT_SETTINGS.items())} each; other "
            f"random streams than 2 workers, as reproducible): training {conc_train:.1f} h; "
            + ", ".join(f"{sched} {conc[sched]:.1f} h" for sched in SCHEDULES)
        )
    out(f"  {load()} at end; other work on the CPUs skews every number")
    out(f"table2 80x5M: paper {total['paper']:.1f} h, tail {total['tail']:.1f} h")
    return 0


if __name__ == "__main__":
    sys.exit(main())
