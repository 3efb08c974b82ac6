"""Tables from grouped runs: ``summary.csv`` rows, the paper's Table 2 and Table 3 (t-tests), the
IQM table, each as data first and then as Markdown or LaTeX text."""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uidil.errors import unknown_name
from uidil.reports import paper, stats
from uidil.reports.groups import Group, Grouping, collect, method_order
from uidil.reports.reference import random_return
from uidil.runs import kept_path

#: summary.csv columns, in order (a legacy row's other keys follow them).
COLUMNS = [
    "task",
    "demos",
    "method",
    "seed",
    "steps",
    "env_steps",
    "final_return",
    "return_last100",
    "best_return",
    "last_return",
    "evaluations",
    "group",
    "alpha",
    "correction",
    "grad_penalty",
    "divergence",
    "wail_form",
    "learner",
    "mixing",
    "batch_size",
    "eval_schedule",
    "disc_actions",
    "optimal_share",
    "best_demo_return",
    "normalised_return",
    "steps_per_second",
    "train_seconds",
    "wall_seconds",
    "run",
]
#: Settings copied into summary.csv (empty where the run's method does not read them).
KEY_SETTINGS = [
    "alpha",
    "correction",
    "grad_penalty",
    "divergence",
    "wail_form",
    "learner",
    "mixing",
    "batch_size",
    "eval_schedule",
    "disc_actions",
]

PM = "±"


# ----------------------------------------------------------------------------- summary rows


def run_rows(grouping: Grouping) -> list[dict[str, Any]]:
    """One row per counted finished run (see :data:`COLUMNS`)."""
    rows = []
    for g in grouping.groups:
        for r in g.runs:
            s = r.summary or {}
            final = g.final_value(r)
            rows.append(
                {
                    "task": r.task,
                    "demos": r.demos_name,
                    "method": r.method,
                    "seed": r.seed,
                    "steps": s.get("steps", r.config.get("steps")),
                    # environment steps outside evaluation (training and any setup rollouts; 0 for pure cloning;
                    # empty for a run written before summaries recorded it)
                    "env_steps": s.get("env_steps"),
                    "final_return": r.final_return,
                    "return_last100": r.return_last100,
                    "best_return": r.best_return,
                    "last_return": s.get("last_return"),
                    "evaluations": r.n_evals,
                    "group": g.label,
                    **{k: r.setting(k) for k in KEY_SETTINGS},
                    "optimal_share": r.optimal_share,
                    "best_demo_return": r.best_demo_return,
                    "normalised_return": normalised(final, r.task, r.best_demo_return),
                    "steps_per_second": s.get("steps_per_second"),
                    "train_seconds": s.get("train_seconds"),
                    "wall_seconds": s.get("wall_seconds"),
                    "run": str(kept_path(r.path)),  # a run of a kept archive: its place there
                    # the task's own measures (Nut Assembly: share of episodes reaching the handle, first reach)
                    **{f"task/{k}": v for k, v in (s.get("task_metrics") or {}).items()},
                }
            )
    return rows


#: how the report names a task metric (``eval/task/NAME``; others by their own name)
TASK_METRIC_NAMES = {
    "reached": "episodes reaching the handle",
    "first_reach_step": "step of the first reach (episodes that reach)",
}


def task_metrics_markdown(grouping: Grouping) -> str:
    """A table of the runs' task metrics (summary ``task_metrics``: over the evaluations ``final_return``
    averages), mean +- sample std over seeds per group; "" when no run has any."""
    names = sorted({k for g in grouping.groups for r in g.runs for k in ((r.summary or {}).get("task_metrics") or {})})
    if not names:
        return ""
    head = ["cell", "method", "seeds", *(TASK_METRIC_NAMES.get(n, n) for n in names)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in grouping.groups:
        cells = []
        for n in names:
            vals = [float(v) for r in g.runs if (v := ((r.summary or {}).get("task_metrics") or {}).get(n)) is not None]
            vals = [v for v in vals if math.isfinite(v)]
            if not vals:
                cells.append("-")
                continue
            m, sd, k = stats.mean_std(vals)
            share = n == "reached"  # a share of episodes: shown in percent
            fmt = (lambda x: f"{100 * x:.0f}%") if share else (lambda x: f"{x:.0f}")
            cells.append(fmt(m) + (f" {PM} {fmt(sd)}" if k > 1 else "") + (f" ({k})" if k != g.n_seeds else ""))
        lines.append(f"| {g.task} {g.demos_name} | {g.label} | {g.n_seeds} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def normalised(value: float | None, task: str, best: float | None) -> float | None:
    """Random policy 0, best demonstrator 1; None when either reference is unknown."""
    rnd = random_return(task)
    if value is None or rnd is None or best is None:
        return None
    v = stats.normalise(value, rnd, best)
    return None if math.isnan(v) else v


def csv_text(rows: list[dict[str, Any]]) -> str:
    """CSV text of ``rows``: the :data:`COLUMNS` present (all of them for no rows), then other keys."""
    present = {k for r in rows for k in r}
    names = [c for c in COLUMNS if c in present or not rows] + sorted(present - set(COLUMNS))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=names, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: "" if r.get(k) is None else r.get(k) for k in names})
    return buf.getvalue()


def write_summary_csv(rows: list[dict[str, Any]], path: str | Path) -> None:
    """Write ``rows`` (from :func:`collect_summaries` or :func:`run_rows`) as CSV, atomically."""
    from uidil.runs import atomic_write_text

    atomic_write_text(Path(path), csv_text(rows))


def collect_summaries(root: str | Path) -> list[dict[str, Any]]:
    """One row per finished run under ``root`` (the summary.csv row)."""
    return run_rows(collect(root))


def method_means(rows: list[dict[str, Any]], key: str = "final_return") -> dict[str, tuple[float, float, int]]:
    """method -> (mean, sample std (ddof=1), count) of a column (final returns by default)."""
    by: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        if r.get(key) is not None and r.get(key) != "":
            by[r["method"]].append(float(r[key]))
    return {m: stats.mean_std(v) for m, v in by.items()}


# ----------------------------------------------------------------------------- Table 2 and pairs


def _by_method(groups: list[Group]) -> dict[str, list[Group]]:
    """The groups of each method, in their order."""
    out: dict[str, list[Group]] = {}
    for g in groups:
        out.setdefault(g.method, []).append(g)
    return out


def pairs(groups: list[Group]) -> list[tuple[Group, Group]]:
    """(UID group, backbone group) pairs of one cell. A UID group is paired with the group of its
    backbone (:data:`stats.BACKBONES`) whose settings agree with it on most shared fields."""
    out = []
    by_method = _by_method(groups)
    for g in groups:
        back = stats.BACKBONES.get(g.method)
        cands = [h for h in by_method.get(back, []) if h.cell == g.cell] if back else []
        if not cands:
            continue

        def agreement(h: Group) -> int:
            shared = (set(g.settings) & set(h.settings)) - {"method"}  # noqa: B023 - called in this iteration
            return sum(g.settings[k] == h.settings[k] for k in shared)  # noqa: B023

        out.append((g, max(cands, key=agreement)))  # max keeps the first of equals
    return out


@dataclass
class Entry:
    """One Table 2 cell entry."""

    mean: float
    std: float
    n: int
    measure: str
    paper: tuple[float, float] | None = None
    bold: bool = False


@dataclass
class Table2:
    rows: list[str]
    cells: list[tuple[str, str]]
    entries: dict[tuple[str, tuple[str, str]], Entry] = field(default_factory=dict)

    @property
    def mixed_measures(self) -> bool:
        return len({e.measure for e in self.entries.values()}) > 1


def table2(grouping: Grouping) -> Table2:
    """Rows = group labels, columns = (task, demos) cells; mean +- std over seeds of each run's final
    number; bold marks the better (higher mean) of each UID / backbone pair of a cell."""
    groups = grouping.groups
    method_of = {g.label: g.method for g in groups}
    labels = sorted(method_of, key=lambda lb: (method_order(method_of[lb]), lb))
    t = Table2(labels, grouping.cells())
    for g in groups:
        m, s, n = stats.mean_std(g.final_values())
        smoke = any((r.config or {}).get("preset") == "fast" for r in g.runs)  # the paper's numbers mean nothing there
        t.entries[(g.label, g.cell)] = Entry(
            m, s, n, g.measure, None if smoke else paper.paper_result(g.task, g.demos_name, g.method)
        )
    for cell in t.cells:
        for a, b in pairs([g for g in groups if g.cell == cell]):
            ea, eb = t.entries[(a.label, cell)], t.entries[(b.label, cell)]
            if math.isnan(ea.mean) or math.isnan(eb.mean):
                continue
            if _num(ea.mean) == _num(eb.mean):  # equal as printed (-0 and -0): neither is better
                continue
            (ea if ea.mean >= eb.mean else eb).bold = True
    return t


def cell_name(cell: tuple[str, str]) -> str:
    return f"{cell[0]} {cell[1]}"


def _num(x: float) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.0f}"


def table2_caption(t: Table2) -> str:
    measures = {e.measure for e in t.entries.values()}
    if measures == {"return_last100"}:
        what = "the mean of the last 100 evaluations of each run (the paper's measure)"
    elif measures == {"final_return"}:
        what = (
            "final_return of each run: the mean of its last 10 evaluations, or for an offline method its "
            "final policy's evaluation (some run of every group has fewer than 100 evaluations)"
        )
    else:
        what = (
            "the mean of the last 100 evaluations of each run (the paper's measure); entries marked † use "
            "final_return, because some run of that group has fewer than 100 evaluations: the mean of the "
            "last 10, or for an offline method (BC, BCND, ...) its final policy's evaluation"
        )
    return (
        f"Entries: mean {PM} std ({stats.STD_NAME}) over seeds of {what}; n = seeds. Bold: the better "
        f"of each UID / backbone pair (uid-gail / gail, uid-wail / wail) in a column. In brackets: the "
        f"paper's Table 2 ({paper.PAPER_MEASURE.removeprefix('paper (').rstrip(')')}) where it has the "
        f"method and cell."
    )


#: how a Table 2 entry is written: +-, bold, the dagger, the seed count, the paper's number
MARKDOWN = {"pm": PM, "bold": "**{}**", "dagger": "†", "n": " (n={})", "paper": " [paper {} {} {}]"}
LATEX = {"pm": "$\\pm$", "bold": "\\textbf{{{}}}", "dagger": "$^\\dagger$", "n": " ({})", "paper": " [{} {} {}]"}


def _entry(t: Table2, e, style: dict[str, str]) -> str:
    if e is None:
        return ""
    txt = f"{_num(e.mean)} {style['pm']} {_num(e.std)}"
    txt = style["bold"].format(txt) if e.bold else txt
    txt += style["dagger"] if e.measure == "final_return" and t.mixed_measures else ""
    txt += style["n"].format(e.n)
    if e.paper:
        txt += style["paper"].format(_num(e.paper[0]), style["pm"], _num(e.paper[1]))
    return txt


def table2_markdown(t: Table2) -> str:
    if not t.entries:
        return "No finished runs.\n"
    head = "| group | " + " | ".join(cell_name(c) for c in t.cells) + " |\n"
    head += "|---|" + "---|" * len(t.cells) + "\n"
    body = ""
    for label in t.rows:
        cols = [_entry(t, t.entries.get((label, c)), MARKDOWN) for c in t.cells]
        body += f"| {label} | " + " | ".join(cols) + " |\n"
    return head + body + "\n" + table2_caption(t) + "\n"


def tex_escape(s: str) -> str:
    for a, b in (
        ("\\", r"\textbackslash{}"),
        ("&", r"\&"),
        ("%", r"\%"),
        ("$", r"\$"),
        ("#", r"\#"),
        ("_", r"\_"),
        ("{", r"\{"),
        ("}", r"\}"),
        ("~", r"\textasciitilde{}"),
        ("^", r"\^{}"),
    ):
        s = s.replace(a, b)
    return s


def table2_latex(t: Table2) -> str:
    cols = "l" + "c" * len(t.cells)
    lines = [
        r"\begin{table}[t]",
        r"\centering",
        r"\small",
        rf"\begin{{tabular}}{{{cols}}}",
        r"\toprule",
        "group & " + " & ".join(tex_escape(cell_name(c)) for c in t.cells) + r" \\",
        r"\midrule",
    ]
    for label in t.rows:
        cols_ = [_entry(t, t.entries.get((label, c)), LATEX) for c in t.cells]
        lines.append(tex_escape(label) + " & " + " & ".join(cols_) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}", rf"\caption{{{tex_escape(table2_caption(t))}}}", r"\end{table}"]
    return "\n".join(lines).replace(PM, r"$\pm$").replace("†", r"$^\dagger$") + "\n"


# ----------------------------------------------------------------------------- t-tests (Table 3)


def compare(cell: tuple[str, str], a: Group, b: Group, names: tuple[str, str]) -> dict[str, Any]:
    """One test row of groups ``a`` against ``b`` in ``cell``: means, the paper's test (Student, one-sided: ``a``
    better) and Welch's two-sided test, on each run's final number; keys ``<name>``, ``<name>_mean`` / ``_std`` /
    ``_n`` for ``names`` = (a's, b's)."""
    row: dict[str, Any] = {"task": cell[0], "demos": cell[1]}
    for name, g in zip(names, (a, b), strict=True):
        m, sd, n = stats.mean_std(g.final_values())
        row.update({name: g.label, f"{name}_mean": m, f"{name}_std": sd, f"{name}_n": n})
    row["t"], row["p"] = stats.one_sided_student(a.final_values(), b.final_values())
    row["p_welch"] = stats.welch(a.final_values(), b.final_values())[1]
    return row


def _holm(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    for r, adjusted in zip(rows, stats.holm([r["p_welch"] for r in rows]), strict=True):
        r["p_welch_holm"] = adjusted
    return rows


def ttests(grouping: Grouping) -> list[dict[str, Any]]:
    """Per cell and UID / backbone pair: means, the paper's test (Student, one-sided: UID better), Welch's
    two-sided test, Holm's correction of the Welch p-values over the table's pairs, the paper's p."""
    out = []
    for cell in grouping.cells():
        for a, b in pairs([g for g in grouping.groups if g.cell == cell]):
            row = compare(cell, a, b, ("uid", "backbone"))
            row["paper_p"] = paper.paper_pvalue(cell[0], cell[1], a.method, b.method)
            row["measure"] = (
                "return_last100"
                if a.has_last100 and b.has_last100
                else "mixed"
                if a.has_last100 or b.has_last100
                else "final_return"
            )
            out.append(row)
    return _holm(out)


def versus_tests(grouping: Grouping, against: Sequence[str]) -> list[dict[str, Any]]:
    """``uid report --versus METHOD``: per cell, every group against each group of the methods in ``against``
    (e.g. BC, the baseline a user has to beat): :func:`compare`'s row and Holm's correction of the Welch p-values
    over the table's rows. Raises UidError for a method with no group in the runs."""
    present = sorted({g.method for g in grouping.groups})
    for name in against:
        if name not in present:
            raise unknown_name("method to compare against (--versus)", name, present)
    out = []
    for cell in grouping.cells():
        groups = [g for g in grouping.groups if g.cell == cell]
        by_method = _by_method(groups)
        for ref in (g for name in against for g in by_method.get(name, [])):
            out += [compare(cell, g, ref, ("group", "versus")) for g in groups if g is not ref]
    return _holm(out)


VERSUS_CAPTION = (
    "Each group against the named method's group in the same cell, on each run's final number (as in Table 2); "
    "mean +- sample std (ddof=1). t, p: Student's t-test with equal variances, one-sided (H1: the group better; "
    "the paper's Table 3 test). Welch p: Welch's t-test, two-sided; Holm: the Welch p-values corrected for the "
    "table's rows. '-' where a side has fewer than 2 seeds."
)


def versus_markdown(rows: list[dict[str, Any]]) -> str:
    s = (
        "| cell | group | mean (n) | versus | mean (n) | t | p (one-sided) | Welch p | Holm |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
    )
    for r in rows:
        s += (
            f"| {r['task']} {r['demos']} | {r['group']} | {_num(r['group_mean'])} {PM} {_num(r['group_std'])} "
            f"({r['group_n']}) | {r['versus']} | {_num(r['versus_mean'])} {PM} {_num(r['versus_std'])} "
            f"({r['versus_n']}) | {_t(r['t'])} | {_p(r['p'])} | {_p(r['p_welch'])} | {_p(r['p_welch_holm'])} |\n"
        )
    return s + "\n" + VERSUS_CAPTION + "\n"


def _p(x: float | None) -> str:
    """A p-value: 4 decimals, scientific below 0.0001."""
    if x is None or math.isnan(x):
        return "-"
    return f"{x:.1e}" if x < 1e-4 else f"{x:.4f}"


def _t(x: float | None) -> str:
    return "-" if x is None or math.isnan(x) else f"{x:.2f}"


TTEST_CAPTION = (
    "Tests of each run's final number (as in Table 2), UID against its backbone in the same cell; "
    "mean +- sample std (ddof=1). t, p: the paper's Table 3 test, Student's t-test with equal "
    "variances, one-sided (H1: UID better; scipy.stats.ttest_ind(alternative='greater')). Welch p: "
    "Welch's t-test, two-sided; Holm: the Welch p-values corrected for the table's pairs (Holm's "
    "step-down). '-' where a side has fewer than 2 seeds. Paper p: the paper's Table 3 (UID-GAIL vs "
    "GAIL only)."
)


def ttests_markdown(rows: list[dict[str, Any]]) -> str:
    if not rows:
        return "No UID / backbone pair (uid-gail / gail, uid-wail / wail) in any cell.\n"
    s = (
        "| cell | UID | mean (n) | backbone | mean (n) | t | p (one-sided) | Welch p | Holm | paper p |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    for r in rows:
        s += (
            f"| {r['task']} {r['demos']} | {r['uid']} | {_num(r['uid_mean'])} {PM} {_num(r['uid_std'])} "
            f"({r['uid_n']}) | {r['backbone']} | {_num(r['backbone_mean'])} {PM} {_num(r['backbone_std'])} "
            f"({r['backbone_n']}) | {_t(r['t'])} | {_p(r['p'])} | {_p(r['p_welch'])} | {_p(r['p_welch_holm'])} "
            f"| {_p(r['paper_p'])} |\n"
        )
    return s + "\n" + TTEST_CAPTION + "\n"


def ttests_latex(rows: list[dict[str, Any]]) -> str:
    lines = [
        r"\begin{table}[t]",
        r"\centering",
        r"\small",
        r"\begin{tabular}{llcclcccc}",
        r"\toprule",
        r"cell & UID & mean (n) & backbone & mean (n) & p (one-sided) & Welch p & Holm & paper p \\",
        r"\midrule",
    ]
    for r in rows:
        lines.append(
            f"{tex_escape(r['task'] + ' ' + r['demos'])} & {tex_escape(r['uid'])} & "
            f"{_num(r['uid_mean'])} $\\pm$ {_num(r['uid_std'])} ({r['uid_n']}) & {tex_escape(r['backbone'])} & "
            f"{_num(r['backbone_mean'])} $\\pm$ {_num(r['backbone_std'])} ({r['backbone_n']}) & "
            f"{_p(r['p'])} & {_p(r['p_welch'])} & {_p(r['p_welch_holm'])} & {_p(r['paper_p'])} \\\\"
        )
    lines += [r"\bottomrule", r"\end{tabular}", rf"\caption{{{tex_escape(TTEST_CAPTION)}}}", r"\end{table}"]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- IQM


def iqm_table(grouping: Grouping, reps: int = 2000, seed: int = 0) -> tuple[list[dict[str, Any]], list[str]]:
    """IQM of normalised final returns with 95% stratified-bootstrap CIs: one row per group label,
    pooled over the cells it appears in (the strata), and the notes on what was skipped."""
    notes: list[str] = []
    strata: dict[str, dict[tuple[str, str], list[float]]] = defaultdict(dict)
    skipped_tasks: set[str] = set()
    missing_runs, missing_groups = 0, []
    for g in grouping.groups:
        if random_return(g.task) is None:
            skipped_tasks.add(g.task)
            continue
        vals, missing = [], 0
        for r in g.runs:
            nv = normalised(g.final_value(r), r.task, r.best_demo_return)
            if nv is None:
                missing += 1
            else:
                vals.append(nv)
        if missing:
            missing_runs += missing
            missing_groups.append(f"{g.label} on {cell_name(g.cell)}")
        if vals:
            strata[g.label][g.cell] = vals
    for task in sorted(skipped_tasks):
        notes.append(f"{task}: no random-policy return in uidil.reports.reference, skipped by the IQM")
    if missing_runs:
        shown = "; ".join(missing_groups[:5]) + ("; ..." if len(missing_groups) > 5 else "")
        notes.append(
            f"IQM: {missing_runs} run(s) in {len(missing_groups)} group(s) without the returns of their "
            f"demonstration sources (summary.json demo_sources, or a readable demonstration file) "
            f"skipped: {shown}"
        )
    rows: list[dict[str, Any]] = []
    for label, by_cell in strata.items():
        point, lo, hi = stats.stratified_bootstrap_ci(by_cell, reps=reps, seed=seed)
        rows.append(
            {
                "group": label,
                "cells": ", ".join(cell_name(c) for c in sorted(by_cell)),
                "runs": sum(len(v) for v in by_cell.values()),
                "iqm": point,
                "ci_low": lo,
                "ci_high": hi,
            }
        )
    rows.sort(key=lambda r: -r["iqm"])
    return rows, notes


IQM_CAPTION = (
    "Interquartile mean (mean of the middle 50% of runs) of normalised final returns (random policy 0, "
    "best demonstrator of the run's training set 1; final number as in Table 2), pooled over the cells "
    "a group appears in, with a 95% percentile stratified-bootstrap interval (runs resampled with "
    "replacement within each cell, 2,000 resamples, seed 0; rliable's method)."
)


def iqm_markdown(rows: list[dict[str, Any]], notes: list[str]) -> str:
    s = ""
    if rows:
        s = "| group | cells | runs | IQM | 95% CI |\n|---|---|---|---|---|\n"
        for r in rows:
            s += f"| {r['group']} | {r['cells']} | {r['runs']} | {r['iqm']:.3f} | [{r['ci_low']:.3f}, {r['ci_high']:.3f}] |\n"
        s += "\n" + IQM_CAPTION + "\n"
    else:
        s = "No run could be normalised.\n"
    if notes:
        s += "\n" + "".join(f"- {n}\n" for n in notes)
    return s
