"""``uid sweep``: run every run of a spec, each in its own folder, locally or on Ray, with resume.

The sweep folder holds ``sweep.json`` (the plan: every run's name and configuration), ``demos/``
(the demonstration files the spec names, imported or mixed once) and one run folder per run.
A run folder's state is read from its files, so any number of sweep processes, on one machine or
a cluster sharing the folder, agree on it:

- ``done``: ``summary.json`` for the planned budget;
- ``running``: ``sweep-lock.json`` of a live process (its ``progress.json`` says the step);
- ``failed``: ``sweep-status.json`` records as many failed attempts as the retry limit allows;
- ``interrupted``: a checkpoint but none of the above (it resumes from the checkpoint);
- ``pending``: nothing yet.

Every run executes in its own process (``python -m uidil.experiments.worker``), so a crash, an
out-of-memory kill or a ``kill -9`` costs only that attempt: the driver records it, retries up to
``retries`` times, and goes on with the others.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uidil.algorithms.methods import get_method
from uidil.algorithms.reads import fields_read
from uidil.config import NOT_RESULT_FIELDS, RESUMABLE_CHANGES, TrainConfig
from uidil.errors import UidError
from uidil.experiments.spec import Run, Spec, family, safe
from uidil.runs import (
    METRICS_KEPT,
    RUN_FILES,
    RUN_MARKER,
    SWEEP_MARKER,
    RunDir,
    atomic_write_text,
    file_sha256,
    refuse_foreign,
    write_marker,
)

PLAN = "sweep.json"
STATUS = "sweep-status.json"
LOCK = "sweep-lock.json"
LOG = "log.txt"
STATES = ("done", "running", "failed", "interrupted", "pending")


# ----------------------------------------------------------------------------- demonstration files
def demos_file(root: Path, set_name: str, task: str) -> Path:
    return Path(root) / "demos" / f"{safe(set_name)}-{task}.h5"


def _resolve(spec: Spec, pattern: str, task: str) -> Path:
    text = pattern.format(task=task, family=family(task))
    p = Path(text).expanduser()
    return p if p.is_absolute() else (spec.path.parent / p)


def prepare_demos(
    spec: Spec, root: Path, runs: list[Run], say: Callable[[str], None] | None = None
) -> dict[tuple[str, str], Path]:
    """Make (once) the demonstration file of every (set, task) the runs use; returns their paths.
    ``say`` gets one line per source of a ``realign`` set (what the replay check found)."""
    from uidil.data import import_uid_h5, load, save
    from uidil.data.mixing import ratio_mix

    made: dict[tuple[str, str], Path] = {}

    def make(name: str, task: str) -> Path:
        if (name, task) in made:
            return made[(name, task)]
        out = demos_file(root, name, task)
        ds = spec.demo_sets[name]
        recipe = demos_recipe(spec, name, task)
        check_recipe(out, recipe)
        if not out.exists():
            if ds.source is not None:
                base = load(make(ds.source, task))
                optimal = (ds.optimal or "").format(task=task, family=family(task))
                if ds.ratio is None:  # load_spec refuses a 'from' without 'ratio'; a DemoSet built by hand may lack it
                    raise UidError(f"demonstration set {name!r} is made from {ds.source!r} but gives no ratio")
                demos = ratio_mix(base, optimal, ds.ratio, **ds.options)
            else:
                files = source_files(spec, name, task)
                fmt = ds.format
                if fmt == "auto":
                    fmt = "uidil" if len(files) == 1 and _is_uidil(files[0]) else "uid-h5"
                demos = load(files[0]) if fmt == "uidil" else import_uid_h5([str(f) for f in files], task=task)
                if ds.realign:
                    from uidil.data.alignment import is_shifted, realign, verdict

                    demos, checked = realign(demos, task)
                    if say:
                        for row in checked:
                            say(
                                f"[realign] {name} / {task} / {row['source']}: {verdict(row)}"
                                + (f" (re-paired with a[t{row['best']:+d}])" if is_shifted(row) else "")
                            )
            save(demos, out, overwrite=True)
        if not out.with_suffix(".json").exists():
            atomic_write_text(out.with_suffix(".json"), json.dumps(recipe, indent=1, sort_keys=True) + "\n")
        made[(name, task)] = out
        return out

    for run in runs:
        if get_method(run.config.method).takes_demos:
            make(run.demo_set, run.config.task)
    return made


def demos_recipe(spec: Spec, name: str, task: str) -> dict[str, Any]:
    """What a sweep's demonstration file of set ``name`` for ``task`` is made from: the set's definition and, for a
    set read from files, each file's name, size and SHA-256 (a mixture: its source set's recipe). Kept beside the
    file (``demos/<set>-<task>.json``), so that a later sweep whose spec changed the set is refused."""
    ds = spec.demo_sets[name]
    out: dict[str, Any] = {"task": task, **{k: v for k, v in dataclasses.asdict(ds).items() if k != "name"}}
    if ds.source is not None:
        out["from_recipe"] = demos_recipe(spec, ds.source, task)
    else:
        out["files"] = [[f.name, f.stat().st_size, file_sha256(f)] for f in source_files(spec, name, task)]
    return json.loads(json.dumps(out))  # as the JSON file holds it (tuples as lists)


def check_recipe(file: Path, recipe: dict[str, Any]) -> None:
    """Refuse a sweep folder's demonstration file that was made from another definition or other source files
    than the spec now gives (runs that used it trained on the old set). A file of a sweep made before recipes were
    kept is taken as it is."""
    kept = file.with_suffix(".json")
    if not file.exists() or not kept.exists():
        return
    try:
        old = json.loads(kept.read_text())
    except (OSError, ValueError):
        raise UidError(f"{kept} is corrupt: delete it (and check {file.name} is what the spec names)") from None
    if old != recipe:
        diff = sorted(k for k in set(old) | set(recipe) if old.get(k) != recipe.get(k))
        raise UidError(
            f"the spec's demonstration set for {file.stem} changed since this sweep made {file} ({', '.join(diff)} "
            f"differ): runs in this folder trained on the old set. Use another --out for the changed spec, or move "
            f"{file.parent} and the runs that used it away"
        )


def source_files(spec: Spec, name: str, task: str) -> list[Path]:
    """The .h5 files a path-given demonstration set reads for ``task`` (refused when there are none)."""
    ds = spec.demo_sets[name]
    src = _resolve(spec, ds.path or "", task)
    files = sorted(src.glob("*.h5")) if src.is_dir() else sorted(src.parent.glob(src.name))
    if not files:
        raise UidError(
            f"[demo_sets.{name}] path {ds.path!r} gives no .h5 file for {task} (looked in {src}); "
            f"the UID authors' files are in their public repository (imitation_data/): see ../shared/data "
            f"or README 'Install'"
        )
    return files


def check_plan(spec: Spec, runs: list[Run], root: Path | None = None) -> None:
    """What the sweep would refuse, found before anything is written (``uid sweep --dry-run`` and the start of
    :func:`run_sweep`): every run's settings and task (:func:`uidil.algorithms.run.validate` without its
    demonstrations), every demonstration set's source files, opened and checked against each task, and, with
    the sweep folder ``root``, a run folder there that holds a run with other settings."""
    from uidil.algorithms.run import validate
    from uidil.data import load
    from uidil.envs.registry import check_fits, task_spec

    for r in runs:
        try:
            validate(r.config, demos=False)
        except UidError as exc:
            raise UidError(f"run {r.name}: {exc}") from None
        if root is not None:
            refuse_other_settings(root, r.name, r.config)
    seen: set[tuple[str, str]] = set()

    def check(name: str, task: str) -> None:
        if (name, task) in seen:
            return
        seen.add((name, task))
        ds = spec.demo_sets[name]
        if ds.source is not None:
            check(ds.source, task)
            return
        files = source_files(spec, name, task)
        spec_ = task_spec(task)
        for f in files:
            if _is_uidil(f):
                d = load(f)
                dims = (d.obs_dim, d.act_dim)
            else:
                dims = _uid_h5_dims(f)
            check_fits(spec_, *dims, what=f"[demo_sets.{name}] file {f}")

    for r in runs:
        if get_method(r.config.method).takes_demos:
            check(r.demo_set, r.config.task)


def _uid_h5_dims(path: Path) -> tuple[int, int]:
    """(obs_dim, act_dim) of a UID authors' .h5 file (read and checked as ``uid demos import`` reads it)."""
    from uidil.data.formats import _read_uid

    d = _read_uid(path)
    obs, act = np.asarray(d["expert_states"]), np.asarray(d["expert_actions"])
    if obs.ndim != 2 or act.ndim != 2 or obs.shape[0] != act.shape[0]:
        raise UidError(f"{path}: expert_states {obs.shape} and expert_actions {act.shape} must be [N, dim] of one N")
    return int(obs.shape[1]), int(act.shape[1])


def _is_uidil(path: Path) -> bool:
    import h5py

    from uidil.data import SCHEMA

    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("schema") == SCHEMA
    except OSError:
        return False


# ----------------------------------------------------------------------------- plan and state
@dataclass
class RunState:
    name: str
    state: str
    step: int
    steps: int
    attempts: int = 0
    error: str = ""
    final_return: float | None = None


def write_plan(root: Path, spec: Spec, configs: dict[str, TrainConfig]) -> None:
    """Record the plan; runs already planned in ``root`` with other settings are refused."""
    path = Path(root) / PLAN
    old = json.loads(path.read_text()).get("runs", {}) if path.exists() else {}
    for name, cfg in configs.items():
        if name in old:
            diff = config_differences(TrainConfig.from_dict(old[name]), cfg)
            if diff:
                raise UidError(
                    f"{root} already planned run {name} with other settings ({'; '.join(diff)}); use "
                    f"another --out for the changed spec, or move that run away"
                )
    runs = {**old, **{n: dataclasses.asdict(c) for n, c in configs.items()}}
    text = (
        json.dumps({"spec": str(spec.path), "description": spec.description, "runs": runs}, indent=1, default=list)
        + "\n"
    )
    if not path.exists() or path.read_text() != text:
        atomic_write_text(path, text)


def make_sweep_folder(root: Path, what: str) -> None:
    """Make (or take up again) the sweep folder ``root``: absent, empty or uidil's (refused otherwise, before
    anything is written), marked as uidil's."""
    refuse_foreign(root, SWEEP_MARKER, legacy_sweep, what)
    try:
        root.mkdir(parents=True, exist_ok=True)
        write_marker(root, SWEEP_MARKER)
    except OSError as exc:
        raise UidError(f"cannot make the sweep folder {root}: {exc.strerror or exc}; choose another --out") from None


def legacy_sweep(folder: Path) -> bool:
    """A sweep folder of a version before :data:`SWEEP_MARKER`: its sweep.json is a uidil plan."""
    try:
        plan = json.loads((Path(folder) / PLAN).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(plan, dict) and {"spec", "runs"} <= plan.keys() and isinstance(plan["runs"], dict)


def read_plan(root: Path) -> dict[str, TrainConfig]:
    path = Path(root) / PLAN
    if not path.exists():
        raise UidError(f"{root} is not a sweep folder (no {PLAN}); run 'uid sweep SPEC --out {root}' first")
    return {n: TrainConfig.from_dict(c) for n, c in json.loads(path.read_text())["runs"].items()}


def config_differences(stored: TrainConfig, planned: TrainConfig) -> list[str]:
    """The settings that differ between a stored run and the planned one, among the fields that either
    run's method reads (a field its method never reads, such as GAIL's ``correction``, cannot change
    its result, nor a default of such a field that changed between versions)."""
    a, b = dataclasses.asdict(stored), dataclasses.asdict(planned)
    skip = NOT_RESULT_FIELDS | RESUMABLE_CHANGES | {"demos"}
    read = fields_read(stored.method, stored.learner) | fields_read(planned.method, planned.learner) | {"method"}
    return [
        f"{k}: {a[k]!r} -> {b[k]!r}"
        for k in sorted(a)
        if k in read and k not in skip and a.get(k) != b.get(k) and not (k == "hidden" and tuple(a[k]) == tuple(b[k]))
    ]


def refuse_other_settings(root: Path, name: str, cfg: TrainConfig) -> None:
    """A run folder of the sweep that already holds a run of other settings (a fast-preset run under a
    full-budget plan, say) is refused, naming the settings: resuming it would mix the two."""
    stored = _read_json(Path(root) / name / "config.json")
    if stored is None:
        return
    diff = config_differences(TrainConfig.from_dict(stored), cfg)
    if diff:
        raise UidError(f"{Path(root) / name} holds a run with other settings ({'; '.join(diff)}); use another --out")


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _alive(lock: dict[str, Any]) -> bool:
    if lock.get("host") != socket.gethostname():
        return time.time() - float(lock.get("time", 0)) < 3600  # another node: trust a recent lock
    try:
        pid = int(lock["pid"])
        os.kill(pid, 0)
    except (OSError, ValueError, KeyError):
        return False
    try:  # a killed process not yet reaped is a zombie: not running
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def budget(cfg: TrainConfig) -> int:
    """The steps a finished run of ``cfg`` has (its method's budget: gradient steps for offline methods)."""
    return get_method(cfg.method).budget_of(cfg)


def run_state(
    root: Path, name: str, cfg: TrainConfig, retries: int = 2, status: dict[str, Any] | None = None
) -> RunState:
    """The state of one run, read from its folder (``status`` stands in for its status file where
    the sweep could not write one, e.g. on a full disk)."""
    d = Path(root) / name
    summary = _read_json(d / "summary.json")
    status = status or _read_json(d / STATUS) or {}
    progress = _read_json(d / "progress.json") or {}
    lock = _read_json(d / LOCK)
    attempts = int(status.get("attempts", 0))
    target = budget(cfg)
    if summary is not None and int(summary.get("steps") or 0) >= target:
        return RunState(name, "done", int(summary["steps"]), target, attempts, final_return=summary.get("final_return"))
    step = int(progress.get("step", 0))
    if lock is not None and _alive(lock):
        return RunState(name, "running", step, target, attempts)
    if status.get("state") == "failed" and attempts > retries:
        return RunState(name, "failed", step, target, attempts, status.get("error", ""))
    if (d / "checkpoints" / "latest.pt").exists():
        return RunState(name, "interrupted", step, target, attempts, status.get("error", ""))
    return RunState(name, "pending", 0, target, attempts, status.get("error", ""))


#: The small files of a finished run: what ``uid report --keep-runs`` keeps, and what a reused run copies.
REUSED = "reused.json"


def reuse_runs(root: Path, configs: dict[str, TrainConfig], sources: list[Path]) -> dict[str, tuple[bool, str]]:
    """Copy into ``root`` the finished runs that ``sources`` (earlier sweep folders, or a report's
    ``runs/`` kept with ``--keep-runs``) hold under the same name, for the planned budget, with no
    setting that the run's method reads changed. A run folder that ``root`` already has is never
    touched. Returns, for each planned run found in a source, whether it was taken and the source it
    came from or the reason it was not. A run is taken only when the training set its summary records (sources, their
    transitions and returns) is the planned file's; its ``config.json`` then names the planned file,
    and ``reused.json`` says where it came from and which file it named before."""

    found: dict[str, tuple[bool, str]] = {}
    deeper: dict[Path, list[tuple[tuple[str, ...], Path]]] = {}  # per source: its finished runs, the shallowest first
    for name, cfg in configs.items():
        if (root / name).exists():
            continue
        for src in sources:
            d = Path(src) / name
            if not (d / "summary.json").is_file():
                # a report of several sweep folders keeps each one's runs under its name (fair-play/Hopper-v5/...):
                # the same run one or more folders deeper, the shallowest first (its settings are checked below)
                runs = deeper.setdefault(Path(src), _finished_folders(Path(src)))
                tail = Path(name).parts
                d = next((r for parts, r in runs if parts[-len(tail) :] == tail), d)
            summary, stored, corrupt = _finished_run(d)
            if corrupt:
                found[name] = False, f"not taken from {src}: {corrupt}"
                continue
            if summary is None or stored is None:
                continue
            why = _not_reusable(summary, stored, cfg)
            if why:
                found[name] = False, f"not taken from {src}: {why}"
                continue
            _copy_reused(root, name, d, summary, stored, cfg)
            found[name] = True, f"from {src}"
            break
    return found


def _finished_folders(src: Path) -> list[tuple[tuple[str, ...], Path]]:
    """``src``'s run folders that hold a summary.json, with their path's parts relative to ``src``, the shallowest
    first."""
    if not src.is_dir():
        return []
    found = sorted(src.rglob("summary.json"), key=lambda f: (len(f.parts), str(f)))
    return [(f.parent.relative_to(src).parts, f.parent) for f in found]


def _not_reusable(summary: dict[str, Any], stored: dict[str, Any], cfg: TrainConfig) -> str:
    """Why the finished run of ``summary`` and ``stored`` (its config.json) cannot stand in for the planned run of
    ``cfg``; "" when it can."""
    from uidil.algorithms.run import file_demo_sources, same_training_set

    target = budget(cfg)
    if int(summary.get("steps") or 0) < target:
        return f"{summary.get('steps')} of {target} steps"
    try:
        diff = config_differences(TrainConfig.from_dict(stored), cfg)
    except (UidError, TypeError, ValueError) as exc:
        return f"unreadable config.json ({exc})"
    if diff:
        return f"other settings ({'; '.join(diff)})"
    if cfg.demos:
        planned = file_demo_sources(str(cfg.demos), cfg.mixing, cfg.per_source)
        recorded = summary.get("demo_sources")
        if not planned or not isinstance(recorded, list):
            return f"cannot tell that it trained on {cfg.demos}"
        if not same_training_set(list(planned), recorded):
            return f"its training set is not {cfg.demos}'s"
    return ""


def _copy_reused(
    root: Path, name: str, d: Path, summary: dict[str, Any], stored: dict[str, Any], cfg: TrainConfig
) -> None:
    """Copy the finished run folder ``d`` (its ``summary`` and ``stored`` config read) to ``root / name``, its
    records naming the planned demonstration file, with ``reused.json`` saying where it came from."""
    # built beside the sweep and renamed into place: a run folder is whole or absent
    tmp = root / f".reuse-{os.getpid()}-{safe(name)}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    here_demos = str(Path(cfg.demos).resolve()) if cfg.demos else stored.get("demos")
    for f in RUN_FILES:
        if (d / f).exists() and f not in ("config.json", "summary.json", REUSED, METRICS_KEPT):
            shutil.copyfile(d / f, tmp / f)
    if not (d / "metrics.jsonl").exists() and (d / METRICS_KEPT).exists():  # a kept run: plain again
        (tmp / "metrics.jsonl").write_text(RunDir(d).metrics_text())
    # the run's records name this sweep's demonstration file (the same training set, checked above)
    if summary.get("demos") is not None:
        summary["demos"] = here_demos
    if isinstance(summary.get("settings"), dict) and "demos" in summary["settings"]:
        summary["settings"]["demos"] = here_demos
    (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    before = _json_object(d / REUSED) or {}
    here = str(d.resolve())
    note = {
        "from": here,
        "first_from": before.get("first_from", before.get("from", here)),
        "demos_was": before.get("demos_was", stored.get("demos")),
    }
    (tmp / REUSED).write_text(json.dumps(note, indent=1) + "\n")
    (tmp / "config.json").write_text(json.dumps({**stored, "demos": here_demos}, indent=2) + "\n")
    write_marker(tmp, RUN_MARKER)
    (root / name).parent.mkdir(parents=True, exist_ok=True)
    os.rename(tmp, root / name)


def _finished_run(d: Path) -> tuple[dict[str, Any] | None, dict[str, Any] | None, str]:
    """A finished run folder's (summary, config, ""); (None, None, "") when ``d`` holds no finished run (no
    summary.json or config.json); (None, None, what is wrong) when either is corrupt, so it is not taken."""
    from uidil.reports.groups import summary_problem

    run = RunDir(d)
    if not run.summary_path.is_file() or not run.config_path.is_file():
        return None, None, ""
    try:
        summary, stored = run.read_summary(), run.read_config()
        run.read_metrics()  # refuses rows that are not metrics rows
    except UidError as exc:
        return None, None, str(exc)
    assert summary is not None
    steps = summary.get("steps")
    problem = summary_problem(summary)
    if problem is None and steps is not None and (isinstance(steps, bool) or not isinstance(steps, (int, float))):
        problem = f"steps is {steps!r}, not a number"
    if problem is None and isinstance(steps, float) and not np.isfinite(steps):
        problem = f"steps is {steps!r}, not a finite number"
    if problem:
        return None, None, f"{run.summary_path} is corrupt: {problem}"
    return summary, stored, ""


def _json_object(path: Path) -> dict[str, Any] | None:
    """A JSON file's object; None when the file is absent, unreadable, not JSON or not an object."""
    try:
        value = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def sweep_status(root: Path, retries: int = 2) -> list[RunState]:
    return [run_state(root, n, c, retries) for n, c in read_plan(root).items()]


def _relative(path: str, root: Path) -> str:
    if not path:
        return path
    try:
        return str(Path(path).resolve().relative_to(Path(root).resolve()))
    except ValueError:
        return str(Path(path).resolve())


# ----------------------------------------------------------------------------- one run (worker side)
def execute(root: Path, name: str) -> dict[str, Any]:
    """Train (or resume) run ``name`` of the sweep in ``root`` in this process; returns its summary."""
    from uidil.algorithms.run import train_run
    from uidil.runs import RunDir

    cfg = read_plan(root)[name]
    demos = cfg.demos
    if demos and not Path(demos).is_absolute():
        demos = str(Path(root) / demos)
    cfg = dataclasses.replace(cfg, out=str(Path(root) / name), demos=demos)
    run = RunDir(cfg.out)
    resume = run.checkpoint_path.exists() and run.config_path.exists()
    if run.config_path.exists():
        stored = TrainConfig.from_dict(run.read_config())
        diff = config_differences(stored, cfg)
        if diff:
            raise UidError(f"run folder {run.path} holds a run with other settings ({'; '.join(diff)})")
    return train_run(cfg, overwrite=not resume, resume=resume, progress=True)


# ----------------------------------------------------------------------------- the driver
class LocalBackend:
    """Runs as subprocesses of this process, ``workers`` at a time."""

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise UidError(f"--workers must be at least 1, got {workers}")
        self.workers = workers

    def submit(self, root: Path, name: str) -> Any:
        d = Path(root) / name
        d.mkdir(parents=True, exist_ok=True)
        write_marker(d, RUN_MARKER)  # the sweep made this run folder: its log below does not make it foreign
        log = open(d / LOG, "a")  # noqa: SIM115 - the worker writes it until it ends; closed below
        log.write(f"\n=== {time.strftime('%Y-%m-%d %H:%M:%S')} attempt on {socket.gethostname()}\n")
        log.flush()
        from uidil.fileio import die_with_parent

        # SIGTERM when the sweep dies: the run checkpoints and stops (a resumed sweep continues it), and a
        # kill -9 of the sweep leaves no orphan training on its own
        proc = subprocess.Popen(
            [sys.executable, "-m", "uidil.experiments.worker", str(root), name],
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            preexec_fn=lambda: die_with_parent(signal.SIGTERM),
        )
        log.close()
        return proc

    def poll(self, handle: Any) -> tuple[bool, str | None]:
        """(finished, error or None)."""
        rc = handle.poll()
        if rc is None:
            return False, None
        return True, None if rc == 0 else (f"exit code {rc}" if rc > 0 else f"killed by signal {-rc}")

    def stop(self, handle: Any) -> None:
        """Stop a run: a Ctrl-C on the terminal already reached it (one process group), and it stops at
        the end of its iteration with a checkpoint; otherwise SIGTERM asks the same; kill as a last resort."""
        for action, wait in ((None, 10), (handle.terminate, 60), (handle.kill, 10)):
            if handle.poll() is not None:
                return
            if action is not None:
                action()
            try:
                handle.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue

    def close(self) -> None:
        pass


def _last_lines(path: Path, n: int = 3) -> str:
    try:
        lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    # our own "error:" line says what to do; a library thread's traceback may be printed after it
    ours = [ln for ln in lines if ln.startswith("error:")]
    errors = ours or [ln for ln in lines if "Error" in ln]
    return (errors[-1] if errors else " | ".join(lines[-n:]))[:500]


#: a run's exit after SIGINT / SIGTERM with its checkpoint saved (128 + the signal)
INTERRUPTED_EXITS = ("exit code 130", "exit code 143")


class _RunStates:
    """The states of a sweep's runs, read from their folders. A status file that cannot be written (the disk is
    full) is kept in memory instead for the rest of the sweep, so the run is retried and recorded as failed like
    any other."""

    def __init__(self, root: Path, configs: dict[str, TrainConfig], retries: int) -> None:
        self.root = root
        self.configs = configs
        self.retries = retries
        self.memo: dict[str, dict[str, Any]] = {}  # status of runs whose status file could not be written

    def state(self, name: str) -> RunState:
        """Run ``name``'s state now."""
        return run_state(self.root, name, self.configs[name], self.retries, self.memo.get(name))

    def status(self, name: str) -> dict[str, Any]:
        """Run ``name``'s last recorded status ({} when none)."""
        return self.memo.get(name) or _read_json(self.root / name / STATUS) or {}

    def record(self, name: str, status: dict[str, Any]) -> None:
        """Write run ``name``'s status file, or keep ``status`` in memory where it cannot be written."""
        try:
            atomic_write_text(self.root / name / STATUS, json.dumps(status))
            self.memo.pop(name, None)
        except (OSError, UidError):
            self.memo[name] = status

    def forget_failed(self) -> None:
        """Remove the status file of every run recorded as failed: each gets a fresh round of attempts."""
        for n in self.configs:
            if self.state(n).state == "failed":
                (self.root / n / STATUS).unlink(missing_ok=True)


def _checked_configs(spec: Spec, root: Path, files: dict[tuple[str, str], Path]) -> dict[str, TrainConfig]:
    """Every run's configuration in the sweep folder ``root`` (``files``: the demonstration files made for it),
    each validated, and a run folder from an earlier sweep with other settings refused, before anything trains."""
    from uidil.algorithms.run import validate

    configs = {
        r.name: (
            r.with_root(root, str(files[(r.demo_set, r.config.task)]))
            if get_method(r.config.method).takes_demos
            else r.config
        )
        for r in spec.runs
    }
    configs = {n: dataclasses.replace(c, out=str(root / n)) for n, c in configs.items()}
    for name, cfg in configs.items():
        try:
            validate(cfg)
        except UidError as exc:
            raise UidError(f"run {name}: {exc}") from None
        refuse_other_settings(root, name, cfg)
    return configs


def _ended_status(error: str | None, attempts: int, log: Path) -> dict[str, Any]:
    """The status to record for a run whose attempt ``attempts`` ended without it done (``error``: the backend's,
    None for an exit 0): interrupted, or failed with the line of its ``log`` that says why."""
    msg = error or "finished without a summary"
    detail = _last_lines(log)
    if error in INTERRUPTED_EXITS:  # stopped by a signal sent to it alone, after a checkpoint
        return {
            "state": "interrupted",
            "attempts": attempts,
            "error": f"{msg} (stopped by a signal; resumes from its checkpoint)",
        }
    return {"state": "failed", "attempts": attempts, "error": f"{msg}: {detail}" if detail else msg}


def run_sweep(
    spec: Spec,
    root: Path,
    backend: Any,
    retries: int = 2,
    poll_seconds: float = 0.2,
    on_event: Callable[[str, RunState | None], None] | None = None,
    retry_failed: bool = False,
    reuse: list[Path] | None = None,
    say: Callable[[str], None] | None = None,
) -> list[RunState]:
    """Run every run of ``spec`` not yet done into ``root``; returns the final states.

    A run recorded as failed (its retries used up) is left alone unless ``retry_failed``, which gives
    it a fresh round of attempts (after the cause, a full disk say, has been fixed). When a run's
    status file cannot be written (the disk is full), its status is kept in memory for the rest of
    the sweep: the run is retried and recorded as failed like any other, and no other file is touched.
    ``reuse``: folders whose finished runs stand in for planned runs that ``root`` does not have yet
    (:func:`reuse_runs`; a sweep moved to a new machine resumes from a report's kept runs)."""
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise UidError(f"--out {root} is a file, not a folder: give a folder for the sweep (e.g. --out sweeps/NAME)")
    check_plan(spec, spec.runs)  # nothing is written for a plan the runs would refuse
    make_sweep_folder(root, "a sweep")
    files = prepare_demos(spec, root, spec.runs, say=say)
    configs = _checked_configs(spec, root, files)
    # the plan names paths relative to the sweep folder, so that the folder can be moved or mounted
    # elsewhere (a Ray node) and still resume
    write_plan(
        root, spec, {n: dataclasses.replace(c, out=n, demos=_relative(c.demos, root)) for n, c in configs.items()}
    )
    emit = on_event or (lambda *_: None)
    for name, (taken, how) in reuse_runs(root, configs, [Path(p) for p in reuse or []]).items():
        emit("reused" if taken else "not reused", RunState(name, "done" if taken else "pending", 0, 0, 0, how))
    runs = _RunStates(root, configs, retries)
    if retry_failed:
        runs.forget_failed()
    queue = [n for n in configs if runs.state(n).state in ("pending", "interrupted")]
    active: dict[str, Any] = {}  # run name -> backend handle
    try:
        while queue or active:
            while queue and len(active) < backend.workers:
                name = queue.pop(0)
                if runs.state(name).state in ("running", "done"):
                    continue  # another sweep process has it, or finished it since the queue was made
                active[name] = backend.submit(root, name)
                emit("start", runs.state(name))
            time.sleep(poll_seconds)
            for name in list(active):
                finished, error = backend.poll(active[name])
                if not finished:
                    continue
                del active[name]
                release_ended(root / name)
                state = runs.state(name)
                if error is None and state.state == "done":
                    runs.record(name, {"state": "done", "attempts": state.attempts})
                    emit("done", state)
                    continue
                attempts = int(runs.status(name).get("attempts", 0)) + 1
                runs.record(name, _ended_status(error, attempts, root / name / LOG))
                state = runs.state(name)
                if attempts <= retries:
                    queue.append(name)
                    emit("retry", state)
                else:
                    emit("interrupted" if error in INTERRUPTED_EXITS else "failed", state)
    except BaseException:
        for handle in active.values():
            backend.stop(handle)
        raise
    finally:
        backend.close()
    return [runs.state(n) for n in configs]


def lock(d: Path) -> None:
    """Mark run folder ``d`` as being trained by this process (the worker)."""
    d.mkdir(parents=True, exist_ok=True)
    write_marker(d, RUN_MARKER)
    atomic_write_text(d / LOCK, json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "time": time.time()}))


def unlock(d: Path) -> None:
    (d / LOCK).unlink(missing_ok=True)


def release_ended(d: Path) -> None:
    """Remove the lock of run folder ``d`` once the driver's own attempt on it has ended, unless a live
    process of this machine holds it. A worker killed with SIGKILL (by the out-of-memory killer, or by Ray
    with the children of a dead task) cannot remove its lock, and the driver trusts a lock of another node
    for an hour (it cannot see that node's processes): the retry was then skipped as "running", and the
    sweep ended with the run neither retried nor done."""
    held = _read_json(d / LOCK)
    if held is not None and not (held.get("host") == socket.gethostname() and _alive(held)):
        unlock(d)


class RayBackend:
    """One Ray task per run, each holding ``cpus_per_run`` CPUs of the cluster (a bundle the user
    sizes); the task starts the same worker process as the local backend, on whichever node Ray
    chooses, so the sweep folder must be on a file system every node sees. Without ``address``
    a local Ray instance is started (``num_cpus`` of this machine)."""

    def __init__(
        self,
        address: str | None = None,
        cpus_per_run: float = 2.0,
        workers: int | None = None,
        num_cpus: int | None = None,
    ) -> None:
        try:
            import ray
        except ImportError:
            raise UidError("the ray backend needs Ray: pip install 'uidil[ray]'") from None
        self.ray = ray
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address:
                ray.init(address=address, **kwargs)
            else:
                ray.init(num_cpus=num_cpus or os.cpu_count(), **kwargs)
        total = float(ray.cluster_resources().get("CPU", 1))
        if cpus_per_run > total:
            raise UidError(f"--cpus-per-run {cpus_per_run} is more than the cluster's {total:g} CPUs")
        self.workers = workers or max(1, int(total // cpus_per_run))
        self._task = ray.remote(num_cpus=cpus_per_run, max_retries=0)(_ray_run)
        self._started_here = not address

    def submit(self, root: Path, name: str) -> Any:
        return self._task.remote(str(Path(root).resolve()), name)

    def poll(self, handle: Any) -> tuple[bool, str | None]:
        ready, _ = self.ray.wait([handle], timeout=0)
        if not ready:
            return False, None
        try:
            rc = self.ray.get(handle)
        except Exception as exc:  # the task's node or process died
            return True, f"Ray task failed: {type(exc).__name__}: {str(exc).splitlines()[0][:200]}"
        return True, None if rc == 0 else (f"exit code {rc}" if rc > 0 else f"killed by signal {-rc}")

    def stop(self, handle: Any) -> None:
        self.ray.cancel(handle, force=True)

    def close(self) -> None:
        if self._started_here:
            self.ray.shutdown()


def _ray_run(root: str, name: str) -> int:  # pragma: no cover - runs inside a Ray worker
    backend = LocalBackend(1)
    proc = backend.submit(Path(root), name)
    return proc.wait()
