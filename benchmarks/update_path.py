"""Where one training iteration's update time goes, and what the multi-tensor Adam saves.

One iteration of an adversarial run at the defaults (batch 5,000 = 250 steps x 20 environments,
two 100-unit layers, 5 discriminator updates with the gradient penalty, TRPO with 3 epochs of value
fitting) on a rollout of HalfCheetah-v5's shapes drawn from the shipped D2 set (observations and
actions of its demonstrations plus noise: the arithmetic does not depend on the values). Timed
pieces, milliseconds per iteration, the median over ``--repeats``:

* ``discriminator``: ``OnlineTrainer.reward`` (5 discriminator updates with the penalty, then the reward);
* ``trpo: advantages``: ``update_inputs`` (the value of 10,000 observations, GAE);
* ``trpo: policy step``: the natural-gradient step (conjugate gradient, line search);
* ``trpo: value fitting``: ``fit_value`` (3 epochs of minibatches of 256).

Each piece runs twice in the same process: with the optimisers uidil builds (``uidil.nets.adam``,
Adam's multi-tensor update) and, as the reference, with torch's default per-tensor loop; the
parameters after both are compared bit for bit, and the last line is the ratio of the two totals.

Run::

    python benchmarks/update_path.py                 # one torch thread (two runs at a time, one core each)
    python benchmarks/update_path.py --threads 2     # both cores for the updates (one run at a time); also
                                                     # TRPO's value fit beside its policy step against in sequence
    python benchmarks/update_path.py --quick         # smoke run, seconds
    python benchmarks/update_path.py --profile       # also torch's profiler over 5 iterations: time per operator
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch


def build(default_adam: bool, seed: int = 0):
    """A trainer at the defaults on the shipped D2 set; ``default_adam``: torch's per-tensor Adam instead."""
    from uidil.algorithms.methods import resolve_defaults
    from uidil.algorithms.online import OnlineTrainer
    from uidil.algorithms.run import validate
    from uidil.config import TrainConfig
    from uidil.data.shipped import shipped_dataset

    cfg = resolve_defaults(
        TrainConfig(method="gail", task="HalfCheetah-v5", demos=str(shipped_dataset("halfcheetah-v5-d2.h5")), seed=seed)
    )
    labelled, demos, _ = validate(cfg)
    trainer = OnlineTrainer(cfg, labelled, demos)
    trainer.learner.cfg.overlap_value_fit = False  # the pieces are timed one after the other (overlap(): beside)
    if default_adam:
        assert trainer.imitation is not None
        trainer.imitation.disc_opt = torch.optim.Adam(
            trainer.imitation.disc.parameters(), lr=cfg.disc_lr, foreach=False
        )
        trainer.learner.value_opt = torch.optim.Adam(
            trainer.value.v.parameters(), lr=trainer.learner.cfg.value_lr, foreach=False
        )
    return cfg, demos, trainer


def rollout(demos, T: int, N: int, seed: int):
    """A [T, N] rollout of the set's shapes: demonstration pairs plus noise, the task's reward fields."""
    from uidil.rl.common import Rollout

    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(demos.observations), T * N)
    obs = (demos.observations[idx] + 0.1 * rng.standard_normal(demos.observations[idx].shape)).astype(np.float32)
    act = (demos.actions[idx] + 0.1 * rng.standard_normal(demos.actions[idx].shape)).astype(np.float32)
    shape = (T, N)
    return Rollout(
        obs=obs.reshape(T, N, -1),
        actions=act.reshape(T, N, -1),
        log_probs=np.zeros(shape, np.float32),
        next_obs=obs.reshape(T, N, -1).copy(),
        env_rewards=np.zeros(shape, np.float32),
        terminated=np.zeros(shape, bool),
        truncated=np.zeros(shape, bool),
    )


def one_iteration(trainer, buf) -> dict[str, float]:
    """The update pieces of one iteration on ``buf``, seconds each (the order training runs them in)."""
    from uidil.rl.common import fit_value, update_inputs

    learner, cfg = trainer.learner, trainer.learner.cfg
    t = {}
    t0 = time.perf_counter()
    trainer.reward(buf)
    t1 = time.perf_counter()
    obs, act, adv, ret = update_inputs(trainer.value, buf, cfg)
    t2 = time.perf_counter()
    # the whole TRPO update (advantages again, the policy step, value fitting) minus its parts timed apart
    learner.update(buf)
    t3 = time.perf_counter()
    g = torch.Generator().manual_seed(0)
    fit_value(trainer.value, learner.value_opt, obs, ret, cfg.value_epochs, cfg.value_minibatch, g)
    t4 = time.perf_counter()
    t["discriminator"] = t1 - t0
    t["trpo: advantages"] = t2 - t1
    t["trpo: value fitting"] = t4 - t3
    t["trpo: policy step"] = max(0.0, (t3 - t2) - (t2 - t1) - (t4 - t3))
    return t


def params(trainer) -> torch.Tensor:
    mods = [trainer.policy, trainer.value, trainer.imitation.disc]
    return torch.cat([p.detach().reshape(-1) for m in mods for p in m.parameters()])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=20, help="iterations timed per arm (after 2 warm-up ones)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads for the updates")
    ap.add_argument("--quick", action="store_true", help="smoke run: 2 iterations of a small batch")
    ap.add_argument("--profile", action="store_true", help="also print torch's profiler table over 5 iterations")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    repeats, T = (2, 25) if args.quick else (args.repeats, 250)
    arms = {}
    final = {}
    for name, default_adam in (("uidil (multi-tensor Adam)", False), ("reference (per-tensor Adam)", True)):
        _, demos, trainer = build(default_adam)
        times: list[dict[str, float]] = []
        for i in range(repeats + 2):
            t = one_iteration(trainer, rollout(demos, T, 20, seed=i))
            if i >= 2:
                times.append(t)
        arms[name] = {k: 1000 * statistics.median(x[k] for x in times) for k in times[0]}
        final[name] = params(trainer)
    pieces = list(next(iter(arms.values())))
    print(f"update path per iteration (batch {T * 20:,}, torch threads {args.threads}, median of {repeats}), ms")
    print(f"{'':24s}" + "".join(f"{n:>30s}" for n in arms))
    for k in pieces:
        print(f"{k:24s}" + "".join(f"{a[k]:30.1f}" for a in arms.values()))
    totals = [sum(a.values()) for a in arms.values()]
    print(f"{'total':24s}" + "".join(f"{x:30.1f}" for x in totals))
    a, b = final.values()
    print(f"parameters after {repeats + 2} iterations bit-identical: {torch.equal(a, b)}")
    print(f"update path: uidil {totals[0]:.1f} ms, reference {totals[1]:.1f} ms, ratio {totals[1] / totals[0]:.2f}x")
    if args.threads > 1:
        overlap(T, repeats, args.threads)
    if args.profile:
        profile(T, repeats=2 if args.quick else 5)


def overlap(T: int, repeats: int, threads: int) -> None:
    """TRPO's update with ``threads`` torch threads: the value fit in a second thread beside the policy step
    (uidil's default) against the two in sequence, timed on the same batch; the overlapped parameters are
    compared bit for bit with the sequential update on one thread."""
    import copy

    _, demos, trainer = build(False)
    buf = rollout(demos, T, 20, seed=0)
    trainer.reward(buf)
    ms, final = {}, {}
    for name, n, on in (("one thread", 1, False), ("in sequence", threads, False), ("overlapped", threads, True)):
        learner = copy.deepcopy(trainer.learner)
        learner.cfg.overlap_value_fit = on
        torch.set_num_threads(n)
        times = []
        for i in range(repeats + 2):
            t0 = time.perf_counter()
            learner.update(buf)
            if i >= 2:
                times.append(time.perf_counter() - t0)
        ms[name] = 1000 * statistics.median(times)
        final[name] = torch.cat(
            [p.detach().reshape(-1) for m in (learner.policy, learner.value) for p in m.parameters()]
        )
    torch.set_num_threads(threads)
    same = torch.equal(final["overlapped"], final["one thread"])
    print(
        f"trpo update (advantages, policy step, value fit) at {threads} threads, median of {repeats}: in sequence "
        f"{ms['in sequence']:.1f} ms, value fit beside the policy step {ms['overlapped']:.1f} ms "
        f"(one thread {ms['one thread']:.1f} ms); ratio {ms['in sequence'] / ms['overlapped']:.2f}x; "
        f"parameters equal to one thread's in sequence: {same}"
    )


def profile(T: int, repeats: int) -> None:
    """torch's profiler over ``repeats`` iterations' updates (the discriminator's, TRPO's): self time per operator."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile

    _, demos, trainer = build(False)
    for i in range(2):
        one_iteration(trainer, rollout(demos, T, 20, seed=i))
    with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
        for i in range(repeats):
            buf = rollout(demos, T, 20, seed=10 + i)
            trainer.reward(buf)
            trainer.learner.update(buf)
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=15))


if __name__ == "__main__":
    main()
