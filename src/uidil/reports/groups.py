"""Run folders -> groups of seeds of one experiment.

A *run folder* is a folder holding ``config.json`` (``uid train`` writes it first); it is
*finished* once it holds ``summary.json``. Runs are grouped by every setting except the seed, so
that a group never mixes runs that differ in anything but the seed:

- the settings are ``summary["settings"]`` (exactly the fields the run's method reads) when
  present; otherwise the fields of ``config.json`` that the method reads (``uidil.algorithms.reads.settings_read``
  applied to the stored configuration) and, when that is not possible, all of ``config.json``;
- minus :data:`NOT_RESULT_FIELDS` (where the run was written, how many cores it used, ...) and the
  seed; ``method``, ``task`` and the demonstration set's name (``demos_name``, or the demonstration
  file's stem when unset) are always part of the key;
- runs whose summaries record the same training set (``demo_sources``) under different demonstration
  file paths count as one set (:func:`unify_demo_paths`).

Two finished runs of one group with the same seed are a duplicate: the first (in path order) is
kept, the other is reported in :attr:`Grouping.warnings` naming both folders (``strict=True``
raises instead).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, cast

import numpy as np

from uidil.errors import UidError

try:
    from uidil.config import NOT_RESULT_FIELDS
except ImportError:  # older uidil.config: the same names
    NOT_RESULT_FIELDS = frozenset({"out", "seed", "torch_threads", "checkpoint_every", "preset"})

RETURN_KEY = "eval/return_mean"
P_DEMO = "disc/p_demo/"
#: Evaluations behind the paper's reported number.
PAPER_WINDOW = 100
#: Fields that name the cell (columns of Table 2), not a variant within it.
CELL_FIELDS = ("task", "demos_name")
#: Fields that describe the demonstration set (differ between Figure 1's points of one line).
DEMO_FIELDS = frozenset({"demos", "demos_name", "per_source", "mixing"})


def canonical(value: Any) -> Any:
    """A JSON-stable form of a setting: tuples as lists, integral floats as ints, dicts sorted."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, float):
        if math.isfinite(value) and value.is_integer():
            return int(value)
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, dict):
        return {str(k): canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    return str(value)


def format_value(name: str, value: Any) -> str:
    """A short form of a setting for labels: file names instead of paths, lists comma-joined."""
    if name == "demos" and isinstance(value, str):
        return Path(value).name
    if isinstance(value, list):
        return ",".join(format_value("", v) for v in value)
    if isinstance(value, dict):
        return "{" + ",".join(f"{k}={format_value(k, v)}" for k, v in value.items()) + "}"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _demo_sources_from_file(path: str, mixing: str, per_source: int | None) -> tuple[dict[str, Any], ...] | None:
    """The training set's sources rebuilt from the demonstration file, as a summary records them
    (:func:`uidil.algorithms.run.file_demo_sources`): for runs whose summary has no ``demo_sources``,
    or none of the file's returns. None when the file is missing or unreadable."""
    from uidil.algorithms.run import file_demo_sources

    try:
        return file_demo_sources(path, mixing, per_source)
    except Exception:  # noqa: BLE001 - a missing or unreadable file only costs the analyses
        return None


def source_return(source: dict[str, Any]) -> float | None:
    """A source's return for naming the best demonstrator: its mean over the whole file's episodes
    (``file_mean_return``), None where the run did not record it and its file is gone. The training
    set's own mean (``mean_return``) is not used: a training set may hold a source's episodes cut
    (the authors' first 1,000 transitions of a re-paired file are a 999-step episode and a 1-step
    one, whose mean, 2,125 on HalfCheetah D2, is half the file's 4,129), so it can name the wrong
    source as the best."""
    v = source.get("file_mean_return")
    return None if v is None else float(v)


@dataclass
class Run:
    """One run folder, read lazily."""

    path: Path
    config: dict[str, Any]
    summary: dict[str, Any] | None = None
    error: str = ""
    #: whether :attr:`error` is a corrupt file (a warning names it) rather than a run that ended without a result
    corrupt: bool = False
    #: where :attr:`settings` came from: "summary", "config-read" (the fields the method reads) or "config"
    settings_source: str = ""

    @property
    def finished(self) -> bool:
        return self.summary is not None and not self.error

    @property
    def method(self) -> str:
        return str((self.summary or {}).get("method") or self.config.get("method", "?"))

    @property
    def task(self) -> str:
        return str((self.summary or {}).get("task") or self.config.get("task", "?"))

    @property
    def seed(self) -> Any:
        s = (self.summary or {}).get("seed", self.config.get("seed"))
        return canonical(s)

    @property
    def demos_name(self) -> str:
        """The demonstration set's short name (``demos_name``), else the demonstration file's stem."""
        for d in ((self.summary or {}).get("settings") or {}, self.summary or {}, self.config):
            if d.get("demos_name"):
                return str(d["demos_name"])
        demos = self.config.get("demos") or (self.summary or {}).get("demos") or ""
        stem = Path(str(demos)).stem if demos else ""
        return stem or "-"

    @cached_property
    def settings(self) -> dict[str, Any]:
        """The settings that define this run's group (see the module docstring), canonicalised."""
        raw = (self.summary or {}).get("settings")
        self.settings_source = "summary"
        if not isinstance(raw, dict):
            raw = _settings_from_config(self.config)
            self.settings_source = "config-read" if raw is not None else "config"
            if raw is None:
                raw = dict(self.config)
        raw = {**_defaults_of_later_settings(self.method, raw), **raw}
        key = {k: canonical(v) for k, v in raw.items() if k not in NOT_RESULT_FIELDS and k != "seed"}
        key.update(method=self.method, task=self.task, demos_name=self.demos_name)
        return dict(sorted(key.items()))

    @cached_property
    def key(self) -> str:
        return json.dumps(self.settings, sort_keys=True)

    def setting(self, name: str) -> Any:
        """A setting's value for tables: the group key's, else what the summary recorded (None where
        the method does not read it)."""
        if name in self.settings:
            return self.settings[name]
        if self.summary and name in self.summary and "settings" not in self.summary:
            return self.summary[name]
        return None

    @cached_property
    def metrics(self) -> list[dict[str, Any]]:
        from uidil.runs import RunDir

        return RunDir(self.path).read_metrics()

    @cached_property
    def evals(self) -> tuple[np.ndarray, np.ndarray]:
        """(steps, evaluation returns) of every evaluation row, in step order."""
        rows = [r for r in self.metrics if r.get(RETURN_KEY) is not None and r.get("step") is not None]
        rows.sort(key=lambda r: r["step"])
        return (np.array([float(r["step"]) for r in rows]), np.array([float(r[RETURN_KEY]) for r in rows]))

    @property
    def n_evals(self) -> int:
        return int(self.evals[1].size)

    @property
    def offline(self) -> bool:
        """Whether the run's method trains offline (its evaluations are of policies still training)."""
        from uidil.algorithms.methods import METHODS

        m = METHODS.get(self.method)
        return m is not None and m.offline

    @property
    def final_return(self) -> float | None:
        """The run's final number: the mean of its last ``final_window`` evaluations (online), or the
        final policy's evaluation, its last (offline: summaries written before 2026-12-18 averaged every
        evaluation of an offline run, the first of a policy barely trained, into final_return)."""
        if self.offline and self.n_evals:
            return float(self.evals[1][-1])
        v = (self.summary or {}).get("final_return")
        if v is None and self.n_evals:
            v = float(np.mean(self.evals[1][-10:]))
        return None if v is None else float(v)

    @property
    def return_last100(self) -> float | None:
        """Mean of the last 100 evaluations (the paper's number); None with fewer than 100."""
        r = self.evals[1]
        return float(r[-PAPER_WINDOW:].mean()) if r.size >= PAPER_WINDOW else None

    @property
    def best_return(self) -> float | None:
        r = self.evals[1]
        return float(r.max()) if r.size else None

    @cached_property
    def demo_sources(self) -> list[dict[str, Any]] | None:
        """The training set's demonstration sources (``summary["demo_sources"]``, else rebuilt from
        the demonstration file when it is still there), or None. A summary written before runs
        recorded ``file_mean_return`` gets it from the file when the file still makes the same
        training set."""
        from uidil.algorithms.run import same_training_set

        raw = (self.summary or {}).get("demo_sources")
        ds: list[Any] = raw if isinstance(raw, list) else []
        recorded = bool(ds)
        if recorded and all("file_mean_return" in d for d in ds):
            return ds
        demos = self.config.get("demos")  # the file is read only for what the summary lacks
        got = (
            _demo_sources_from_file(
                str(demos), str(self.config.get("mixing", "authors")), self.config.get("per_source")
            )
            if demos and Path(str(demos)).is_file()
            else None
        )
        if not recorded:
            return [dict(d) for d in got] if got else None
        ds = [dict(d) for d in ds]
        if got and same_training_set(ds, list(got)):
            for d, g in zip(ds, got):
                d.setdefault("file_mean_return", g.get("file_mean_return"))
        return ds

    @property
    def optimal_source(self) -> str | None:
        """The source with the highest mean return (over the whole file where known: :func:`source_return`)."""
        ds = [d for d in self.demo_sources or [] if source_return(d) is not None]
        # ds holds only sources with a return
        return max(ds, key=lambda d: cast(float, source_return(d)))["name"] if ds else None

    @property
    def best_demo_return(self) -> float | None:
        """The best source's mean return (:func:`source_return`)."""
        ds = [v for v in (source_return(d) for d in self.demo_sources or []) if v is not None]
        return float(max(ds)) if ds else None

    @property
    def optimal_share(self) -> float | None:
        """Transitions of the optimal source / all transitions of the training set."""
        ds = self.demo_sources or []
        opt = self.optimal_source
        total = sum(int(d.get("transitions") or 0) for d in ds)
        if opt is None or total <= 0:
            return None
        return sum(int(d.get("transitions") or 0) for d in ds if d["name"] == opt) / total

    def series(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        """(steps, values) of a metric over the rows that have it."""
        rows = sorted(
            (r for r in self.metrics if r.get(key) is not None and r.get("step") is not None), key=lambda r: r["step"]
        )
        return np.array([float(r["step"]) for r in rows]), np.array([float(r[key]) for r in rows])

    def p_demo_sources(self) -> list[str]:
        """Sources with a logged ``disc/p_demo/<source>`` (adversarial methods)."""
        names: dict[str, None] = {}
        for r in self.metrics:
            for k in r:
                if k.startswith(P_DEMO):
                    names[k[len(P_DEMO) :]] = None
        return list(names)


def seed_order(seed: Any) -> tuple:
    """Sort key: numeric seeds in numeric order, then any others by text."""
    if isinstance(seed, (int, float)) and not isinstance(seed, bool):
        return (0, seed, "")
    return (1, 0, str(seed))


def _defaults_of_later_settings(method: str, recorded: dict[str, Any]) -> dict[str, Any]:
    """Settings the method reads today that a run made before they existed does not record, with
    their defaults: a new setting defaults to the behaviour the code had before it (``device`` came
    after runs that all trained on the CPU), so such a run groups with a newer one that used it."""
    from dataclasses import MISSING

    from uidil.algorithms.reads import fields_read
    from uidil.config import FIELDS

    try:
        read = fields_read(method, str(recorded.get("learner") or "trpo"))
    except Exception:  # noqa: BLE001 - a method this version does not know: nothing to fill in
        return {}
    return {k: FIELDS[k].default for k in read - set(recorded) if FIELDS[k].default is not MISSING}


def _settings_from_config(config: dict[str, Any]) -> dict[str, Any] | None:
    """The fields of a stored configuration that its method reads (None when uidil cannot tell)."""
    try:
        from uidil.algorithms.reads import settings_read
        from uidil.config import TrainConfig

        return settings_read(TrainConfig.from_dict(config))
    except Exception:  # noqa: BLE001 - an old or foreign config: fall back to all of it
        return None


@dataclass
class Group:
    """Runs of one experiment (equal settings), one per seed."""

    settings: dict[str, Any]
    runs: list[Run] = field(default_factory=list)
    label: str = ""

    @property
    def method(self) -> str:
        return str(self.settings["method"])

    @property
    def task(self) -> str:
        return str(self.settings["task"])

    @property
    def demos_name(self) -> str:
        return str(self.settings["demos_name"])

    @property
    def cell(self) -> tuple[str, str]:
        """(task, demos_name): a column of Table 2."""
        return self.task, self.demos_name

    @property
    def seeds(self) -> list[Any]:
        return sorted({r.seed for r in self.runs}, key=seed_order)

    @property
    def n_seeds(self) -> int:
        return len(self.seeds)

    @property
    def has_last100(self) -> bool:
        """Every run has at least 100 evaluations (Table 2 then reports the paper's measure)."""
        return bool(self.runs) and all(r.return_last100 is not None for r in self.runs)

    def final_value(self, run: Run) -> float | None:
        """A run's final number: return_last100 where every run of the group has it, else final_return."""
        return run.return_last100 if self.has_last100 else run.final_return

    def final_values(self) -> list[float]:
        """Each run's final number (:meth:`final_value`), the runs without one left out."""
        return [v for v in map(self.final_value, self.runs) if v is not None]

    @property
    def measure(self) -> str:
        return "return_last100" if self.has_last100 else "final_return"


@dataclass
class Grouping:
    """Groups of finished runs, the runs left out, and why."""

    groups: list[Group]
    unfinished: list[Run]
    failed: list[Run]
    duplicates: list[tuple[Run, Run]]
    warnings: list[str]

    @property
    def runs(self) -> list[Run]:
        return [r for g in self.groups for r in g.runs]

    def cells(self) -> list[tuple[str, str]]:
        return sorted({g.cell for g in self.groups})


def find_run_dirs(roots: Sequence[Path | str] | Path | str) -> list[Path]:
    """Every folder holding ``config.json`` under the roots (a root may itself be a run folder),
    without repeats, sorted. Raises UidError for a root that does not exist."""
    if isinstance(roots, (str, Path)):
        roots = [roots]
    from uidil.runs import open_runs

    found: dict[Path, None] = {}
    for root in map(open_runs, roots):
        if not root.exists():
            raise UidError(f"{root} does not exist (pass folders that hold run folders)")
        if root.is_file():
            raise UidError(f"{root} is a file; pass folders that hold run folders")
        for cfg in sorted(root.rglob("config.json")):
            found.setdefault(cfg.parent.resolve(), None)
    return sorted(found)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def summary_problem(summary: Any) -> str | None:
    """What in a parsed ``summary.json`` the report cannot read (not an object, a final return or a
    demonstration source's numbers that are not numbers), or None."""
    from uidil.runs import json_kind

    if not isinstance(summary, dict):
        return f"it holds {json_kind(summary)}, not an object"
    if summary.get("final_return") is not None and not _is_number(summary["final_return"]):
        return f"final_return is {summary['final_return']!r}, not a number"
    sources = summary.get("demo_sources")
    if sources is None:
        return None
    if not isinstance(sources, list) or not all(isinstance(d, dict) for d in sources):
        return "demo_sources is not a list of objects"
    for d in sources:
        for k in ("transitions", "mean_return", "file_mean_return"):
            if d.get(k) is not None and not _is_number(d[k]):
                return f"demo_sources: {k} of {d.get('name')!r} is {d[k]!r}, not a number"
    return None


def _metrics_problem(run: Run) -> str | None:
    """What in a run's metrics the report cannot read (:meth:`uidil.runs.RunDir.read_metrics`'s refusals, a
    return or a discriminator verdict that is not a number), or None."""
    try:
        rows = run.metrics
    except UidError as exc:
        return str(exc)
    for n, row in enumerate(rows, 1):
        for k, v in row.items():
            if (k == RETURN_KEY or k.startswith(P_DEMO)) and v is not None and not _is_number(v):
                return f"metrics.jsonl row {n}'s {k} is {v!r}, not a number"
    return None


def load_run(path: Path) -> Run:
    """Read a run folder's config.json, summary.json and metrics: one that is unreadable or corrupt makes a
    failed run (:attr:`Run.corrupt`: a warning names the file and what is wrong), left out of the report."""
    from uidil.runs import json_kind, read_json_file

    path = Path(path)
    config, problem = read_json_file(path / "config.json")
    if problem is None and not isinstance(config, dict):
        problem = f"it holds {json_kind(config)}, not an object"
    if problem:
        return Run(path, {}, None, error=f"{path / 'config.json'} is corrupt: {problem}", corrupt=True)
    if "method" not in config or "task" not in config:
        return Run(
            path, {}, None, error="unreadable config.json: it has no method or task (not a 'uid train' run folder)"
        )
    summary = None
    if (path / "summary.json").exists():
        summary, problem = read_json_file(path / "summary.json")
        problem = problem or summary_problem(summary)
        if problem:
            return Run(path, config, None, error=f"{path / 'summary.json'} is corrupt: {problem}", corrupt=True)
    run = Run(path, config, summary)
    problem = _metrics_problem(run)
    if problem:
        run.summary, run.error, run.corrupt = None, problem, True
        return run
    if summary is not None and run.final_return is None:
        run.error = "finished without evaluations (no final return)"
    return run


def group_runs(runs: list[Run], strict: bool = False) -> Grouping:
    """Group finished runs by their settings (every setting but the seed) and label the groups."""
    by_key: dict[str, Group] = {}
    seen: dict[tuple[str, str], Run] = {}
    duplicates: list[tuple[Run, Run]] = []
    warnings: list[str] = []
    unfinished = [r for r in runs if not r.finished and not r.error]
    failed = [r for r in runs if r.error]
    for r in failed:
        if r.corrupt:
            warnings.append(f"{r.path} is left out: {r.error}")
    unify_demo_paths([r for r in runs if r.finished])
    for run in sorted((r for r in runs if r.finished), key=lambda r: str(r.path)):
        ident = (run.key, json.dumps(run.seed))
        if ident in seen:
            first = seen[ident]
            msg = (
                f"{run.path} and {first.path} are the same experiment with the same seed {run.seed}; "
                f"only {first.path} is counted"
            )
            if strict:
                raise UidError(msg)
            duplicates.append((first, run))
            warnings.append(msg)
            continue
        seen[ident] = run
        by_key.setdefault(run.key, Group(run.settings)).runs.append(run)
    groups = list(by_key.values())
    label_groups(groups)
    groups.sort(key=lambda g: (g.cell, method_order(g.method), g.label))
    for g in groups:
        g.runs.sort(key=lambda r: (seed_order(r.seed), str(r.path)))
    if len({r.settings_source for g in groups for r in g.runs}) > 1:
        warnings.append(
            "some runs record their settings in summary.json and others only in config.json; "
            "groups are formed from what each records, so equal experiments may be split"
        )
    return Grouping(groups, unfinished, failed, duplicates, warnings)


def unify_demo_paths(runs: list[Run]) -> None:
    """Give runs that trained on the same training set (the sources, transitions and returns their
    summaries record: :func:`uidil.algorithms.run.training_set_key`) from files at different paths
    (each sweep's copy of a set, a report's kept runs next to a sweep's) one path in their settings:
    the first in run-folder order. They then group, label and pair as one demonstration set; runs
    whose summaries record no sources keep their own path."""
    from uidil.algorithms.run import training_set_key

    first: dict[tuple[str, str], str] = {}
    for run in sorted(runs, key=lambda r: str(r.path)):
        ds = (run.summary or {}).get("demo_sources")
        path = run.settings.get("demos")
        if not isinstance(ds, list) or not ds or not isinstance(path, str):
            continue
        try:
            ident = (run.demos_name, json.dumps(training_set_key(ds), default=str))
        except (TypeError, ValueError, AttributeError):
            continue
        rep = first.setdefault(ident, path)
        if rep != path:
            run.settings["demos"] = rep
            run.__dict__.pop("key", None)  # the cached group key follows the settings


def collect(roots: list[Path] | list[str] | Path | str, strict: bool = False) -> Grouping:
    """Find, read and group every run folder under the roots."""
    return group_runs([load_run(p) for p in find_run_dirs(roots)], strict=strict)


#: Display order of methods in tables (the paper's order first).
METHOD_ORDER = (
    "wail",
    "uid-wail",
    "gail",
    "uid-gail",
    "uid-f",
    "2iwil",
    "ic-gail",
    "t-rex",
    "d-rex",
    "pu-gail",
    "wgail",
    "gail-filter",
    "gail-weight",
    "bcnd",
    "bc-filter",
    "bc-weight",
    "bc",
    "rl",
)


def method_order(method: str) -> int:
    return METHOD_ORDER.index(method) if method in METHOD_ORDER else len(METHOD_ORDER)


def varying_fields(items: list[dict[str, Any]], ignore: frozenset[str] | set[str] = frozenset()) -> list[str]:
    """Names whose value (or presence) differs between the dicts, sorted."""
    names = sorted({k for d in items for k in d} - set(ignore))
    return [k for k in names if len({json.dumps(d.get(k, "<absent>"), sort_keys=True) for d in items}) > 1]


def label_groups(groups: list[Group], ignore: frozenset[str] | set[str] = frozenset()) -> None:
    """Label each group: its method plus the settings that differ between groups of the same
    (task, demos_name, method) cell. The fields are pooled per method over cells, so one variant
    gets the same label (one Table 2 row) in every cell; the demonstration file's path, which
    differs from cell to cell anyway, is named only where it differs within the group's own cell."""
    cells: dict[tuple[str, str, str], list[Group]] = {}
    for g in groups:
        cells.setdefault((g.task, g.demos_name, g.method), []).append(g)
    skip = set(CELL_FIELDS) | {"method"} | set(ignore)
    per_method: dict[str, set[str]] = {}
    own: dict[tuple[str, str, str], set[str]] = {}
    for cell, gs in cells.items():
        own[cell] = set(varying_fields([g.settings for g in gs], ignore=skip))
        per_method.setdefault(cell[2], set()).update(own[cell] - {"demos"})
    for g in groups:
        names = sorted(per_method.get(g.method, set()) | (own[(g.task, g.demos_name, g.method)] & {"demos"}))
        paths = sorted({str(h.settings.get("demos")) for h in cells[(g.task, g.demos_name, g.method)]})
        parts = []
        for n in names:
            v = g.settings.get(n, "-")
            text = short_path(str(v), paths) if n == "demos" and isinstance(v, str) else format_value(n, v)
            parts.append(f"{n}={text}")
        g.label = g.method + (f" ({', '.join(parts)})" if parts else "")


def short_path(path: str, others: list[str]) -> str:
    """The shortest trailing part of ``path`` that tells it apart from the ``others``."""
    parts = Path(path).parts
    for k in range(1, len(parts) + 1):
        tail = Path(*parts[-k:])
        if all(o == path or Path(*Path(o).parts[-k:]) != tail for o in others):
            return str(tail)
    return path
