"""The ``uid report`` command: run folders -> tables and figures (see :mod:`uidil.reports.report`).

Registered by the main command line as ``app.command("report")(report_command)``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from uidil.cli_demos import friendly
from uidil.errors import UidError
from uidil.runs import (
    METRICS_KEPT,
    RUN_FILES,
    RUNS_ARCHIVE,
    RunDir,
    kept_metrics_text,
    open_runs,
    pack_runs,
    unpacked_from,
)


def _pm(ms: tuple[float, float, int] | list | None) -> str:
    if not ms:
        return "-"
    m, s = ms[0], ms[1]
    return "-" if m != m else f"{m:,.1f} +- {s:,.1f}"


@friendly
def report_command(
    roots: Annotated[
        list[Path],
        typer.Argument(help="Folders holding run folders (searched recursively; a run folder holds config.json)."),
    ],
    out: Annotated[
        Path, typer.Option("--out", help="Folder for the report (summary.csv, table2.md, curves/, ...).")
    ] = Path("report"),
    title: Annotated[str, typer.Option("--title", help="Title of the report and its figures.")] = "",
    keep_runs: Annotated[
        bool,
        typer.Option(
            help="Also copy each run's config.json, metrics (metrics.jsonl.xz, numbers at 7 significant digits), summary.json "
            "(and an expert's expert.json) "
            "into OUT/runs/ (small files: the report can be remade from OUT "
            "alone; checkpoints and TensorBoard files stay where they are)."
        ),
    ] = False,
    versus: Annotated[
        list[str] | None,
        typer.Option(
            help="Also test every group against this method's group in each cell (e.g. bc: versus.md, Student's "
            "one-sided and Welch's two-sided tests, Holm-corrected; repeatable)."
        ),
    ] = None,
) -> None:
    """Group runs by every setting but the seed and write the paper's tables and figures: summary.csv,
    Table 2 (mean +- std over seeds, with the paper's numbers), UID-vs-backbone t-tests, learning curves
    per task and demonstration set, Figure 1 (return vs optimal share), Figure 3 (discriminator
    verdicts), IQM with bootstrap intervals, and a report.md holding them."""
    from uidil.reports.report import make_report

    roots = [open_runs(r) for r in roots]  # a study's kept runs.tar.xz reads as its runs/ folder
    for root in roots:
        if not root.exists():
            raise UidError(f"{root} does not exist (pass folders that hold run folders)")
    result = make_report(list(roots), out, title=title, versus=versus or ())
    if keep_runs:
        n, skipped = copy_run_files(list(roots), out / "runs")
        result["files"].append(
            f"{out / RUNS_ARCHIVE} ({n} finished run folders"
            + (f"; {skipped} unfinished not kept)" if skipped else ")")
        )
    console = Console()
    groups = result["groups"]
    last100 = any(g["return_last100"] for g in groups)
    table = Table(title=f"{title or 'runs'}: mean +- std over seeds (sample std, ddof=1)")
    width = min(48, max([len(g["label"]) for g in groups] + [5]))
    table.add_column("group", overflow="fold", min_width=width)
    table.add_column("cell", overflow="fold")
    table.add_column("seeds", justify="right")
    windows = sorted({w for g in groups for w in g.get("final_window", [])})
    online = [w for w in windows if w > 1] or [10]
    last = f"last {online[0]}" if len(online) == 1 else f"last {online[0]}-{online[-1]}"
    offline = "; offline: the final policy" if 1 in windows else ""
    table.add_column(f"final return ({last} evaluations{offline})", justify="right")
    if last100:
        table.add_column("last 100 evaluations (paper)", justify="right")
    for g in groups:
        row = [g["label"], f"{g['task']} {g['demos']}", str(g["n_seeds"]), _pm(g["final_return"])]
        if last100:
            row.append(_pm(g["return_last100"]))
        table.add_row(*row)
    console.print(table)
    if result["unfinished"] or result["failed"]:
        console.print(
            f"{len(result['unfinished'])} unfinished and {len(result['failed'])} failed run(s) left out "
            f"(listed in {Path(result['out']) / 'report.md'})"
        )
    for w in result["warnings"]:
        console.print(f"warning: {w}", style="yellow")
    console.print(f"wrote {len(result['files'])} files to {result['out']}:")
    for f in result["files"]:
        console.print(f"  {f}", soft_wrap=True)


def root_names(roots: list[Path], runs: dict[Path, list[Path]] | None = None) -> dict[Path, Path]:
    """A folder name under the kept runs for each of several (resolved, distinct) roots: its last path
    component, or as many trailing components as it takes to tell it from the others
    (``table2/runs/HalfCheetah-v5/D2/gail`` beside ``authors-recipe/runs/HalfCheetah-v5/D2/gail``) and to give
    every run of ``runs`` (root -> its run folders) its own archive path: a root named ``D2-realigned`` holding
    ``bc-select/seed0`` and another named ``D2-realigned/bc-select`` holding ``seed0`` would both give
    ``D2-realigned/bc-select/seed0``, so both go one component deeper."""
    depth = {r: 1 for r in roots}
    while True:
        names = {r: Path(*r.parts[-depth[r] :]) for r in roots}
        clash = {r for r in roots if sum(n == names[r] for n in names.values()) > 1}
        if runs:
            where: dict[Path, set[Path]] = {}
            for r in roots:
                for run in runs.get(r, []):
                    where.setdefault(names[r] / run.relative_to(r), set()).add(r)
            clash |= {r for owners in where.values() if len(owners) > 1 for r in owners}
        clash = {r for r in clash if depth[r] < len(r.parts) - 1}
        if not clash:
            return names
        for r in clash:
            depth[r] += 1


#: the files a kept run holds (an older report's ``runs/`` folder holds nothing else)
KEPT_NAMES = frozenset(RUN_FILES) | {"inputs.json"}


def _older_layout(dest: Path) -> bool:
    """Whether ``dest`` (``OUT/runs``) is a kept-runs folder of the older layout: only kept-run files (no
    checkpoints, TensorBoard files, logs or anything of anyone else's), none of them a link. Only such a folder is
    packed into the archive and removed."""
    if not dest.is_dir() or dest.is_symlink():
        return False
    files = [f for f in dest.rglob("*") if not f.is_dir() or f.is_symlink()]
    return bool(files) and all(f.is_file() and not f.is_symlink() and f.name in KEPT_NAMES for f in files)


def copy_run_files(roots: list[Path], dest: Path) -> tuple[int, int]:
    """Keep the small files of every finished run folder under ``roots`` in ``dest``'s archive
    (``dest`` = ``OUT/runs``: ``OUT/runs.tar.xz``, :func:`uidil.runs.pack_runs`, merged with what it holds),
    under their relative paths, metrics at 7 significant digits; return (runs kept, unfinished runs skipped).
    A run still going (or interrupted) has no summary.json: a copy of its half-written metrics would be
    neither a result nor resumable. A ``runs/`` folder of the older layout at ``dest`` (kept-run files only)
    goes into the archive and is removed; any other folder there (a sweep's runs with their checkpoints, say)
    is read like any root and never removed. Links are not followed: a linked file or run folder is not kept."""
    import shutil
    import tempfile

    dest = Path(dest)
    # a root read from this very archive (`uid report sweeps/x results/x/runs --out results/x --keep-runs`) is kept
    # already: the merge below keeps every member the new files do not replace; staged again under a root name it
    # would nest a copy of the whole archive one folder deeper at every report
    own = dest.with_name(dest.name + ".tar.xz").resolve()
    roots = [r for r in roots if (u := unpacked_from(r)) is None or u[0].resolve() != own]
    older = _older_layout(dest)
    staging = Path(tempfile.mkdtemp(prefix=".kept-runs-", dir=dest.parent if dest.parent.exists() else None))
    try:
        kept, skipped = _stage_run_files(roots, dest if older else None, staging)
        if older:  # every file into the archive, then the folder goes
            for f in sorted(dest.rglob("*")):
                if f.is_file() and not (staging / f.relative_to(dest)).exists():
                    target = staging / f.relative_to(dest)
                    target.parent.mkdir(parents=True, exist_ok=True)
                    if f.name == METRICS_KEPT:
                        target.with_name("metrics.jsonl").write_text(RunDir(f.parent).metrics_text())
                    else:
                        shutil.copyfile(f, target)
        dest.parent.mkdir(parents=True, exist_ok=True)
        pack_runs(staging, dest.with_name(dest.name + ".tar.xz"))  # OUT/runs -> OUT/runs.tar.xz
        if older:
            shutil.rmtree(dest)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return kept, skipped


def _linked(path: Path, root: Path) -> bool:
    """Whether ``path`` or a folder between ``root`` and it is a symbolic link."""
    p = path
    while p != root and p != p.parent:
        if p.is_symlink():
            return True
        p = p.parent
    return False


def _stage_run_files(roots: list[Path], older: Path | None, staging: Path) -> tuple[int, int]:
    count = skipped = 0
    roots = list(dict.fromkeys(Path(r).resolve() for r in roots))
    runs: dict[Path, list[Path]] = {}
    for root in roots:
        found = []
        for cfg in sorted(root.rglob("config.json")):
            run = cfg.parent
            if _linked(cfg, root) or (older is not None and older.resolve() in run.resolve().parents):
                continue
            found.append(run)
        runs[root] = found
    names = root_names(roots, runs) if len(roots) > 1 else {}
    seen: set[Path] = set()
    for root in roots:
        for run in runs[root]:
            if run.resolve() in seen:  # one run under two nested roots is kept once
                continue
            seen.add(run.resolve())
            if not (run / "summary.json").is_file() or (run / "summary.json").is_symlink():
                skipped += 1
                continue
            metrics = [run / "metrics.jsonl", run / METRICS_KEPT]
            try:
                text = "" if any(m.is_symlink() for m in metrics) else RunDir(run).metrics_text()
            except (UidError, UnicodeDecodeError, OSError):  # corrupt metrics: the report left this run out too
                skipped += 1
                continue
            rel = run.relative_to(root) if len(roots) == 1 else names[root] / run.relative_to(root)
            (staging / rel).mkdir(parents=True, exist_ok=True)
            for name in RUN_FILES:
                f = run / name
                if name not in ("metrics.jsonl", METRICS_KEPT) and f.is_file() and not f.is_symlink():
                    (staging / rel / name).write_bytes(f.read_bytes())
            (staging / rel / "metrics.jsonl").write_text(kept_metrics_text(text))
            count += 1
    return count, skipped
