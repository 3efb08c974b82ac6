"""Sweep specs: a TOML file that names tasks, demonstration sets, methods, seeds, a budget and
overrides of any :class:`~uidil.config.TrainConfig` field (grids included), expanded into runs.

```toml
description = "Table 2"
tasks = ["HalfCheetah-v5", "Walker2d-v5"]
methods = ["gail", "uid-gail"]
demos = ["D2"]                      # names from [demo_sets]; default: every set
seeds = [0, 1, 2]
steps = 2_000_000

[settings]                          # every run; a field applies to the methods that read it
eval_schedule = "tail"

[grid]                              # one run per combination (each applies to the methods that read it)
grad_penalty = [0.0, 10.0]

[demo_sets.D2]                      # a uidil file, or a folder / glob of the UID authors' .h5 files
path = "../../shared/data/uid-official/TRAJ_h5_D2/{family}-v2"

[demo_sets.D2-realigned]            # the same files, each source replay-checked in the task and
path = "../../shared/data/uid-official/TRAJ_h5_D2/{family}-v2"   # re-paired where its actions are
realign = true                      # stored a row late (uid demos check / realign)

[demo_sets."1:3"]                   # a mixture made from another set (uid demos mix --ratio)
from = "D2"
optimal = "{family}-v2_TRAJ-N1000_normal0.00"
ratio = 3

[[arms]]                            # optional sub-grids; each may override methods, tasks, demos,
methods = ["uid-gail"]              # seeds, steps, settings and grid
grid = { alpha = [0.3, 0.5, 0.7] }
```

Runs evaluate on the ``tail`` schedule unless the spec sets ``eval_schedule``. Paths are relative to
the spec file's folder; ``{task}`` (``HalfCheetah-v5``) and ``{family}``
(``HalfCheetah``) are replaced per task. A key that is not known is an error naming the closest
valid keys; so is an override that no method of its arm reads.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uidil.algorithms.reads import fields_read, readers_of
from uidil.config import FIELDS, TrainConfig, apply_preset
from uidil.errors import UidError, unknown_name

TOP_KEYS = (
    "description",
    "tasks",
    "methods",
    "demos",
    "seeds",
    "steps",
    "settings",
    "grid",
    "demo_sets",
    "arms",
    "paper",
)
ARM_KEYS = ("name", "methods", "tasks", "demos", "seeds", "steps", "settings", "grid")
DEMO_KEYS = ("path", "format", "from", "optimal", "ratio", "per_optimal", "total", "non_optimal", "seed", "realign")
#: sweeps evaluate densely only in the final window that gives the reported number (a spec may say otherwise)
SWEEP_EVAL_SCHEDULE = "tail"
#: fields a spec sets through its own keys (axes), never through [settings]
AXES = {
    "method": "methods",
    "task": "tasks",
    "demos": "demos",
    "demos_name": "demos",
    "seed": "seeds",
    "steps": "steps",
    "out": "the sweep's --out",
}


@dataclass(frozen=True)
class DemoSet:
    """A named demonstration set of a spec: a file or the authors' files (``path``), or a mixture of
    another set (``from`` + ``optimal`` + ``ratio``)."""

    name: str
    path: str | None = None
    format: str = "auto"
    source: str | None = None
    optimal: str | None = None
    ratio: float | None = None
    options: dict[str, Any] = field(default_factory=dict)
    realign: bool = False


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its folder name (relative to the sweep folder) and configuration
    (``demos`` is filled in when the sweep prepares the demonstration files)."""

    name: str
    config: TrainConfig
    demo_set: str

    def with_root(self, root: Path, demos_file: str) -> TrainConfig:
        return dataclasses.replace(self.config, out=str(Path(root) / self.name), demos=demos_file)


@dataclass
class Spec:
    path: Path
    description: str
    demo_sets: dict[str, DemoSet]
    runs: list[Run]
    raw: dict[str, Any]

    @property
    def tasks(self) -> list[str]:
        return sorted({r.config.task for r in self.runs})


def family(task: str) -> str:
    """``HalfCheetah-v5`` -> ``HalfCheetah``."""
    return task.rsplit("-v", 1)[0] if "-v" in task else task


def _check_keys(table: dict[str, Any], valid: tuple[str, ...], where: str) -> None:
    for key in table:
        if key not in valid:
            raise unknown_name(f"key in {where}", key, valid)


def _list(value: Any, what: str, kind: type | tuple[type, ...]) -> list:
    items = value if isinstance(value, list) else [value]
    if not items:
        raise UidError(f"{what} is empty")
    for v in items:
        if not isinstance(v, kind) or isinstance(v, bool) and kind is int:
            raise UidError(f"{what} must hold {getattr(kind, '__name__', kind)} values, got {v!r}")
    return items


@functools.cache
def _field_type(name: str) -> type:
    """The value type of TrainConfig field ``name`` (``X`` of ``X | None``)."""
    import typing

    hint = typing.get_type_hints(TrainConfig)[name]
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    return args[0] if args else hint


def _coerce(name: str, value: Any, where: str) -> Any:
    """A spec value for TrainConfig field ``name``, checked against the field's type."""
    if name not in FIELDS:
        raise unknown_name(f"setting in {where}", name, FIELDS)
    if name in AXES:
        raise UidError(f"{name!r} in {where} is set by the spec's {AXES[name]!r} key, not as a setting")
    default = FIELDS[name].default
    if name == "hidden":
        if not (isinstance(value, list) and value and all(isinstance(v, int) and v > 0 for v in value)):
            raise UidError(
                f"hidden in {where} must be a list of positive layer sizes such as [100, 100], got {value!r}"
            )
        return tuple(value)
    if name == "env_kwargs":
        if not isinstance(value, dict):
            raise UidError(f"env_kwargs in {where} must be a table, e.g. {{ max_episode_steps = 500 }}")
        return dict(value)
    if default is None and value is None:  # an optional field: the method's default
        return None
    expected = _field_type(name)
    if expected is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, expected) or (expected is int and isinstance(value, bool)):
        raise UidError(f"{name} in {where} must be {expected.__name__}, got {value!r}")
    return value


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, tuple):
        return "x".join(str(x) for x in v)
    if isinstance(v, dict):
        return "-".join(f"{k}{_fmt(x)}" for k, x in sorted(v.items()))
    return str(v).lower() if isinstance(v, bool) or v is None else str(v)


def safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_.=" else "-" for c in name)


def _parse_demo_sets(raw: dict[str, Any]) -> dict[str, DemoSet]:
    sets = {}
    for name, d in raw.items():
        if not isinstance(d, dict):
            raise UidError(f"[demo_sets.{name}] must be a table with 'path' (or 'from', 'optimal' and 'ratio')")
        _check_keys(d, DEMO_KEYS, f"[demo_sets.{name}]")
        if ("path" in d) == ("from" in d):
            raise UidError(
                f"[demo_sets.{name}] needs exactly one of 'path' (a file or the authors' files) and 'from' "
                f"(another set to mix)"
            )
        if "from" in d and ("optimal" not in d or "ratio" not in d):
            raise UidError(
                f"[demo_sets.{name}] mixes set {d['from']!r}: give 'optimal' (the optimal source's name) "
                f"and 'ratio' (non-optimal transitions per optimal one, 3 for 1:3)"
            )
        fmt = d.get("format", "auto")
        if fmt not in ("auto", "uid-h5", "uidil"):
            raise unknown_name(f"format in [demo_sets.{name}]", fmt, ("auto", "uid-h5", "uidil"))
        opts = {k: d[k] for k in ("per_optimal", "total", "non_optimal", "seed") if k in d}
        realign = d.get("realign", False)
        if not isinstance(realign, bool):
            raise UidError(f"[demo_sets.{name}] realign must be true or false, got {realign!r}")
        if realign and "from" in d:
            raise UidError(
                f"[demo_sets.{name}] realign applies to a set read from files ('path'); a mixture "
                f"inherits it from the set it mixes (realign that one)"
            )
        sets[name] = DemoSet(
            name,
            path=d.get("path"),
            format=fmt,
            source=d.get("from"),
            optimal=d.get("optimal"),
            ratio=None if "ratio" not in d else float(d["ratio"]),
            options=opts,
            realign=realign,
        )
    folders: dict[str, str] = {}
    for name in sets:
        folder = safe(name)
        if folder in ("", ".", "..") or folder.startswith("."):
            raise UidError(
                f"demonstration set name {name!r} cannot name a folder (its runs go in TASK/{folder}/...): use "
                f"letters, digits and - _ . = (not starting with a dot)"
            )
        if folder in folders:
            raise UidError(
                f"demonstration sets {folders[folder]!r} and {name!r} would share the folder {folder!r} (names map "
                f"characters other than letters, digits and - _ . = to '-'): rename one of them"
            )
        folders[folder] = name
    for s in sets.values():
        if s.source is not None and s.source not in sets:
            raise unknown_name(f"demonstration set in [demo_sets.{s.name}] from", s.source, sets)
        seen, cur = {s.name}, s
        while cur.source is not None:
            cur = sets[cur.source]
            if cur.name in seen:
                raise UidError(f"[demo_sets.{s.name}] mixes from itself (through {cur.name!r})")
            seen.add(cur.name)
    return sets


def load_spec(path: str | Path, preset: str | None = None) -> Spec:
    """Read and check a spec file, and expand it into its runs (demonstration files not yet made)."""
    path = Path(path)
    if not path.is_file():
        raise UidError(f"spec file {path} does not exist")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UidError(f"{path} is not valid TOML: {exc}") from None
    return parse_spec(raw, path, preset)


def parse_spec(raw: dict[str, Any], path: Path, preset: str | None = None) -> Spec:
    _check_keys(raw, TOP_KEYS, f"spec {path.name}")
    demo_sets = _parse_demo_sets(raw.get("demo_sets", {}))
    arms = raw.get("arms", [{}])
    if not isinstance(arms, list) or not all(isinstance(a, dict) for a in arms):
        raise UidError("'arms' must be an array of tables: [[arms]]")
    runs: dict[str, Run] = {}
    configs: dict[str, str] = {}
    for k, arm in enumerate(arms):
        where = f"arm {arm.get('name', k + 1)}" if "arms" in raw else f"spec {path.name}"
        _check_keys(arm, ARM_KEYS, where)
        for run in _expand(raw, arm, where, demo_sets, preset):
            key = json.dumps(dataclasses.asdict(run.config), sort_keys=True, default=str)
            if key in configs:  # the same run asked for twice (e.g. a grid over a field the method ignores)
                continue
            if run.name in runs:  # same folder name, other settings: disambiguate with a hash
                run = dataclasses.replace(run, name=f"{run.name}-{hashlib.sha1(key.encode()).hexdigest()[:6]}")
            configs[key] = run.name
            runs[run.name] = run
    return Spec(
        path=path, description=str(raw.get("description", "")), demo_sets=demo_sets, runs=list(runs.values()), raw=raw
    )


def _expand(
    raw: dict[str, Any], arm: dict[str, Any], where: str, demo_sets: dict[str, DemoSet], preset: str | None
) -> list[Run]:
    """The runs of one arm: every (task, demonstration set, method, grid combination, seed), its keys checked
    before any run is made."""

    def pick(key: str, default: Any = None) -> Any:
        return arm.get(key, raw.get(key, default))

    methods, tasks = _arm_methods_tasks(pick("methods"), pick("tasks"), where)
    demos = _arm_demos(pick("demos", list(demo_sets)), methods, where, demo_sets)
    seeds = _list(pick("seeds", [0]), f"'seeds' of {where}", int)
    steps = pick("steps")
    if steps is not None and (not isinstance(steps, int) or isinstance(steps, bool) or steps <= 0):
        raise UidError(f"'steps' of {where} must be a positive integer, got {steps!r}")
    settings, grid = _arm_overrides(raw, arm, where, methods)
    own = set(arm.get("settings", {})) | set(grid)  # what distinguishes this arm's runs in their names
    keys = sorted(grid)
    return [
        _make_run(task, dset, method, seed, {**settings, **dict(zip(keys, combo))}, steps, own, preset)
        for task, dset, method, combo, seed in itertools.product(
            tasks, demos, methods, itertools.product(*(grid[k] for k in keys)), seeds
        )
    ]


def _arm_methods_tasks(methods_value: Any, tasks_value: Any, where: str) -> tuple[list[str], list[str]]:
    """An arm's methods and tasks, each name checked (an unknown one: the error naming the closest)."""
    from uidil.algorithms.methods import get_method
    from uidil.envs.registry import check_task_name

    methods = _list(methods_value, f"'methods' of {where}", str) if methods_value is not None else None
    tasks = _list(tasks_value, f"'tasks' of {where}", str) if tasks_value is not None else None
    if not methods or not tasks:
        raise UidError(f"{where} needs 'methods' and 'tasks'")
    for m in methods:
        get_method(m)
    for t in tasks:
        check_task_name(t)
    return methods, tasks


def _arm_demos(demos_value: Any, methods: list[str], where: str, demo_sets: dict[str, DemoSet]) -> list[str]:
    """An arm's demonstration set names (``demos_value``: its 'demos', by default every set); [""] for an arm of
    RL methods only in a spec without sets."""
    from uidil.algorithms.methods import get_method

    only_rl = not any(get_method(m).takes_demos for m in methods)
    if only_rl and not demo_sets:
        demos = [""]  # RL on the environment's reward (experts) takes no demonstrations
    else:
        demos = _list(demos_value, f"'demos' of {where}", str)
    if not demo_sets and not only_rl:
        raise UidError(f"{where} has methods that learn from demonstrations; add a [demo_sets.NAME] table with 'path'")
    for d in demos if demo_sets else []:
        if d not in demo_sets:
            raise unknown_name(f"demonstration set in 'demos' of {where}", d, demo_sets)
    return demos


def _arm_overrides(
    raw: dict[str, Any], arm: dict[str, Any], where: str, methods: list[str]
) -> tuple[dict[str, Any], dict[str, list[Any]]]:
    """An arm's [settings] and [grid] over the spec's, values coerced to their fields' types; a field that none of
    the arm's methods reads (with any learner the arm uses) is an error naming the methods that read it."""
    settings = {**raw.get("settings", {}), **arm.get("settings", {})}
    grid = {**raw.get("grid", {}), **arm.get("grid", {})}
    settings = {k: _coerce(k, v, f"[settings] of {where}") for k, v in settings.items()}
    grid = {
        k: [_coerce(k, v, f"[grid] of {where}") for v in _list(vals, f"grid key {k!r} of {where}", object)]
        for k, vals in grid.items()
    }
    learners = {settings.get("learner", "trpo")} | set(grid.get("learner", []))
    read_any = set().union(*(fields_read(m, lr) for m in methods for lr in learners))
    for name in list(settings) + list(grid):
        if name not in read_any:
            users = readers_of(name)
            raise UidError(
                f"{name!r} in {where} is read by none of its methods ({', '.join(methods)}); it is read by "
                f"{', '.join(users) if users else 'no method'}"
            )
    return settings, grid


def _make_run(
    task: str,
    dset: str,
    method: str,
    seed: int,
    values: dict[str, Any],
    steps: int | None,
    own: set[str],
    preset: str | None,
) -> Run:
    """One run of an arm: ``values`` (the arm's settings and one grid combination) kept where ``method`` reads
    them, its folder named by those of ``own`` (the keys the arm itself sets)."""
    from uidil.algorithms.methods import get_method, resolve_defaults

    learner = values.get("learner", "trpo")
    read = fields_read(method, learner)
    values = {k: v for k, v in values.items() if k in read}
    if "eval_schedule" in read and "eval_schedule" not in values:
        values["eval_schedule"] = SWEEP_EVAL_SCHEDULE  # the same reported number for less evaluation
    if steps is not None and "steps" in read:
        values["steps"] = steps
    m = get_method(method)
    cfg = TrainConfig(method=method, task=task, seed=seed, demos_name=dset if m.takes_demos else "", **values)
    if preset:  # the preset wins over the spec (``--preset fast`` runs any spec in seconds)
        cfg = apply_preset(cfg, preset, explicit=set())
    cfg = resolve_defaults(cfg)  # the plan records the values used, not "the default"
    suffix = "".join(f"-{k}={_fmt(v)}" for k, v in sorted(values.items()) if k in own)
    name = "/".join(p for p in (safe(task), safe(dset), f"{method}{suffix}", f"seed{seed}") if p)
    return Run(name=name, config=cfg, demo_set=dset)
