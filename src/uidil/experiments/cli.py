"""``uid sweep``: run a spec's grid locally or on Ray; ``uid sweep status DIR``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from uidil.cli_demos import friendly
from uidil.errors import UidError, unknown_name

console = Console()
BACKENDS = ("local", "ray")


@friendly
def sweep_command(
    spec: Annotated[
        str, typer.Argument(help="Spec file (TOML, see experiments/), or 'status' to show a sweep folder.")
    ],
    folder: Annotated[Path | None, typer.Argument(help="With 'status': the sweep folder.")] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            help="Sweep folder: one run folder per run, resumable. Required "
            "to run a spec (not with --dry-run or status)."
        ),
    ] = None,
    backend: Annotated[
        str, typer.Option(help="local (subprocesses of this machine) or ray (a Ray cluster).")
    ] = "local",
    workers: Annotated[
        int | None,
        typer.Option(help="Runs at once (local default 1; ray default: the cluster's CPUs / --cpus-per-run)."),
    ] = None,
    address: Annotated[
        str | None, typer.Option(help="ray: address of a running cluster (default: start a local Ray).")
    ] = None,
    cpus_per_run: Annotated[
        float, typer.Option(help="ray: CPUs each run holds (size it to the run's --num-workers).")
    ] = 2.0,
    retries: Annotated[int, typer.Option(help="Attempts after the first for a failed run.")] = 2,
    retry_failed: Annotated[
        bool,
        typer.Option(
            help="Give runs recorded as failed a fresh round of attempts (once the cause, e.g. a full disk, is fixed)."
        ),
    ] = False,
    preset: Annotated[
        str | None, typer.Option(help="fast: every run at the fast preset's tiny budget (a smoke test of a spec).")
    ] = None,
    dry_run: Annotated[bool, typer.Option(help="List the runs and the projected hours; run nothing.")] = False,
    only: Annotated[
        list[str] | None,
        typer.Option(help="Only the runs whose folder name matches this glob, e.g. 'HalfCheetah-v5/*' (repeatable)."),
    ] = None,
    seeds: Annotated[
        str | None,
        typer.Option(
            help="Only these of the spec's seeds, e.g. 0,1,2 (a smaller "
            "sweep first; the rest later into the same --out)."
        ),
    ] = None,
    reuse: Annotated[
        list[Path] | None,
        typer.Option(
            help="A folder of finished runs (an earlier sweep, or a "
            "report's runs/ kept with --keep-runs) whose runs of the same "
            "name, budget and settings are copied in instead of trained: "
            "a sweep continued on a new machine (repeatable)."
        ),
    ] = None,
    steps: Annotated[
        int | None,
        typer.Option(
            help="Every online run's budget instead of the spec's (recorded "
            "in sweep.json; a later call with more steps extends the same "
            "runs by resuming them)."
        ),
    ] = None,
) -> None:
    """Run every run of a spec, each in its own folder under --out named from its settings.

    Finished runs are skipped, interrupted ones resume from their last checkpoint, a failed run is
    retried up to --retries times and then recorded with its error while the others go on.
    'uid sweep status DIR' shows done / running / failed / pending runs with their steps.
    """
    from uidil.experiments.spec import load_spec

    if spec == "status":
        if folder is None:
            raise UidError("'uid sweep status' needs the sweep folder: uid sweep status DIR")
        show_status(folder, retries)
        return
    if folder is not None:
        raise UidError(f"unexpected argument {str(folder)!r}: give the sweep folder with --out")
    if backend not in BACKENDS:
        raise unknown_name("backend", backend, BACKENDS)
    s = load_spec(spec, preset)
    s = _budget(s, seeds, steps)
    if only:
        import dataclasses
        import fnmatch

        runs = [r for r in s.runs if any(fnmatch.fnmatchcase(r.name, pat) for pat in only)]
        if not runs:
            raise UidError(
                f"no run of {spec} matches --only {' '.join(only)}; 'uid sweep {spec} --dry-run' lists their names"
            )
        s = dataclasses.replace(s, runs=runs)
    if dry_run:
        from uidil.experiments.sweep import check_plan

        check_plan(s, s.runs, out)  # what the real sweep would refuse, refused here
        show_plan(s, out)
        return
    if out is None:
        raise UidError("--out is required: the sweep folder (e.g. --out sweeps/table2)")
    from uidil.experiments.sweep import LocalBackend, RayBackend, run_sweep
    from uidil.runs import open_runs

    reuse = [open_runs(f) for f in reuse or []]  # a report's runs/ kept as runs.tar.xz reads as the folder
    for folder in reuse:
        if not folder.is_dir():
            raise UidError(f"--reuse {folder}: no such folder (give an earlier sweep folder or a report's runs/)")

    be = LocalBackend(workers or 1) if backend == "local" else RayBackend(address, cpus_per_run, workers)
    console.print(f"{len(s.runs)} runs of {spec} -> {out} ({backend}, {be.workers} at a time)", soft_wrap=True)

    from uidil.experiments.heartbeat import SweepHeartbeat
    from uidil.experiments.sweep import budget, run_state

    to_train = {r.name: budget(r.config) for r in s.runs if run_state(out, r.name, r.config).state != "done"}
    heartbeat = SweepHeartbeat(
        out, to_train, lambda line: console.print(line, highlight=False, markup=False, soft_wrap=True)
    )

    def event(kind: str, state) -> None:
        heartbeat.event(kind, state)
        extra = f": {state.error}" if kind in ("retry", "failed", "interrupted", "not reused") and state.error else ""
        extra = f" ({state.error})" if kind == "reused" else extra
        ret = f", final return {state.final_return:.1f}" if kind == "done" and state.final_return is not None else ""
        console.print(f"[{kind}] {state.name}{ret}{extra}", highlight=False, markup=False, soft_wrap=True)

    stop_on_signals()
    try:
        with heartbeat:
            states = run_sweep(
                s,
                out,
                be,
                retries=retries,
                on_event=event,
                retry_failed=retry_failed,
                reuse=reuse,
                say=lambda line: console.print(line, highlight=False, markup=False, soft_wrap=True),
            )
    except KeyboardInterrupt:
        console.print(
            f"interrupted; finished runs are kept and the others resume with: uid sweep {spec} --out {out}",
            soft_wrap=True,
        )
        raise typer.Exit(130) from None
    counts = {k: sum(st.state == k for st in states) for k in ("done", "failed", "running", "pending", "interrupted")}
    console.print(", ".join(f"{v} {k}" for k, v in counts.items() if v) + f" -> uid sweep status {out}", soft_wrap=True)
    if counts["failed"]:
        console.print(
            f"{counts['failed']} failed (their errors: uid sweep status {out}); once the cause is fixed, "
            f"run them again with: uid sweep {spec} --out {out} --retry-failed",
            soft_wrap=True,
        )
        raise typer.Exit(1)
    left = len(states) - counts["done"]
    if left:  # a run another process still holds, or one that stopped without finishing: not a finished sweep
        console.print(
            f"{left} not finished by this sweep (uid sweep status {out}); run the same command again to resume them",
            soft_wrap=True,
        )
        raise typer.Exit(1)


def _budget(s, seeds: str | None, steps: int | None):
    """The spec with only the ``seeds`` given (a subset of its own) and online runs at ``steps``."""
    import dataclasses

    from uidil.algorithms.methods import get_method

    runs = s.runs
    if seeds is not None:
        try:
            wanted = {int(x) for x in seeds.replace(" ", "").split(",") if x}
        except ValueError:
            raise UidError(f"--seeds expects seeds such as 0,1,2, got {seeds!r}") from None
        have = {r.config.seed for r in runs}
        if not wanted or not wanted <= have:
            raise UidError(
                f"--seeds {seeds}: the spec's seeds are {', '.join(map(str, sorted(have)))}; give some of them"
            )
        runs = [r for r in runs if r.config.seed in wanted]
    if steps is not None:
        if steps <= 0:
            raise UidError(f"--steps must be positive, got {steps}")
        runs = [
            r
            if get_method(r.config.method).budget != "steps"
            else dataclasses.replace(r, config=dataclasses.replace(r.config, steps=steps))
            for r in runs
        ]
    return dataclasses.replace(s, runs=runs)


def stop_on_signals() -> None:
    """SIGINT and SIGTERM stop the sweep the way Ctrl-C does (its runs checkpoint, the command that
    resumes is printed), also when SIGINT was ignored (a job started in the background with ``&``,
    whose runs still stop on it) and for SIGTERM (a scheduler's stop), which would otherwise kill the
    driver at once and leave its runs to die by the parent-death signal without a checkpoint."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return

    def stop(signum, frame):  # noqa: ARG001
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)


def show_plan(spec, out: Path | None) -> None:
    from uidil.algorithms.methods import get_method
    from uidil.experiments.cost import PROBE_SECONDS, measured_throughput, probe_eval_speed, run_seconds, throughput
    from uidil.experiments.sweep import run_state

    measured = measured_throughput(out) if out is not None and out.exists() else None
    speed: dict[str, float] = {}
    notes = []
    for task in spec.tasks:  # a short probe of this machine now: the VM's speed varies up to 4x by day
        if measured and task in measured:
            continue  # finished runs of this folder measured it already
        try:
            now = probe_eval_speed(task)
        except Exception:  # noqa: BLE001 - a task that cannot be stepped here: the reference as it is
            continue
        then = throughput(task)[1]
        known = throughput(task)[2] != "a guess: no measurement for this task"
        speed[task] = now / then if known else 1.0
        notes.append(
            f"{task}: a {PROBE_SECONDS:g}-second probe steps {now:,.0f} evaluation steps/s now"
            + (
                f", {speed[task]:.2f} x the reference's {then:,.0f}: projections scaled by it"
                if known
                else " (no reference for this task: not scaled)"
            )
        )
    table = Table(
        "run", "method", "task", "demos", "seed", "steps", "state", "hours", title=f"{spec.path}: {len(spec.runs)} runs"
    )
    total = 0.0
    for r in spec.runs:
        c = r.config
        secs = run_seconds(c, measured, speed.get(c.task, 1.0))
        state = run_state(out, r.name, c).state if out is not None and (out / "sweep.json").exists() else "-"
        if state != "done":
            total += secs
        budget = f"{c.steps:,}" if get_method(c.method).budget == "steps" else f"{c.bc_steps:,} grad"
        table.add_row(r.name, c.method, c.task, r.demo_set, str(c.seed), budget, state, f"{secs / 3600:.2f}")
    console.print(table)
    for task in spec.tasks:
        tr, ev, src = throughput(task, measured)
        console.print(f"{task}: {tr:,.0f} training steps/s, {ev:,.0f} evaluation steps/s ({src})")
    for note in notes:
        console.print(note)
    console.print(f"{len(spec.runs)} runs, projected {total / 3600:.1f} hours on this machine, one run at a time")


def show_status(folder: Path, retries: int) -> None:
    from uidil.experiments.sweep import STATES, sweep_status

    states = sweep_status(folder, retries)
    table = Table("run", "state", "step", "of", "final return", "error", title=str(folder))
    for st in sorted(states, key=lambda s: (STATES.index(s.state), s.name)):
        table.add_row(
            st.name,
            st.state,
            f"{st.step:,}",
            f"{st.steps:,}",
            "" if st.final_return is None else f"{st.final_return:.1f}",
            st.error[:80],
        )
    console.print(table)
    console.print(", ".join(f"{sum(s.state == k for s in states)} {k}" for k in STATES))
