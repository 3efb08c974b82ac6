"""``uid quickstart``: several methods learning from one unlabeled imperfect D2 set, side by side.

BC, bc-select (the label-free method README's "Which method for my data?" recommends), GAIL and UID-GAIL
train on HalfCheetah-v5 from a D2 demonstration set (the one shipped with uidil by default), two at a time
(each its own process, the sweep machinery: an interrupted quickstart resumes where it stopped), then one
table gives each method's return, its share of the optimal demonstrator's and its wall time, under the
demonstrators' own returns; one plot gives every method's learning curve with the demonstrators' returns
as dashed lines.
"""

from __future__ import annotations

import json
import shutil
import threading
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from uidil.data.shipped import shipped_dataset
from uidil.errors import UidError

TASK = "HalfCheetah-v5"
SHIPPED = "halfcheetah-v5-d2.h5"
HINT = (
    "pass a uidil demonstration file or the folder of the UID authors' D2 HalfCheetah files, e.g. "
    "'uid quickstart ../shared/data/uid-official/TRAJ_h5_D2/HalfCheetah-v2' (four files, "
    "*_normal0.00.h5 ... *_normal0.60.h5)"
)
#: the methods a quickstart trains unless --methods says otherwise
METHODS = ("bc", "bc-select", "gail", "uid-gail")
#: environment steps of each online method (offline ones train their own gradient-step budget)
STEPS = 1_000_000
#: the tail evaluation schedule of each online run: every steps / SPARSE steps for the curve, then WINDOW
#: evaluations in the final WINDOW / DENSE of training, whose mean is the run's number; EPISODES per evaluation
SPARSE, DENSE, WINDOW, EPISODES = 20, 50, 10, 5


def resolve_demos(demos: Path | None, out: Path) -> tuple[Path, str]:
    """The demonstration file to train on and where it came from: ``demos`` (a uidil file, or a folder of
    the UID authors' .h5 files, imported into ``out``), else the set shipped with uidil."""
    from uidil.data import import_uid_h5, save

    shipped = shipped_dataset(SHIPPED)
    if demos is None and shipped is None:
        raise UidError(f"no demonstration set given and none shipped with this installation: {HINT}")
    source = Path(demos) if demos is not None else Path(shipped)  # type: ignore[arg-type]
    if not source.exists():
        raise UidError(f"{source} does not exist: {HINT}")
    if not source.is_dir():
        return source, str(source)
    files = sorted(source.glob("*.h5"))
    if not files:
        raise UidError(f"no .h5 files in {source}: {HINT}")
    out.mkdir(parents=True, exist_ok=True)
    demo_file = out / "demos-d2.h5"
    save(import_uid_h5([str(f) for f in files], task=TASK), demo_file, overwrite=True)
    return demo_file, str(source)


def quickstart_spec(
    demo_file: Path, out: Path, methods: tuple[str, ...], steps: int, seed: int, preset: str, torch_threads: int
):
    """The quickstart as a sweep spec: one cell (HalfCheetah-v5, the D2 file), one seed, ``methods``."""
    from uidil.algorithms.methods import get_method
    from uidil.experiments.spec import parse_spec

    for m in methods:
        get_method(m)  # a typo fails here, with the closest names
    if steps < 1:
        raise UidError(f"--steps must be >= 1, got {steps}")
    raw: dict[str, Any] = {
        "description": "uid quickstart",
        "tasks": [TASK],
        "demos": ["D2"],
        "seeds": [seed],
        "steps": steps,
        "settings": {"eval_schedule": "tail", "torch_threads": torch_threads},
        "demo_sets": {"D2": {"path": str(Path(demo_file).resolve())}},
        "arms": [{"methods": list(methods)}],
    }
    if preset == "paper":  # the fast preset sets its own evaluations
        raw["settings"].update(
            eval_every=max(1, steps // DENSE),
            eval_sparse_every=max(1, steps // SPARSE),
            eval_window=WINDOW,
            final_window=WINDOW,
            eval_episodes=EPISODES,
        )
    return parse_spec(raw, out / "quickstart.toml", preset)


def demonstrator_returns(summary: dict[str, Any]) -> list[tuple[str, float]]:
    """(source, mean return over its whole file) of each demonstrator of a run's summary, best first; the
    names without the prefix they all share (``HalfCheetah-v2_TRAJ-N1000_normal0.25`` -> ``normal0.25``)."""
    import os

    rows = [
        (d["name"], float(d.get("file_mean_return") or d["mean_return"]))
        for d in summary.get("demo_sources") or []
        if d.get("mean_return") is not None
    ]
    common = os.path.commonprefix([n for n, _ in rows]) if len(rows) > 1 else ""
    cut = common.rfind("_") + 1 if "_" in common else 0
    return sorted(((n[cut:] or n, r) for n, r in rows), key=lambda r: -r[1])


class _Progress:
    """The job's progress from its runs' heartbeats (``progress.json``). On a terminal: one bar for the whole job
    (the mean over runs of step / budget) and one per method (its steps and last evaluation). Anywhere else (a log
    file, ``nohup``): one plain line every ``$UIDIL_LOG_SECONDS`` (default 30) with each method's steps."""

    def __init__(
        self,
        root: Path,
        names: list[str],
        budgets: dict[str, int],
        console: Console,
        labels: dict[str, str] | None = None,
    ) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        from uidil.algorithms.progress import log_seconds

        self.root, self.names, self.budgets, self.console = root, names, budgets, console
        self.labels = labels or {n: n for n in names}
        self.tty = console.is_terminal
        self.every = log_seconds()
        self.bar = Progress(
            TextColumn("{task.description:<12}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[note]}"),
            TimeElapsedColumn(),
            console=console,
            transient=True,
        )
        self.task = self.bar.add_task("quickstart", total=1000, note="")
        self.tasks = {n: self.bar.add_task(self.labels[n], total=max(1, budgets[n]), note="") for n in names}
        self.done: set[str] = set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._started = time.monotonic()

    def beat(self, name: str) -> tuple[int, float | None]:
        """A run's step and last evaluation return, from its heartbeat (0 and None before its first)."""
        try:
            beat = json.loads((self.root / name / "progress.json").read_text())
            ret = beat.get("last_return")
            return int(beat["step"]), None if ret is None else float(ret)
        except (OSError, ValueError, KeyError, TypeError):
            return 0, None

    def fraction(self) -> float:
        parts = []
        for n in self.names:
            if n in self.done:
                parts.append(1.0)
                continue
            step, _ = self.beat(n)
            parts.append(min(1.0, step / max(1, self.budgets[n])))
        return sum(parts) / max(1, len(parts))

    def line(self) -> str:
        """The plain progress line: the job's share, then each method's steps."""
        parts = []
        for n in self.names:
            step, ret = self.beat(n)
            if n in self.done:
                parts.append(f"{self.labels[n]} done")
            elif step == 0:
                parts.append(f"{self.labels[n]} waiting")
            else:
                last = "" if ret is None else f", last evaluation {ret:.1f}"
                parts.append(f"{self.labels[n]} {step:,}/{self.budgets[n]:,}{last}")
        minutes = (time.monotonic() - self._started) / 60
        return f"quickstart {100 * self.fraction():.0f}% ({minutes:.1f} min): " + "; ".join(parts)

    def refresh(self) -> None:
        self.bar.update(self.task, completed=round(1000 * self.fraction()))
        for n, task in self.tasks.items():
            step, ret = self.beat(n)
            if n in self.done:
                step = self.budgets[n]
            self.bar.update(task, completed=min(step, self.budgets[n]), note="" if ret is None else f"{ret:.1f}")

    def _loop(self) -> None:
        last_line = time.monotonic()
        while not self._stop.wait(1.0):
            if self.tty:
                self.refresh()
            elif time.monotonic() - last_line >= self.every:
                last_line = time.monotonic()
                self.console.print(self.line(), highlight=False, soft_wrap=True)

    def __enter__(self) -> _Progress:
        self._started = time.monotonic()
        if self.tty:
            self.bar.start()
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        if self.tty:
            self.bar.stop()


def _remove_runs(out: Path, names: list[str]) -> None:
    """Remove the run folders ``names`` of the quickstart folder ``out`` that exist (``--overwrite``)."""
    for name in names:
        if (out / name).exists():
            shutil.rmtree(out / name)


def _demonstrators_table(demonstrators: list[tuple[str, float]]) -> Table:
    """The demonstrators' returns, best first (:func:`demonstrator_returns`)."""
    head = Table("demonstrator", "return", title=f"{TASK}: the demonstrators (their files' mean returns)")
    for name, ret in demonstrators:
        head.add_row(name, f"{ret:.1f}")
    return head


def _methods_table(seed: int, demonstrators: list[tuple[str, float]], rows: list[tuple[str, dict, float]]) -> Table:
    """Each method's return, its share of the optimal demonstrator's (the first of ``demonstrators``), its budget
    and wall time; ``rows``: (method, run summary, wall seconds) in the order of the runs."""
    optimal = demonstrators[0][1] if demonstrators else None
    table = Table(
        "method",
        "return",
        "% of optimal",
        "budget",
        "wall time",
        title=f"{TASK}, D2 demonstrations, seed {seed} (return: an online method's mean over its "
        f"last evaluations, an offline one's final policy)",
    )
    for method, s, seconds in rows:
        share = "-" if not optimal else f"{100 * s['final_return'] / optimal:.0f}%"
        unit = "gradient steps" if s.get("steps_per_second") is None else "steps"
        table.add_row(method, f"{s['final_return']:.1f}", share, f"{s['steps']:,} {unit}", f"{seconds / 60:.1f} min")
    return table


def run_quickstart(
    demos: Path | None,
    out: Path,
    steps: int = STEPS,
    seed: int = 0,
    preset: str = "paper",
    overwrite: bool = False,
    console: Console | None = None,
    methods: tuple[str, ...] = METHODS,
    workers: int = 2,
    torch_threads: int = 1,
    progress: bool = True,
) -> dict[str, dict]:
    """Train ``methods`` on the D2 set into ``out`` (``workers`` at a time), print the table, write the plot
    ``out/learning-curves.png``; returns each method's run summary."""
    from uidil.experiments.sweep import LocalBackend, budget, run_sweep
    from uidil.reports.plots import plot_learning_curves

    console = console or Console()
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UidError(f"--out {out} is a file, not a folder")
    from uidil.experiments.sweep import make_sweep_folder

    make_sweep_folder(out, "a quickstart")
    demo_file, origin = resolve_demos(demos, out)
    spec = quickstart_spec(demo_file, out, tuple(methods), steps, seed, preset, torch_threads)
    if overwrite:
        _remove_runs(out, [r.name for r in spec.runs])
    console.print(f"demonstrations: {origin}; {len(spec.runs)} methods, {workers} at a time -> {out}")
    names = [r.name for r in spec.runs]
    method_of = {r.name: r.config.method for r in spec.runs}
    started: dict[str, float] = {}
    wall: dict[str, float] = {}

    def event(kind: str, state) -> None:
        if state is None:
            return
        if kind == "start":
            started[state.name] = time.perf_counter()
        elif kind == "done":
            wall[state.name] = time.perf_counter() - started.get(state.name, time.perf_counter())
            if progress_bar is not None:
                progress_bar.done.add(state.name)
            ret = "" if state.final_return is None else f": return {state.final_return:.1f}"
            console.print(f"{method_of[state.name]} done{ret}")
        elif kind in ("failed", "retry"):
            console.print(f"{method_of[state.name]} {kind}: {state.error}")

    t0 = time.perf_counter()
    progress_bar: _Progress | None = None
    if progress:
        progress_bar = _Progress(out, names, {r.name: budget(r.config) for r in spec.runs}, console, method_of)
        with progress_bar:
            states = run_sweep(spec, out, LocalBackend(workers), on_event=event)
    else:
        states = run_sweep(spec, out, LocalBackend(workers), on_event=event)
    failed = [s for s in states if s.state != "done"]
    if failed:
        raise UidError(
            f"{', '.join(method_of[s.name] for s in failed)} did not finish ({failed[0].error or failed[0].state}"
            f"); its log: {out / failed[0].name / 'log.txt'}; run the same command again to resume"
        )
    summaries = {method_of[n]: json.loads((out / n / "summary.json").read_text()) for n in names}
    for n in names:  # a run finished by an earlier call: its own wall time
        wall.setdefault(n, float(summaries[method_of[n]].get("wall_seconds") or 0.0))
    demonstrators = demonstrator_returns(next(iter(summaries.values())))
    console.print(_demonstrators_table(demonstrators))
    console.print(
        _methods_table(seed, demonstrators, [(method_of[n], summaries[method_of[n]], wall[n]) for n in names])
    )
    plot = plot_learning_curves(
        [out / n for n in names],
        out / "learning-curves.png",
        title=f"{TASK}, D2 (seed {seed}); dashed grey: the demonstrators",
        references=demonstrators,
    )
    console.print(f"whole job {(time.perf_counter() - t0) / 60:.1f} min; learning curves: {plot}")
    return summaries
