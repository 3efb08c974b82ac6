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
from uidil.runs import METRICS_KEPT, RUN_FILES, RunDir, kept_metrics


def _pm(ms: tuple[float, float, int] | list | None) -> str:
    if not ms:
        return "-"
    m, s = ms[0], ms[1]
    return "-" if m != m else f"{m:,.1f} +- {s:,.1f}"


@friendly
def report_command(
    roots: Annotated[list[Path], typer.Argument(help="Folders holding run folders (searched recursively; a run "
                                                     "folder holds config.json).")],
    out: Annotated[Path, typer.Option("--out", help="Folder for the report (summary.csv, table2.md, curves/, ...).")
                   ] = Path("report"),
    title: Annotated[str, typer.Option("--title", help="Title of the report and its figures.")] = "",
    keep_runs: Annotated[bool, typer.Option(help="Also copy each run's config.json, metrics (metrics.jsonl.xz, numbers at 7 significant digits), summary.json "
                                            "(and an expert's expert.json) "
                                            "into OUT/runs/ (small files: the report can be remade from OUT "
                                            "alone; checkpoints and TensorBoard files stay where they are).")
                         ] = False,
) -> None:
    """Group runs by every setting but the seed and write the paper's tables and figures: summary.csv,
    Table 2 (mean +- std over seeds, with the paper's numbers), UID-vs-backbone t-tests, learning curves
    per task and demonstration set, Figure 1 (return vs optimal share), Figure 3 (discriminator
    verdicts), IQM with bootstrap intervals, and a report.md holding them."""
    from uidil.reports.report import make_report

    for root in roots:
        if not root.exists():
            raise UidError(f"{root} does not exist (pass folders that hold run folders)")
    result = make_report(list(roots), out, title=title)
    if keep_runs:
        n, skipped = copy_run_files(list(roots), out / "runs")
        result["files"].append(f"{out / 'runs'}/ ({n} finished run folders"
                               + (f"; {skipped} unfinished not kept)" if skipped else ")"))
    console = Console()
    groups = result["groups"]
    last100 = any(g["return_last100"] for g in groups)
    table = Table(title=f"{title or 'runs'}: mean +- std over seeds (sample std, ddof=1)")
    width = min(48, max([len(g["label"]) for g in groups] + [5]))
    table.add_column("group", overflow="fold", min_width=width)
    table.add_column("cell", overflow="fold")
    table.add_column("seeds", justify="right")
    table.add_column("final return (last 10 evaluations)", justify="right")
    if last100:
        table.add_column("last 100 evaluations (paper)", justify="right")
    for g in groups:
        row = [g["label"], f"{g['task']} {g['demos']}", str(g["n_seeds"]), _pm(g["final_return"])]
        if last100:
            row.append(_pm(g["return_last100"]))
        table.add_row(*row)
    console.print(table)
    if result["unfinished"] or result["failed"]:
        console.print(f"{len(result['unfinished'])} unfinished and {len(result['failed'])} failed run(s) left out "
                      f"(listed in {Path(result['out']) / 'report.md'})")
    for w in result["warnings"]:
        console.print(f"warning: {w}", style="yellow")
    console.print(f"wrote {len(result['files'])} files to {result['out']}:")
    for f in result["files"]:
        console.print(f"  {f}", soft_wrap=True)


def root_names(roots: list[Path]) -> dict[Path, Path]:
    """A folder name under the kept runs for each of several (resolved, distinct) roots: its last path
    component, or as many trailing components as it takes to tell it from the others
    (``table2/runs/HalfCheetah-v5/D2/gail`` beside ``authors-recipe/runs/HalfCheetah-v5/D2/gail``)."""
    depth = {r: 1 for r in roots}
    while True:
        names = {r: Path(*r.parts[-depth[r]:]) for r in roots}
        clash = [r for r in roots if sum(n == names[r] for n in names.values()) > 1 and depth[r] < len(r.parts) - 1]
        if not clash:
            return names
        for r in clash:
            depth[r] += 1


def copy_run_files(roots: list[Path], dest: Path) -> tuple[int, int]:
    """Copy the small files of every finished run folder under ``roots`` to ``dest``, keeping their relative
    paths; return (runs copied, unfinished runs skipped). A run still going (or interrupted) has no
    summary.json: a copy of its half-written metrics would be neither a result nor resumable."""
    from uidil.fileio import atomic_path

    count = skipped = 0
    roots = list(dict.fromkeys(Path(r).resolve() for r in roots))
    names = root_names(roots)
    for root in roots:
        for cfg in sorted(root.rglob("config.json")):
            run = cfg.parent
            if dest.resolve() in run.resolve().parents:
                continue
            if not (run / "summary.json").exists():
                skipped += 1
                continue
            rel = run.relative_to(root) if len(roots) == 1 else names[root] / run.relative_to(root)
            for name in RUN_FILES:
                if name in ("metrics.jsonl", METRICS_KEPT):
                    continue
                if (run / name).exists():
                    with atomic_path(dest / rel / name) as tmp:
                        tmp.write_bytes((run / name).read_bytes())
            text = RunDir(run).metrics_text()  # kept compressed (the same bytes for the same rows)
            with atomic_path(dest / rel / METRICS_KEPT) as tmp:
                tmp.write_bytes(kept_metrics(text))
            (dest / rel / "metrics.jsonl").unlink(missing_ok=True)  # an older copy, now compressed
            count += 1
    return count, skipped
