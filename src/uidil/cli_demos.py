"""``uid demos``: import demonstration files into uidil's format and inspect them."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar, cast

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from uidil.data.demos import Demonstrations
from uidil.data.formats import load, save
from uidil.data.robomimic import import_robomimic
from uidil.data.uid_h5 import import_uid_h5
from uidil.envs.registry import check_fits, parse_env_kwargs, task_spec
from uidil.errors import RunInterrupted, UidError, unknown_name
from uidil.fileio import disk_full, disk_full_message

app = typer.Typer(
    name="demos",
    help="Import demonstration files into uidil's format and show what they contain.",
    no_args_is_help=True,
)


def _each(read: Callable[..., Demonstrations]) -> Callable[..., Demonstrations]:
    """An importer of several inputs from one of a single input: their sets concatenated."""

    def many(paths: Any, task: str | None = None, env_kwargs: dict[str, Any] | None = None) -> Demonstrations:
        items = [paths] if isinstance(paths, (str, Path)) else list(paths)
        return Demonstrations.concatenate([read(str(p), task=task) for p in items])

    return many


def _import_npz(paths: Any, task: str | None = None, env_kwargs: dict[str, Any] | None = None) -> Demonstrations:
    from uidil.data.npz_io import import_npz

    return _each(import_npz)(paths, task, env_kwargs)


def _import_minari(paths: Any, task: str | None = None, env_kwargs: dict[str, Any] | None = None) -> Demonstrations:
    from uidil.data.minari_io import import_minari

    return _each(import_minari)(paths, task, env_kwargs)


def _import_lerobot(
    paths: Any, task: str | None = None, env_kwargs: dict[str, Any] | None = None, source_key: str | None = None
) -> Demonstrations:
    from uidil.data.lerobot_io import import_lerobot

    items = [paths] if isinstance(paths, (str, Path)) else list(paths)
    parts = [import_lerobot(p, task=task, source_key=source_key, env_kwargs=env_kwargs or None) for p in items]
    return parts[0] if len(parts) == 1 else Demonstrations.concatenate(parts)


#: Importers by --format name.
FORMATS: dict[str, Callable[..., Demonstrations]] = {
    "uid-h5": import_uid_h5,
    "robomimic": import_robomimic,
    "npz": _import_npz,
    "minari": _import_minari,
    "lerobot": _import_lerobot,
}
EXPORTS = ("npz", "minari", "lerobot")
#: options only some formats read
FORMAT_OPTIONS = {"--obs-keys": ("robomimic",), "--masks": ("robomimic",), "--source-key": ("lerobot",)}

F = TypeVar("F", bound=Callable[..., Any])


def friendly(fn: F) -> F:
    """Turn a UidError into ``error: ...`` on stderr and exit code 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except UidError as exc:
            typer.echo(f"error: {' '.join(str(exc).split())}", err=True)
            raise typer.Exit(2) from exc
        except RunInterrupted as exc:
            typer.echo(str(exc), err=True)
            raise typer.Exit(exc.exit_code) from exc
        except OSError as exc:
            if not disk_full(exc):
                raise
            typer.echo(f"error: {disk_full_message(exc)}", err=True)
            raise typer.Exit(2) from exc

    return wrapper  # type: ignore[return-value]


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"


def info_table(demos: Demonstrations, title: str | None = None) -> Table:
    """A rich table of the sources of ``demos`` with a total row."""
    table = Table(title=title)
    table.add_column("source", overflow="fold", min_width=min(40, max(len(s) for s in demos.source_names)))
    for name in ("transitions", "episodes", "mean return", "min return", "max return"):
        table.add_column(name, justify="right")
    for row in demos.source_table():
        table.add_row(
            row["name"], str(row["transitions"]), str(row["episodes"]),
            _fmt(row["mean_return"]), _fmt(row["min_return"]), _fmt(row["max_return"]),
        )  # fmt: skip
    returns = demos.episode_returns() if demos.rewards is not None else np.array([])
    stats = [float(f(returns)) if returns.size else None for f in (np.mean, np.min, np.max)]
    table.add_section()
    table.add_row("total", str(demos.n), str(len(demos.episode_bounds())), *map(_fmt, stats), style="bold")
    return table


def _num(x: Any, fmt: str = ".1f") -> str:
    return "-" if x is None else format(float(x), fmt)


def quality_table(demos: Demonstrations) -> Table | None:
    """The demonstrators' quality as collected (``metadata["quality"]``, written by ``uid demos
    collect``), like the paper's appendix Table 1; None when the file has no such report."""
    quality = demos.metadata.get("quality")
    if not isinstance(quality, dict) or not quality:
        return None
    collection = demos.metadata.get("collection") or {}
    kind = collection.get("kind")
    title = "demonstrators as collected" + (
        f" ({str(kind).upper()}"
        + (f", noise model {collection['noise_model']})" if collection.get("noise_model") else ")")
        if kind
        else ""
    )
    table = Table(title=title)
    table.add_column("source", overflow="fold")
    table.add_column("demonstrator", no_wrap=True)
    for name in ("xi", "ckpt step", "ckpt return", "episodes", "transitions", "mean return", "std return"):
        table.add_column(name, justify="right")
    for name, q in quality.items():
        if not isinstance(q, dict):
            continue
        table.add_row(
            str(name), str(q.get("demonstrator", "-")), _num(q.get("noise"), "g"),
            "-" if q.get("checkpoint_step") is None else str(q["checkpoint_step"]), _num(q.get("checkpoint_return")),
            str(q.get("episodes", "-")), str(q.get("transitions", "-")), _num(q.get("mean_return")),
            _num(q.get("std_return")),
        )  # fmt: skip
    return table


def _print_info(demos: Demonstrations, path: Path) -> None:
    console = Console(width=None if sys.stdout.isatty() else 120)  # logs and pipes: no folded names
    kwargs = demos.metadata.get("env_kwargs") or {}
    task = demos.task or "unknown"
    console.print(info_table(demos, title=f"{path}"))
    console.print(f"task: {task}" + (f" (env kwargs {kwargs})" if kwargs else ""), highlight=False)
    quality = quality_table(demos)
    if quality is not None:
        console.print(quality)


@app.command("import")
@friendly
def import_(
    paths: Annotated[
        list[Path],
        typer.Argument(
            help="Demonstration files (uid-h5: each becomes one source; minari: dataset ids or folders; "
            "lerobot: dataset folders)."
        ),
    ],
    task: Annotated[str, typer.Option("--task", help="Task the demonstrations are for, e.g. HalfCheetah-v5.")],
    out: Annotated[Path, typer.Option("--out", help="uidil demonstration file (.h5) to write.")],
    format: Annotated[
        str,
        typer.Option(
            "--format",
            help="Format of the input: uid-h5 (the UID authors' files), "
            "robomimic (robomimic / robosuite datasets), npz, minari (local Minari "
            "datasets) or lerobot (a LeRobot dataset folder, codebase v2.0, v2.1 or v3.0: "
            "observation.state and action; images and videos are not read); see docs/formats.md.",
        ),
    ] = "uid-h5",
    env_kwarg: Annotated[
        list[str] | None, typer.Option("--env-kwarg", help="Task keyword argument KEY=VALUE (repeatable).")
    ] = None,
    obs_keys: Annotated[
        list[str] | None,
        typer.Option(
            "--obs-keys",
            help="robomimic: observation keys to concatenate, in this order (comma-separated or "
            "repeated; default: every low-dimensional key, sorted by name).",
        ),
    ] = None,
    masks: Annotated[
        list[str] | None,
        typer.Option(
            "--masks",
            help="robomimic: masks (mask/<name>) that become the sources, comma-separated or repeated "
            "(default: worse, okay, better where the file has them, else one source per file).",
        ),
    ] = None,
    source_key: Annotated[
        str | None,
        typer.Option(
            "--source-key",
            help="lerobot: the episodes-metadata field (meta/episodes.jsonl, or meta/episodes/ in v3.0) or "
            "per-frame column (e.g. task_index, named by its task text) that names each episode's "
            "demonstrator (default: uidil_source, which uid demos export writes, where the episodes carry "
            "it; else one source named after the dataset folder).",
        ),
    ] = None,
    realign: Annotated[
        bool,
        typer.Option(
            "--realign",
            help="Re-pair the sources whose actions are stored a row late or early (found by replaying "
            "them in the task, MuJoCo locomotion tasks; `uid demos check`). Without it such a source "
            "is kept as stored, with a warning.",
        ),
    ] = False,
    skip_replay_check: Annotated[
        bool,
        typer.Option(
            "--skip-replay-check",
            help="Do not replay the sources in the task (a task whose simulator state cannot be "
            "set from an observation). Without it a source whose transitions the task does "
            "not reproduce is refused.",
        ),
    ] = False,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace --out if it exists.")] = False,
) -> None:
    """Import demonstration files into one uidil demonstration file: uid-h5 gives one source per
    file, robomimic one per mask (or per file). MuJoCo locomotion sets are replay-checked: a source the
    task does not reproduce (a file of another task with the same sizes) is refused."""
    if format not in FORMATS:
        raise unknown_name("format", format, FORMATS)
    extra: dict[str, Any] = {"obs_keys": _split(obs_keys), "masks": _split(masks), "source_key": source_key}
    for (option, formats), value in zip(FORMAT_OPTIONS.items(), extra.values()):
        if value and format not in formats:
            raise UidError(f"{option} is for --format {' or '.join(formats)}, not {format}")
    if out.is_dir():
        raise UidError(f"--out {out} is a folder; give the demonstration file to write (e.g. {out / 'demos.h5'})")
    if out.exists() and not overwrite:
        raise UidError(f"{out} already exists; pass --overwrite to replace it")
    kwargs = {k: v for k, v in extra.items() if v}
    env_kwargs = parse_env_kwargs(env_kwarg)
    demos = FORMATS[format](paths, task=task, env_kwargs=env_kwargs, **kwargs)
    if skip_replay_check and realign:
        raise UidError("--realign replays the sources: it cannot go with --skip-replay-check")
    if not skip_replay_check:
        demos = _replay_checked(demos, task, env_kwargs, realign)
    save(demos, out, overwrite=overwrite)
    typer.echo(
        f"wrote {out}: {demos.n} transitions, {len(demos.episode_bounds())} episodes, "
        f"{len(demos.source_names)} sources, task {task}"
    )
    importer = demos.metadata.get("importer")
    notes = importer.get("notes") if isinstance(importer, dict) else None
    for note in notes or []:  # what a LeRobot import did not read
        typer.echo(f"note: {note}")
    _print_info(demos, out)


def _replay_checked(
    demos: Demonstrations, task: str, env_kwargs: dict[str, Any] | None, realign: bool
) -> Demonstrations:
    """Replay-check a MuJoCo locomotion set at import: warn about (or, with ``realign``, re-pair) the
    sources whose actions sit a row late or early. Tasks without a settable MuJoCo state are skipped."""
    from uidil.data.alignment import apply_shifts, fits, is_shifted, replay_check, verdict

    if task.startswith(("robosuite/", "uidil/")):
        if realign:
            raise UidError(f"--realign replays the demonstrations in a MuJoCo locomotion task; {task} is not one")
        return demos
    try:
        rows = replay_check(demos, task, env_kwargs=env_kwargs or None)
    except UidError as exc:
        if realign:
            raise
        typer.echo(f"(no replay check: {exc})")
        return demos
    wrong = [r for r in rows if not fits(r)]
    if wrong:
        _console(stderr=True).print(check_table(rows, "replay check: error with each row's action"))
        worst = wrong[0]
        raise UidError(
            f"{', '.join(r['source'] for r in wrong)}: not demonstrations of {task} (replayed in {task}, "
            f"the best pairing's error is {worst['errors'][worst['best']]:.2f} against velocities of "
            f"about {worst['scale']:.2f}; a genuine source's is a few percent). Check --task, or pass "
            f"--skip-replay-check for a task whose simulator state an observation does not set"
        )
    shifted = [r for r in rows if is_shifted(r)]
    if not shifted:
        return demos
    _console(stderr=not realign).print(check_table(rows, "replay check: error with each row's action"))
    names = ", ".join(r["source"] for r in shifted)
    if realign:
        demos = apply_shifts(demos, rows)
        typer.echo(f"re-paired {names} ({verdict(shifted[0])}: each observation now goes with the action taken there)")
    else:
        typer.echo(
            f"warning: {names}: {verdict(shifted[0])} (the action that leads from each observation to the "
            f"next is stored in the following row); kept as stored. Pass --realign to re-pair it.",
            err=True,
        )
    return demos


def _split(items: list[str] | None) -> list[str] | None:
    """The values of a repeatable option, each split at commas, in order (None when empty)."""
    out = [part.strip() for item in items or [] for part in item.split(",") if part.strip()]
    return out or None


@app.command("export")
@friendly
def export(
    path: Annotated[Path, typer.Argument(help="uidil demonstration file.")],
    format: Annotated[
        str,
        typer.Option(
            "--format",
            help="npz (a NumPy archive), minari (a local Minari dataset) or lerobot (a LeRobot dataset "
            "folder, written as codebase v2.1: one parquet file per episode, state observations and "
            "actions, each episode's source as uidil_source in meta/episodes.jsonl).",
        ),
    ],
    out: Annotated[
        str,
        typer.Option(
            "--out",
            help="npz: the .npz file to write; minari: the dataset id, e.g. "
            "uidil/halfcheetah-d2-v0 (written under Minari's local root, "
            "MINARI_DATASETS_PATH); lerobot: the dataset folder to write.",
        ),
    ],
    overwrite: Annotated[
        bool,
        typer.Option(
            "--overwrite", help="Replace --out if it exists (lerobot: only a folder that is a LeRobot dataset)."
        ),
    ] = False,
    fps: Annotated[
        float | None,
        typer.Option(
            "--fps",
            help="lerobot: frames per second to record (default: the one the file records, e.g. from a "
            "LeRobot import, else 20).",
        ),
    ] = None,
) -> None:
    """Export a uidil demonstration file with every transition and its source, as .npz, Minari or LeRobot."""
    if format not in EXPORTS:
        raise unknown_name("export format", format, EXPORTS)
    if fps is not None and format != "lerobot":
        raise UidError(f"--fps is for --format lerobot, not {format}")
    demos = load(path)
    note = None
    if format == "npz":
        from uidil.data.npz_io import export_npz

        where = export_npz(demos, out, overwrite=overwrite)
    elif format == "lerobot":
        from uidil.data.lerobot_io import export_lerobot, resolve_fps

        note = resolve_fps(demos, fps)[1]
        where = export_lerobot(demos, out, overwrite=overwrite, fps=fps)
    else:
        from uidil.data.minari_io import export_minari

        where = export_minari(demos, out, overwrite=overwrite)
    typer.echo(
        f"wrote {where}: {demos.n} transitions, {len(demos.episode_bounds())} episodes, "
        f"{len(demos.source_names)} sources ({format})"
    )
    if note:
        typer.echo(f"note: {note}")


@app.command("fetch")
@friendly
def fetch_(
    name: Annotated[
        str,
        typer.Argument(
            help="The set: uid-official (the UID authors' HalfCheetah and Walker2d D1 / "
            "D2 files, from github.com/yunke-wang/UID, imitation_data/)."
        ),
    ],
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            help="Folder to put them in (laid out as imitation_data/: TRAJ_h5_D1/HalfCheetah-v2/..., TRAJ_h5_D2/...).",
        ),
    ],
    base_url: Annotated[
        str | None,
        typer.Option("--base-url", help="Download from here instead (a mirror, or file:///path/to/imitation_data/)."),
    ] = None,
) -> None:
    """Download a published demonstration set, checking every file by SHA-256 (files already there with the
    right checksum are kept). Then: uid demos import OUT/TRAJ_h5_D2/HalfCheetah-v2/*.h5 --task HalfCheetah-v5 ..."""
    from uidil.data.fetch import fetch

    files = fetch(name, out, base_url, on_file=lambda rel, what: typer.echo(f"[{what}] {rel}"))
    typer.echo(f"{len(files)} files of {name} in {out}, each checked by SHA-256")


@app.command("info")
@friendly
def info(path: Annotated[Path, typer.Argument(help="uidil demonstration file.")]) -> None:
    """Show the sources of a demonstration file: transitions, episodes and returns."""
    _print_info(load(path), path)


def _console(stderr: bool = False) -> Console:
    """A console for tables: the terminal's width, or 140 columns in logs and pipes (no folded names)."""
    return Console(width=None if (sys.stderr if stderr else sys.stdout).isatty() else 140, stderr=stderr)


def check_table(rows: list[dict[str, Any]], title: str) -> Table:
    """The replay check of :func:`uidil.data.alignment.replay_check` as a table."""
    from rich.markup import escape

    from uidil.data.alignment import verdict

    lags = sorted(rows[0]["errors"]) if rows else []
    table = Table(title=escape(title))
    table.add_column("source")
    table.add_column("rows", justify="right")
    for lag in lags:
        table.add_column(escape(f"a[t{lag:+d}]" if lag else "a[t] (stored)"), justify="right")
    table.add_column("verdict")
    for r in rows:
        table.add_row(escape(r["source"]), str(r["rows"]), *(f"{r['errors'][g]:.3f}" for g in lags), verdict(r))
    return table


@app.command("check")
@friendly
def check(
    path: Annotated[Path, typer.Argument(help="uidil demonstration file.")],
    task: Annotated[str | None, typer.Option("--task", help="Task to replay in (default: the file's).")] = None,
    rows: Annotated[int, typer.Option("--rows", help="Transitions replayed per source.")] = 300,
) -> None:
    """Replay each source's transitions in the simulator: do its actions lead from each observation to
    the next? Finds actions stored a row late or early (MuJoCo locomotion tasks)."""
    from uidil.data.alignment import is_shifted, replay_check

    demos = load(path)
    found = replay_check(demos, task, rows_per_source=rows, env_kwargs=demos.metadata.get("env_kwargs") or None)
    console = _console()
    console.print(
        check_table(
            found, f"{path}: replay error with each row's action (mean |velocity difference|, median over rows)"
        )
    )
    shifted = [r["source"] for r in found if is_shifted(r)]
    if shifted:
        console.print(
            f"{len(shifted)} source(s) re-pair better with a neighbouring row's action: "
            f"uid demos realign {path} --out FIXED.h5",
            highlight=False,
            soft_wrap=True,
        )


@app.command("realign")
@friendly
def realign_(
    path: Annotated[Path, typer.Argument(help="uidil demonstration file.")],
    out: Annotated[Path, typer.Option("--out", help="Demonstration file (.h5) to write.")],
    source: Annotated[
        str | None,
        typer.Option(
            "--source",
            help="Shift only this source by --lag (default: replay-check every source and shift those found shifted).",
        ),
    ] = None,
    lag: Annotated[
        int,
        typer.Option(
            "--lag",
            help="With --source: pair row t's observation with row t+LAG's "
            "action and reward (1: actions stored a row late).",
        ),
    ] = 1,
    task: Annotated[str | None, typer.Option("--task", help="Task to replay in (default: the file's).")] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace --out if it exists.")] = False,
) -> None:
    """Re-pair the sources whose actions (and rewards) are stored a row late or early, as found by
    `uid demos check`; each shifted episode loses one transition."""
    from uidil.data.alignment import realign, shift_actions

    if out.exists() and not overwrite:
        raise UidError(f"{out} already exists; pass --overwrite to replace it")
    if out.resolve() == path.resolve():
        raise UidError(f"--out {out} is the input file; write the re-paired set to a new file")
    demos = load(path)
    if source is not None:
        fixed = shift_actions(demos, source, lag)
    else:
        fixed, found = realign(demos, task, env_kwargs=demos.metadata.get("env_kwargs") or None)
        _console().print(check_table(found, f"{path}: before"))
    if fixed is demos:
        typer.echo(f"every source of {path} is consistent; nothing to re-pair, {out} not written")
        return
    save(fixed, out, overwrite=overwrite)
    typer.echo(
        f"wrote {out}: {fixed.n} transitions ({demos.n - fixed.n} fewer), re-paired "
        f"{fixed.metadata.get('realigned', {})}"
    )


# ----------------------------------------------------------------------------- scores


@app.command("score")
@friendly
def score_(
    path: Annotated[Path, typer.Argument(help="uidil demonstration file.")],
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            help="Demonstration file (.h5) to write: the input with a "
            "scores/<scorer> group (per transition and per episode).",
        ),
    ],
    by: Annotated[
        str,
        typer.Option(
            "--by", help="Scorer: bc-likelihood, bc-disagreement, loo-consistency or discriminator (with --run)."
        ),
    ] = "bc-likelihood",
    run: Annotated[
        Path | None,
        typer.Option(
            "--run", help="--by discriminator: the adversarial run folder whose discriminator scores the set."
        ),
    ] = None,
    mixing: Annotated[
        str,
        typer.Option(
            "--mixing",
            help="Which rows to score: all (the whole file), authors "
            "(the first 1,000 of each source, the UID authors' training set) or "
            "episodes.",
        ),
    ] = "all",
    steps: Annotated[int, typer.Option("--steps", help="Gradient steps of each BC clone.")] = 3000,
    seed: Annotated[int, typer.Option("--seed", help="Random seed.")] = 0,
    table: Annotated[
        Path | None,
        typer.Option(
            "--table",
            help="Per-episode table to write (CSV; the same as JSON beside it): episode, start, length, score, "
            "rank, and for analysis the hidden source and return. Default: OUT with .episodes.csv.",
        ),
    ] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace --out if it exists.")] = False,
) -> None:
    """Score each episode and transition without labels (higher: more like the good part of the set).

    The scorer reads only observations, actions and episode ends. For analysis only, the table then
    shows each hidden source's mean score and Spearman's correlation of episode scores with the
    hidden episode returns, beside the same for the "shorter is better" baseline (minus each episode's
    length), which a score has to beat; the scores are written as an analysis column that no learner reads,
    and a per-episode table (--table) for curation (`uid demos filter`)."""
    from uidil.algorithms.scoring import episode_table, length_baseline, spearman
    from uidil.data import build_training_set
    from uidil.data.formats import save_scores

    _check_out(out, overwrite)
    if out.resolve() == path.resolve():
        raise UidError(f"--out {out} is the input file; write the scored set to a new file")
    table_csv = table or out.with_suffix(".episodes.csv")
    for f in (table_csv, table_csv.with_suffix(".json")):
        _check_out(f, overwrite)
    import torch

    torch.set_num_threads(1)  # small networks: one thread is the fastest, and leaves the other cores be
    whole = load(path)
    demos = build_training_set(whole, mixing)
    spec = task_spec(demos.task) if demos.task else None
    if spec is not None:  # the task's action bounds are applied to the file's actions
        check_fits(spec, demos.obs_dim, demos.act_dim, what=f"demonstration file {path}")
    low, high = (spec.action_low, spec.action_high) if spec is not None else (-np.inf, np.inf)
    scores = _score_with_progress(demos, by, low, high, run, steps, seed)
    rho = spearman(scores, demos)
    save(demos, out, overwrite=overwrite)
    save_scores(
        out,
        by,
        scores.transition,
        scores.episode,
        {
            "scorer": by,
            "run": None if run is None else str(run),
            "steps": steps,
            "seed": seed,
            "mixing": mixing,
            "spearman_with_returns": None if np.isnan(rho) else rho,
        },
    )
    summary = Table(
        "source (hidden)",
        "transitions",
        "episodes",
        "file's mean return",
        "mean score",
        title=f"{path}: {by} scores ({mixing} rows; sources and returns shown for analysis only)",
    )
    ep_src = demos.episode_sources()
    file_returns = {r["name"]: r["mean_return"] for r in whole.source_table()}
    pairs = []
    source = cast(np.ndarray, demos.source)  # Demonstrations.__post_init__ always sets source
    for i, row in enumerate(demos.source_table()):
        rows = source == i
        mean = float(scores.transition[rows].mean()) if rows.any() else float("nan")
        ret = file_returns.get(row["name"])
        summary.add_row(
            row["name"],
            str(row["transitions"]),
            str(row["episodes"]),
            _fmt(ret),
            "-" if np.isnan(mean) else f"{mean:.3f}",
        )
        if ret is not None and not np.isnan(mean):
            pairs.append((mean, ret))
    _console().print(summary)
    if len(pairs) >= 3:
        from scipy.stats import spearmanr

        typer.echo(
            f"Spearman correlation of the {len(pairs)} sources' mean scores with their returns (over the "
            f"whole file): {spearmanr(*zip(*pairs))[0]:.3f}"
        )
    share = (
        ""
        if ep_src.size == 0
        else f"; the best-scoring episode is from {demos.source_names[int(ep_src[int(np.argmax(scores.episode))])]}"
    )
    typer.echo(
        f"Spearman correlation of the {scores.episode.size} episode scores with the hidden episode returns: "
        f"{'n/a' if np.isnan(rho) else f'{rho:.3f}'}{share}"
    )
    lengths = np.asarray([b - a for a, b in demos.episode_bounds()])
    if lengths.size >= 3 and np.ptp(lengths) > 0:
        base = spearman(length_baseline(demos), demos)
        if np.isnan(base) or np.isnan(rho):
            verdict = ""
        else:  # either direction of length: on locomotion a falling demonstrator's episodes are the short ones
            verdict = (
                " (the score beats length alone)" if rho > abs(base) else " (the score does NOT beat length alone)"
            )
        typer.echo(
            f'the "shorter is better" baseline (minus each episode\'s length): '
            f"{'n/a' if np.isnan(base) else f'{base:.3f}'}; longer is better: "
            f"{'n/a' if np.isnan(base) else f'{-base:.3f}'}{verdict}"
        )
    else:
        typer.echo('the "shorter is better" baseline: n/a (every episode has the same length)')
    rows = episode_table(demos, scores)
    _write_table(rows, table_csv)
    typer.echo(f"wrote {out} (scores/{by}: transition [{demos.n}], episode [{scores.episode.size}])")
    typer.echo(f"wrote {table_csv} and {table_csv.with_suffix('.json')} (one row per episode)")


def _score_with_progress(
    demos: Demonstrations, by: str, low: Any, high: Any, run: Path | None, steps: int, seed: int
) -> Any:
    """:func:`uidil.algorithms.scoring.score` with its progress over the clones' gradient steps on stderr: a bar on a
    terminal, elsewhere (a log, a pipe) a line every $UIDIL_LOG_SECONDS (default 30)."""
    from uidil.algorithms.progress import ProgressReporter
    from uidil.algorithms.scoring import CLONES, reporting, score

    total = CLONES.get(by, 0) * steps
    reporter = ProgressReporter(
        total > 0, f"scoring {demos.n:,} transitions ({by})", total, unit="clone step", evaluations=False
    )
    reporter.start()
    done = 0

    def update(n: int) -> None:
        nonlocal done
        done = min(n, total)
        reporter.update(done, None)

    try:
        with reporting(update):
            result = score(demos, by, low, high, run=run, steps=steps, seed=seed)
    except BaseException:
        reporter.stop(done, None, finished=False)
        raise
    reporter.stop(total, None)
    return result


def _write_table(rows: list[dict[str, Any]], path: Path) -> None:
    """The per-episode table as CSV at ``path`` and JSON beside it, each written atomically."""
    import csv
    import io
    import json

    from uidil.runs import atomic_write_text

    buf = io.StringIO()
    w = csv.DictWriter(buf, list(rows[0]) if rows else ["episode"])
    w.writeheader()
    w.writerows([{k: ("" if v is None else v) for k, v in r.items()} for r in rows])
    atomic_write_text(path, buf.getvalue())
    atomic_write_text(path.with_suffix(".json"), json.dumps(rows, indent=1) + "\n")


@app.command("filter")
@friendly
def filter_(
    path: Annotated[Path, typer.Argument(help="A scored uidil demonstration file (uid demos score --out).")],
    out: Annotated[Path, typer.Option("--out", help="The curated set to write: .h5 (uidil) or .npz.")],
    keep_share: Annotated[
        float | None,
        typer.Option(
            "--keep-share", help="Keep the best-scoring whole episodes holding this share of the transitions."
        ),
    ] = None,
    min_score: Annotated[
        float | None, typer.Option("--min-score", help="Keep the episodes whose score is at least this.")
    ] = None,
    by: Annotated[
        str | None, typer.Option("--by", help="Which scores of the file (its scorer's name; default: its only one).")
    ] = None,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace --out if it exists.")] = False,
) -> None:
    """Write the curated set: the best-scoring whole episodes of a scored file (by --keep-share or --min-score),
    their sources and rewards kept as they are."""
    from uidil.algorithms.scoring import Scores, top_episodes
    from uidil.data.formats import load_scores

    if (keep_share is None) == (min_score is None):
        raise UidError("give exactly one of --keep-share (e.g. 0.25) and --min-score")
    if out.suffix not in (".h5", ".npz"):
        raise UidError(f"--out {out}: write a .h5 (uidil) or .npz file")
    _check_out(out, overwrite)
    if out.resolve() == path.resolve():
        raise UidError(f"--out {out} is the input file; write the curated set to a new file")
    demos = load(path)
    groups = load_scores(path)
    if not groups:
        raise UidError(f"{path} has no scores: score it first (uid demos score {path} --out SCORED.h5)")
    name = by or (next(iter(groups)) if len(groups) == 1 else None)
    if name is None or name not in groups:
        raise unknown_name("scorer of the file (--by)", str(by), list(groups))
    g = groups[name]
    scores = Scores(np.asarray(g["transition"]), np.asarray(g["episode"]), name)
    if keep_share is not None:
        rows = top_episodes(demos, scores, keep_share)
    else:
        keep = np.flatnonzero(scores.episode >= min_score)
        if keep.size == 0:
            raise UidError(
                f"no episode scores at least {min_score} (scores from {scores.episode.min():.3f} to "
                f"{scores.episode.max():.3f})"
            )
        bounds = demos.episode_bounds()
        rows = np.concatenate([np.arange(*bounds[e]) for e in keep])
    curated = demos.select(rows)
    if out.suffix == ".npz":
        from uidil.data.npz_io import export_npz

        export_npz(curated, out, overwrite=overwrite)
    else:
        save(curated, out, overwrite=overwrite)
    typer.echo(
        f"wrote {out}: {curated.n} of {demos.n} transitions ({100 * curated.n / demos.n:.0f}%), "
        f"{len(curated.episode_bounds())} of {len(demos.episode_bounds())} episodes, by {name} scores"
    )


# ----------------------------------------------------------------------------- collect and mix

KINDS = ("d1", "d2")


def _parse_baseline(text: str) -> float | str:
    if text == "lowest":
        return text
    try:
        return float(text)
    except ValueError:
        raise UidError(f"--baseline must be a number or 'lowest', got {text!r}") from None


def _check_out(out: Path, overwrite: bool) -> None:
    if out.exists() and not overwrite:
        raise UidError(f"{out} already exists; pass --overwrite to replace it")
    if out.is_dir():
        raise UidError(f"{out} is a folder, not a file")


@app.command("collect")
@friendly
def collect(
    expert_dir: Annotated[Path, typer.Argument(help="Expert folder (made by `uid expert train --out DIR`).")],
    kind: Annotated[
        str,
        typer.Option(
            "--kind", help="d2: the expert with Gaussian action noise; d1: checkpoints saved during its training."
        ),
    ],
    out: Annotated[Path, typer.Option("--out", help="uidil demonstration file (.h5) to write.")],
    noise: Annotated[
        list[float] | None,
        typer.Option("--noise", help="D2 noise level xi (repeatable; default 0.25, 0.4, 0.6 as the paper)."),
    ] = None,
    noise_model: Annotated[
        str,
        typer.Option(
            "--noise-model",
            help="D2: paper (a ~ N(mean action, xi^2)) or authors (a sampled action plus "
            "N(0, xi^2), as the authors' files).",
        ),
    ] = "paper",
    transitions: Annotated[
        int,
        typer.Option("--transitions", help="Transitions per demonstrator (whole episodes: the last one is finished)."),
    ] = 1000,
    checkpoint: Annotated[
        list[str] | None,
        typer.Option(
            "--checkpoint",
            help="D1: a checkpoint to use (path as in expert.json, file name, or step; repeatable). "
            "D2: the policy to add noise to (default the final one).",
        ),
    ] = None,
    fraction: Annotated[
        list[float] | None,
        typer.Option(
            "--fraction",
            "--fractions",
            help="D1: pick the checkpoint whose return is closest to this fraction of "
            "the final return (repeatable; default 0.1, 0.35, 0.6).",
        ),
    ] = None,
    baseline: Annotated[
        str,
        typer.Option(
            "--baseline",
            help="D1: fractions measure from this return (0: fractions of the final return) or "
            "'lowest' (the worst checkpoint's; for tasks with negative returns).",
        ),
    ] = "0",
    action: Annotated[
        str,
        typer.Option(
            "--action", help="mean or sample: the action of the D1 checkpoints and of the optimal demonstrator."
        ),
    ] = "mean",
    no_optimal: Annotated[bool, typer.Option("--no-optimal", help="Leave out the optimal demonstrator.")] = False,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the start states and the action noise.")] = 0,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace --out if it exists.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Collect imperfect demonstrations from an expert folder: D1 (checkpoints) or D2 (action noise)."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    from uidil.experts.collect import (
        NOISE_MODELS,
        PAPER_NOISE,
        collect_d1,
        collect_d2,
        load_expert,
    )

    if kind not in KINDS:
        raise unknown_name("kind", kind, KINDS)
    if noise_model not in NOISE_MODELS:
        raise unknown_name("noise model", noise_model, NOISE_MODELS)
    if transitions < 1:
        raise UidError(f"--transitions must be at least 1, got {transitions}")
    if kind == "d1" and (noise or noise_model != "paper"):
        raise UidError("--noise and --noise-model are for --kind d2")
    if kind == "d2" and (fraction or baseline != "0"):
        raise UidError("--fraction and --baseline are for --kind d1")
    if kind == "d2" and checkpoint and len(checkpoint) > 1:
        raise UidError("--kind d2 adds noise to one policy: give --checkpoint at most once")
    base = _parse_baseline(baseline)
    _check_out(out, overwrite)
    expert = load_expert(expert_dir)
    which = [int(c) if c.isdigit() else c for c in checkpoint or []]

    err = Console(stderr=True)  # a bar on a terminal; logs and pipes get a line every $UIDIL_LOG_SECONDS
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err,
        transient=True,
        disable=quiet or not err.is_terminal,
    )
    bars: dict[str, Any] = {}
    from uidil.algorithms.progress import ProgressReporter

    lines: dict[str, ProgressReporter] = {}

    def on_step(name: str, done: int, target: int) -> None:
        if not quiet and not err.is_terminal:
            if name not in lines:
                for other in lines.values():  # sources are collected one after another
                    other.stop(other.total, None)
                lines.clear()
                lines[name] = ProgressReporter(
                    True, f"{kind.upper()} {name}", target, unit="transition", tty=False, evaluations=False
                )
                lines[name].start()
            lines[name].update(done, None)
            return
        if name not in bars:
            bars[name] = progress.add_task(f"{kind.upper()} {name}", total=target)
        progress.update(bars[name], completed=done, total=max(done, target))

    with progress:
        if kind == "d2":
            demos = collect_d2(
                expert,
                PAPER_NOISE if noise is None else noise,
                noise_model,
                transitions,
                include_optimal=not no_optimal,
                seed=seed,
                optimal_action=action,
                checkpoint=which[0] if which else None,
                progress=on_step,
            )
        else:
            demos = collect_d1(
                expert,
                fractions=fraction or None,
                checkpoints=which or None,
                baseline=base,
                action=action,
                transitions_per_demonstrator=transitions,
                include_optimal=not no_optimal,
                seed=seed,
                progress=on_step,
            )
    for line in lines.values():
        line.stop(line.total, None)
    save(demos, out, overwrite=overwrite)
    typer.echo(
        f"wrote {out}: {demos.n} transitions, {len(demos.episode_bounds())} episodes, "
        f"{len(demos.source_names)} sources ({kind.upper()} from {expert_dir}), task {demos.task}"
    )
    _print_info(demos, out)


def _parse_shares(items: list[str]) -> dict[str, float]:
    from fractions import Fraction

    shares: dict[str, float] = {}
    for item in items:
        name, sep, raw = item.rpartition("=")
        if not sep or not name:
            raise UidError(f"--share expects SOURCE=FRACTION, got {item!r} (e.g. --share optimal=0.25)")
        try:
            value = float(Fraction(raw.strip()))
        except (ValueError, ZeroDivisionError):
            raise UidError(f"--share {item!r}: {raw!r} is not a number (0.25 or 1/4)") from None
        if name in shares:
            raise UidError(f"--share names source {name!r} twice")
        shares[name] = value
    return shares


def _load_many(paths: list[Path]) -> Demonstrations:
    """Files merged into one set; a source name may appear in one file only."""
    parts = [load(p) for p in paths]
    seen: dict[str, Path] = {}
    for p, d in zip(paths, parts):
        for s in d.source_names:
            if s in seen:
                raise UidError(f"source {s!r} is in both {seen[s]} and {p}; mix files whose sources differ")
            seen[s] = p
    if len(parts) == 1:
        return parts[0]
    demos = Demonstrations.concatenate(parts)
    quality = {k: v for d in parts for k, v in (d.metadata.get("quality") or {}).items()}
    meta = {k: v for k, v in demos.metadata.items() if k != "quality"}
    if quality:
        meta["quality"] = quality
    meta["mixed_from"] = [str(p) for p in paths]
    from dataclasses import replace

    return replace(demos, metadata=meta)


@app.command("mix")
@friendly
def mix(
    paths: Annotated[list[Path], typer.Argument(help="uidil demonstration files (their sources are merged).")],
    out: Annotated[Path, typer.Option("--out", help="Demonstration file (.h5) to write.")],
    optimal: Annotated[str | None, typer.Option("--optimal", help="The optimal source (with --ratio).")] = None,
    ratio: Annotated[
        float | None,
        typer.Option("--ratio", help="Non-optimal transitions per optimal one: 3 gives optimal : non-optimal = 1:3."),
    ] = None,
    share: Annotated[
        list[str] | None,
        typer.Option(
            "--share", help="SOURCE=FRACTION (repeatable; the fractions sum to 1), instead of --optimal/--ratio."
        ),
    ] = None,
    total: Annotated[
        int | None, typer.Option("--total", help="Transitions in all (default: the most the sources allow).")
    ] = None,
    per_optimal: Annotated[
        int | None,
        typer.Option("--per-optimal", help="With --ratio: optimal transitions to take (instead of --total)."),
    ] = None,
    non_optimal: Annotated[
        list[str] | None,
        typer.Option("--non-optimal", help="With --ratio: the non-optimal sources (repeatable; default all others)."),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the episode order rows are taken in.")] = 0,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace --out if it exists.")] = False,
) -> None:
    """Build a training set with exact proportions: optimal : non-optimal = 1 : ratio, or a share per source."""
    from uidil.data.mixing import ratio_mix, share_mix

    if (ratio is None) == (not share):
        raise UidError("give either --ratio (with --optimal) or --share SOURCE=FRACTION")
    if share and (optimal or per_optimal is not None or non_optimal):
        raise UidError("--optimal, --per-optimal and --non-optimal go with --ratio, not --share")
    if ratio is not None and not optimal:
        raise UidError("--ratio needs --optimal SOURCE (the optimal demonstrator's source name)")
    if ratio is not None and ratio <= 0:
        raise UidError(f"--ratio must be positive (3 means 1:3), got {ratio}")
    shares = _parse_shares(share) if share else None
    _check_out(out, overwrite)
    demos = _load_many(paths)
    if shares is not None:
        mixed = share_mix(demos, shares, total=total, seed=seed)
    else:
        assert optimal is not None and ratio is not None  # no --share: both were checked above
        mixed = ratio_mix(
            demos,
            optimal,
            ratio,
            total=total,
            per_optimal=per_optimal,
            non_optimal=non_optimal,
            seed=seed,
        )
    save(mixed, out, overwrite=overwrite)
    counts = mixed.metadata["mixing"]["counts"]
    typer.echo(
        f"wrote {out}: {mixed.n} transitions, {len(mixed.episode_bounds())} episodes; "
        + ", ".join(f"{k} {v}" for k, v in counts.items())
    )
    _print_info(mixed, out)
