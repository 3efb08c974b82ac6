"""``uid report``: many run folders -> the paper's tables and figures in one folder.

:func:`make_report` finds every run folder under the roots, groups the finished ones by every
setting but the seed (:mod:`uidil.reports.groups`) and writes ``summary.csv``, ``table2.md`` /
``.tex``, ``ttests.md`` / ``.tex``, ``curves/<task>-<demos>.png``, ``figure1.png`` / ``.md`` (when
the runs span 2+ optimal shares), ``figure3.png`` / ``.md`` (when runs log per-source verdicts),
``iqm.md`` / ``.png`` and a ``report.md`` holding it all (a README.md of the folder, if any, is left alone). Every file is written atomically.
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

from uidil.errors import UidError
from uidil.reports import plots, tables
from uidil.reports.groups import Grouping, collect, find_run_dirs
from uidil.reports.reference import RANDOM_RETURNS_COMMAND
from uidil.reports.stats import mean_std
from uidil.runs import atomic_write_text


def file_part(text: str) -> str:
    """A file-name-safe form of a task or demonstration-set name (``1:3`` -> ``1-3``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-") or "none"


def _fmt(x: float | None, digits: int = 1) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def figure1_markdown(data: dict[str, dict[str, list[dict[str, Any]]]]) -> str:
    s = (
        "The number Table 2 reports (the mean of the last 100 evaluations; the final return for a group whose runs have fewer "
        "than 100 evaluations, such as offline ones) against the optimal share of the training set (transitions of the "
        "best demonstrator / all transitions), mean +- sample std (ddof=1) over seeds, one point per group.\n\n"
    )
    for task in sorted(data):
        s += f"### {task}\n\n| line | optimal share | mean +- std | seeds | group |\n|---|---|---|---|---|\n"
        for label, pts in sorted(data[task].items()):
            for p in pts:
                s += (
                    f"| {label} | {100 * p['share']:.1f}% | {_fmt(p['mean'], 0)} ± {_fmt(p['std'], 0)} | {p['n']} | "
                    f"{p['group']} |\n"
                )
        s += "\n"
    return s


def make_report(roots: list[Path], out: Path, title: str = "", versus: Sequence[str] = ()) -> dict[str, Any]:
    """Write the report of every run folder under ``roots`` into ``out``; returns what was written:
    ``files`` (paths), ``groups`` (label, cell, seeds, mean, std, measure, runs), ``unfinished``,
    ``failed``, ``warnings``, ``notes``, ``curves`` (per cell and label, the step range drawn),
    ``ttests``, ``versus``, ``iqm``, ``figure1`` / ``figure3`` (path or None). ``versus``: methods every group is
    tested against (``versus.md``). Raises UidError when a root does not exist, no run folder is found or a
    ``versus`` method has no runs."""
    roots = [Path(r) for r in ([roots] if isinstance(roots, (str, Path)) else roots)]
    if not roots:
        raise UidError("give at least one folder holding run folders")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UidError(f"--out {out} is a file, not a folder: give a folder for the report (e.g. --out report)")
    dirs = find_run_dirs(roots)
    if not dirs:
        raise UidError(f"no run folders (folders holding config.json) under {', '.join(map(str, roots))}")
    grouping = collect(roots)
    vs = tables.versus_tests(grouping, list(versus)) if versus else []  # a bad name fails before anything is written
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UidError(f"cannot make the report folder {out}: {exc.strerror or exc}; choose another --out") from None
    if not os.access(out, os.W_OK):  # a read-only file system or folder: refused before any file is written
        raise UidError(f"cannot write into the report folder {out}: it is read-only; choose another --out")
    files: list[Path] = []
    notes: list[str] = []

    def write(name: str, text: str) -> Path:
        p = out / name
        atomic_write_text(p, text)
        files.append(p)
        return p

    rows = tables.run_rows(grouping)
    write("summary.csv", tables.csv_text(rows))

    t2 = tables.table2(grouping)
    t2_md = tables.table2_markdown(t2)
    write("table2.md", f"# Table 2{': ' + title if title else ''}\n\n" + t2_md)
    write("table2.tex", tables.table2_latex(t2))

    tt = tables.ttests(grouping)
    tt_md = tables.ttests_markdown(tt)
    write("ttests.md", "# t-tests: UID vs its backbone (Table 3)\n\n" + tt_md)
    write("ttests.tex", tables.ttests_latex(tt))

    vs_md = ""
    if versus:
        vs_md = tables.versus_markdown(vs)
        write("versus.md", f"# t-tests: every group against {', '.join(versus)}\n\n" + vs_md)

    # learning curves, one image per cell
    curves_info: dict[str, dict[str, Any]] = {}
    curve_files = []
    for cell in grouping.cells():
        groups = [g for g in grouping.groups if g.cell == cell]
        curves = plots.cell_curves(groups)
        name = f"curves/{file_part(cell[0])}-{file_part(cell[1])}.png"
        p = plots.plot_curves(curves, out / name, title=f"{title + ': ' if title else ''}{cell[0]}, {cell[1]}")
        files.append(p)
        curve_files.append((cell, name))
        curves_info[f"{cell[0]} {cell[1]}"] = {
            label: {
                "first_step": float(c["steps"][0]),
                "last_step": float(c["steps"][-1]),
                "points": len(c["steps"]),
                "seeds": c["n"],
            }
            for label, c in curves.items()
        }

    # figure 1: return against the optimal share
    f1 = plots.figure1_data(grouping)
    figure1 = None
    if f1:
        figure1 = plots.plot_figure1(f1, out / "figure1.png", title=title)
        files.append(figure1)
        f1_md = figure1_markdown(f1)
        write("figure1.md", "# Figure 1: return against the optimal share\n\n" + f1_md + "![](figure1.png)\n")
    else:
        f1_md = ""
        notes.append(
            "figure 1 skipped: no task's runs span 2 or more optimal shares of the training set "
            "(from summary.json demo_sources, or the demonstration file)"
        )

    # figure 3: the discriminator's verdicts
    f3, f3_notes = plots.figure3_data(grouping)
    notes += f3_notes
    figure3 = None
    f3_md = ""
    if f3:
        figure3 = plots.plot_figure3(f3, out / "figure3.png", title=title)
        files.append(figure3)
        f3_md = plots.figure3_markdown(f3)
        write(
            "figure3.md",
            "# Figure 3: the discriminator's verdicts on the hidden sources\n\n" + f3_md + "\n![](figure3.png)\n",
        )
    else:
        notes.append("figure 3 skipped: no run logs disc/p_demo/<source> with a known optimal source")

    # IQM
    iqm_rows, iqm_notes = tables.iqm_table(grouping)
    notes += iqm_notes
    iqm_md = tables.iqm_markdown(iqm_rows, iqm_notes)
    write(
        "iqm.md",
        "# IQM of normalised returns\n\n"
        + iqm_md
        + f"\nRandom-policy returns: `uidil.reports.reference` (`{RANDOM_RETURNS_COMMAND}`).\n",
    )
    iqm_png = None
    if iqm_rows:
        iqm_png = plots.plot_iqm(iqm_rows, out / "iqm.png", title=title)
        files.append(iqm_png)

    groups_info = []
    for g in grouping.groups:
        m, s, n = mean_std(g.final_values())
        groups_info.append(
            {
                "label": g.label,
                "task": g.task,
                "demos": g.demos_name,
                "method": g.method,
                "seeds": g.seeds,
                "n_seeds": g.n_seeds,
                "mean": m,
                "std": s,
                "measure": g.measure,
                "final_return": mean_std([r.final_return for r in g.runs if r.final_return is not None]),
                # how many evaluations each run's final_return averages (1: an offline run's final policy)
                "final_window": sorted(
                    {
                        1 if r.offline else min(int((r.summary or {}).get("final_window") or 10), r.n_evals)
                        for r in g.runs
                    }
                ),
                # has_last100: every run has a return_last100
                "return_last100": mean_std([cast(float, r.return_last100) for r in g.runs]) if g.has_last100 else None,
                "runs": [str(r.path) for r in g.runs],
                "settings": g.settings,
            }
        )
    readme = _readme(
        title, grouping, t2_md, tt_md, iqm_md, iqm_png is not None, curve_files, f1_md, f3_md, notes, vs_md
    )
    task_md = tables.task_metrics_markdown(grouping)
    if task_md:  # the task's own measures beside the return (Nut Assembly: episodes reaching the handle)
        note = "Over the evaluations each run's final return averages (an offline run: its final policy's episodes)."
        write("task.md", "# Task metrics\n\n" + task_md + "\n" + note + "\n")
        readme += "\n## Task metrics\n\n" + task_md + "\n" + note + "\n"
    write("report.md", readme)
    return {
        "out": str(out),
        "files": [str(p) for p in files],
        "runs": len(grouping.runs),
        "groups": groups_info,
        "unfinished": [str(r.path) for r in grouping.unfinished],
        "failed": [{"run": str(r.path), "error": r.error} for r in grouping.failed],
        "duplicates": [[str(a.path), str(b.path)] for a, b in grouping.duplicates],
        "warnings": list(grouping.warnings),
        "notes": notes,
        "curves": curves_info,
        "ttests": tt,
        "versus": vs,
        "iqm": iqm_rows,
        "figure1": str(figure1) if figure1 else None,
        "figure3": str(figure3) if figure3 else None,
    }


def _progress(path: Path) -> str:
    """``, step S of N, last heartbeat H ago`` from a run's progress.json, when it has one."""
    try:
        beat = json.loads((Path(path) / "progress.json").read_text())
        age = max(0.0, time.time() - float(beat["time"]))
        ago = f"{age:.0f} s" if age < 120 else f"{age / 60:.0f} min" if age < 7200 else f"{age / 3600:.1f} h"
        return f", step {int(beat['step']):,} of {int(beat['steps']):,}, last heartbeat {ago} ago"
    except (OSError, ValueError, KeyError, TypeError):
        return ""


def _readme(
    title: str,
    grouping: Grouping,
    t2_md: str,
    tt_md: str,
    iqm_md: str,
    iqm_png: bool,
    curve_files: list[tuple[tuple[str, str], str]],
    f1_md: str,
    f3_md: str,
    notes: list[str],
    vs_md: str = "",
) -> str:
    n_runs = len(grouping.runs)
    s = f"# {title or 'Report'}\n\n"
    s += (
        f"{n_runs} finished run{'s' if n_runs != 1 else ''} in {len(grouping.groups)} group"
        f"{'s' if len(grouping.groups) != 1 else ''} (a group: runs equal in every setting but the seed); "
        f"{len(grouping.unfinished)} unfinished, {len(grouping.failed)} failed. "
        f"One row per run: [summary.csv](summary.csv).\n\n"
    )
    s += "## Groups\n\n| group | task | demos | seeds | runs |\n|---|---|---|---|---|\n"
    for g in grouping.groups:
        s += f"| {g.label} | {g.task} | {g.demos_name} | {g.n_seeds} ({', '.join(map(str, g.seeds))}) | {len(g.runs)} |\n"
    s += "\n## Table 2\n\n" + t2_md + "\n(LaTeX: [table2.tex](table2.tex))\n"
    s += "\n## t-tests (Table 3)\n\n" + tt_md + "\n(LaTeX: [ttests.tex](ttests.tex))\n"
    if vs_md:
        s += "\n## t-tests against a baseline (--versus)\n\n" + vs_md
    s += "\n## IQM\n\n" + iqm_md + ("\n![IQM](iqm.png)\n" if iqm_png else "")
    s += (
        "\n## Learning curves\n\nMean evaluation return over seeds, band +- sample std (ddof=1), drawn over the steps "
        "every run of the group reached (runs with different evaluation steps interpolated onto the union of "
        "their steps).\n\n"
    )
    for cell, name in curve_files:
        s += f"- [{cell[0]} {cell[1]}]({name})\n"
    for cell, name in curve_files:
        s += f"\n![{cell[0]} {cell[1]}]({name})\n"
    if f1_md:
        s += "\n## Figure 1\n\n" + f1_md + "![Figure 1](figure1.png)\n"
    if f3_md:
        s += (
            "\n## Figure 3\n\nDiscriminator accuracy during training: on the optimal source, the share of its "
            "pairs called demonstration (disc/p_demo/<optimal>); on the others, 1 - the mean share called "
            "demonstration. Mean over seeds, band +- std.\n\n![Figure 3](figure3.png)\n\n" + f3_md
        )
    if grouping.unfinished or grouping.failed:
        s += "\n## Unfinished and failed runs (not in the tables)\n\n"
        for r in grouping.unfinished:
            n = r.n_evals
            s += (
                f"- unfinished: `{r.path}` ({r.method}, {r.task}, seed {r.seed}; {n} evaluation{'s' if n != 1 else ''}"
                f"{_progress(r.path)})\n"
            )
        for r in grouping.failed:
            s += f"- failed: `{r.path}`: {r.error}\n"
    if grouping.warnings or notes:
        s += "\n## Warnings and notes\n\n" + "".join(f"- {w}\n" for w in grouping.warnings + notes)
    return s
