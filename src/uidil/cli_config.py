"""Command-line options generated from :class:`~uidil.config.TrainConfig`.

Each field becomes one option with the field's type, default and help (``hidden`` is written
``64,64``; ``env_kwargs`` is the repeatable ``--env-kwarg KEY=VALUE``), so a setting is declared
once and ``uid train``, a sweep spec and ``config.json`` all use the same names.
"""

from __future__ import annotations

import dataclasses
import inspect
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from uidil.algorithms.methods import METHODS, resolve_defaults
from uidil.algorithms.reads import check_reads, readers_by_field
from uidil.config import FIELDS, GROUPS, TrainConfig, apply_preset, check_ranges, resume_changes
from uidil.errors import UidError

#: the option name of a field whose name would read badly as a flag
OPTION_NAMES = {"env_kwargs": "env_kwarg"}
_HINTS = typing.get_type_hints(TrainConfig)


def option_name(field: str) -> str:
    return "--" + OPTION_NAMES.get(field, field).replace("_", "-")


#: shown as required in the help; checked by the command (--demos is not needed to --resume or for RL)
REQUIRED_NOTE = {"demos": " Required (but with --resume: the run's own).", "out": " Required."}


def generated_help(field: str, readers_of: dict[str, list[str]] | None = None) -> str:
    """The part of ``field``'s ``--help`` made from the method registry, so that no declared help names a method
    (it would drift from the rows): the methods there are for ``--method``; for a method's own setting (reader
    ``method``), the methods that read it (:func:`uidil.algorithms.reads.readers_of`); where a setting's default is
    the method's (``None``), each reader's (:func:`uidil.algorithms.methods.resolve_defaults`); for ``--bc-policy``,
    the methods whose row fixes the architecture (``Method.policy``). ``readers_of``: :func:`readers_by_field`,
    when the caller has it for every field."""
    if field == "method":
        return f" One of: {', '.join(METHODS)}."
    readers = (readers_of or readers_by_field())[field]
    text = f" Read by: {', '.join(readers)}." if FIELDS[field].metadata["reader"] == "method" else ""
    if FIELDS[field].default is None:  # the method's default
        by_value: dict[str, list[str]] = {}
        for m in readers:
            value = getattr(resolve_defaults(TrainConfig(method=m)), field)
            if value is not None:
                by_value.setdefault(f"{value:g}" if isinstance(value, float) else str(value), []).append(m)
        if len(by_value) == 1 and sum(map(len, by_value.values())) == len(readers):
            text += f" Default: {next(iter(by_value))}."
        elif by_value:
            text += " Default: " + "; ".join(f"{v} for {', '.join(ms)}" for v, ms in by_value.items()) + "."
    if field == "bc_policy":
        fixed = [f"{m.name} ({m.policy})" for m in METHODS.values() if m.policy is not None]
        text += f" Fixed by the method: {', '.join(fixed)}."
    return text


def setting_help(field: str, readers_of: dict[str, list[str]] | None = None) -> str:
    """``field``'s ``--help``: its declared help, then what the registry says of it (:func:`generated_help`)."""
    return FIELDS[field].metadata["help"] + generated_help(field, readers_of) + REQUIRED_NOTE.get(field, "")


def panel_of(field: str) -> str:
    """The ``--help`` panel of ``field``: the title of the group it declares (:data:`uidil.config.GROUPS`)."""
    return GROUPS[FIELDS[field].metadata["group"]]


def _param(field: dataclasses.Field, readers_of: dict[str, list[str]]) -> inspect.Parameter:
    hint = _HINTS[field.name]
    help_ = setting_help(field.name, readers_of)
    default: Any = field.default
    name = OPTION_NAMES.get(field.name, field.name)
    decls = [option_name(field.name)]
    extra: dict[str, Any] = {}
    if field.name == "hidden":
        hint, default = str, ",".join(str(h) for h in default)  # field.default, a tuple
    elif field.name == "alpha":  # a number, or 'auto'
        hint, default = str, str(field.default)
        extra["metavar"] = "FLOAT|auto"
    elif field.name == "env_kwargs":
        hint, default = Optional[list[str]], None  # noqa: UP045 - typer reads typing.Optional
        extra["metavar"] = "KEY=VALUE"
    elif hint is bool:  # an on/off pair: --obs-norm / --no-obs-norm
        decls = [f"{option_name(field.name)}/--no-{option_name(field.name)[2:]}"]
        extra["metavar"] = ""
    elif hint in (Optional[float], Optional[int], Optional[str]):  # noqa: UP045 - equal to X | None
        pass
    elif hint not in (str, int, float):  # pragma: no cover - a new field type needs a parser here
        raise TypeError(f"no command-line type for TrainConfig.{field.name}: {hint}")
    if field.metadata.get("choices"):  # a name from a declared list (checked by config.check_ranges)
        extra["metavar"] = "|".join(field.metadata["choices"])
    option = typer.Option(*decls, help=help_, rich_help_panel=panel_of(field.name), **extra)
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=Annotated[hint, option])


def parse_alpha(text: str) -> float | str:
    """``--alpha``: a number (checked against its range later) or ``auto``."""
    if str(text).strip().lower() == "auto":
        return "auto"
    try:
        return float(text)
    except ValueError:
        raise UidError(f"--alpha expects a number in [0, 1] or 'auto', got {text!r}") from None


def parse_hidden(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(x) for x in str(text).replace(" ", "").split(",") if x)
    except ValueError:
        raise UidError(f"--hidden expects layer sizes such as 100,100, got {text!r}") from None
    if not sizes or min(sizes) <= 0:
        raise UidError(f"--hidden expects positive layer sizes such as 100,100, got {text!r}")
    return sizes


def values_from_options(params: dict[str, Any]) -> dict[str, Any]:
    """TrainConfig field values from the generated options' values."""
    from uidil.envs.registry import parse_env_kwargs

    out = {}
    for name in FIELDS:
        opt = OPTION_NAMES.get(name, name)
        if opt not in params:
            continue
        v = params[opt]
        if name == "hidden":
            v = parse_hidden(v)
        elif name == "alpha":
            v = parse_alpha(v)
        elif name == "env_kwargs":
            v = parse_env_kwargs(v)
        out[name] = v
    return out


def explicit_options(ctx: typer.Context) -> set[str]:
    """Options the user gave on the command line (a preset does not override those)."""
    explicit = set()
    for k in ctx.params:
        src = ctx.get_parameter_source(k)
        if src is not None and getattr(src, "name", str(src)).upper() not in ("DEFAULT", "DEFAULT_MAP"):
            explicit.add(k)
    return explicit


def config_from_command_line(ctx: typer.Context, params: dict[str, Any], resume: bool) -> TrainConfig:
    """The run's configuration: read back from ``--out`` when resuming (only ``--steps`` and
    ``--torch-threads`` may change), else built from the options with the preset applied to every
    field not given explicitly. A field the method does not read is refused, naming the methods that do."""
    from uidil.runs import RunDir

    given = values_from_options(params)
    reverse = {v: k for k, v in OPTION_NAMES.items()}
    explicit = {reverse.get(k, k) for k in explicit_options(ctx)} & set(FIELDS)
    if resume:
        if not given.get("out"):
            raise UidError("--resume needs --out: the run folder to continue")
        run = RunDir(given["out"])
        stored = TrainConfig.from_dict(run.read_config())
        moved: dict[str, Any] = {}
        if "demos" in explicit and given.get("demos"):
            # the same file by another path (relative, or moved) is the same input: compared by content
            path = str(Path(given["demos"]).expanduser().resolve())
            if path == stored.demos or _same_content(run, stored.demos, path):
                explicit = explicit - {"demos"}
                moved = {"demos": path} if path != stored.demos else {}
        changed = resume_changes(stored, {k: given[k] for k in explicit})
        if changed:
            raise UidError(
                f"cannot resume {given['out']} with a changed setting: {'; '.join(changed)}. Only --steps, "
                f"--device and --torch-threads may change on --resume; start a new run with another --out"
            )
        updates = {k: given[k] for k in explicit & {"steps", "torch_threads", "device"}}
        return dataclasses.replace(stored, out=str(given["out"]), **updates, **moved)
    if given.get("demos"):  # stored absolute: the run folder can be resumed from any directory
        from uidil.data.shipped import resolve

        given["demos"] = str(resolve(Path(given["demos"]).expanduser()).resolve())  # a shipped set by its name
    if "task" not in explicit and given.get("demos"):
        from uidil.data.formats import read_task

        recorded = read_task(given["demos"])
        if recorded:  # the demonstration file says which task it was recorded on
            given["task"] = recorded
    if given.get("alpha") == "auto":  # --alpha auto: the estimator on, alpha its starting value
        explicit |= {"alpha_estimate"}
    cfg = apply_preset(TrainConfig.from_fields(given), given.get("preset", "paper"), explicit)
    check_reads(cfg, explicit)
    check_ranges(cfg)  # before anything computes with them (the batch rounding divides by --num-envs)
    return cfg


def _same_content(run: Any, stored: str, given: str) -> bool:
    """Whether the file at ``given`` has the content the run recorded (``inputs.json``), or, for a run
    without that record, the content of the file at the ``stored`` path."""
    import json

    from uidil.runs import file_sha256

    if not Path(given).is_file():
        return False
    try:
        want = json.loads(run.inputs_path.read_text()).get("demos_sha256")
    except (OSError, ValueError):
        want = file_sha256(stored) if Path(stored).is_file() else None
    return want is not None and file_sha256(given) == want


def with_config_options(
    extra: list[inspect.Parameter], skip: tuple[str, ...] = ()
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Give a command ``fn(ctx, **params)`` one option per TrainConfig field, then ``extra``."""

    def wrap(fn: Callable[..., Any]) -> Callable[..., Any]:
        params = [inspect.Parameter("ctx", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=typer.Context)]
        fields = [f for f in FIELDS.values() if f.metadata.get("cli", True) and f.name not in skip]
        order = list(GROUPS)  # the panels in the groups' order, each field where its group lists it
        readers = readers_by_field()
        params += [_param(f, readers) for f in sorted(fields, key=lambda f: order.index(f.metadata["group"]))]
        params += extra
        fn.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
        fn.__annotations__ = {p.name: p.annotation for p in params}
        return fn

    return wrap


def flag(name: str, help_: str, default: bool = False, panel: str = "Run") -> inspect.Parameter:
    return inspect.Parameter(
        name,
        inspect.Parameter.KEYWORD_ONLY,
        default=default,
        annotation=Annotated[bool, typer.Option(help=help_, rich_help_panel=panel, show_default=False)],
    )
