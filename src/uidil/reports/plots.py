"""Figures from grouped runs (matplotlib, Agg backend; every image written atomically).

Curves of a group are the mean over its seeds with a +- sample-std (ddof=1) band, drawn only over the
steps that *every* run of the group reached; runs with different evaluation steps (the ``tail``
schedule) are interpolated linearly onto the union of their steps inside that common range.
Groups are independent: a short run in one group never shortens another group's curve.
"""

from __future__ import annotations

import os
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from uidil.reports import stats
from uidil.reports.groups import DEMO_FIELDS, P_DEMO, RETURN_KEY, Group, Grouping, Run, group_runs, load_run


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def compact_png(path: str | Path) -> None:
    """Re-encode a PNG in place with a 256-colour palette (line plots look the same at about a third of the
    bytes: the committed figures stay small)."""
    from PIL import Image  # matplotlib's own dependency

    with Image.open(path) as im:
        im.load()
        small = im.convert("RGB").quantize(256)
    small.save(path, format="PNG", optimize=True)


def save_figure(fig: Any, out: str | Path, dpi: int = 120) -> Path:
    """Save ``fig`` as PNG (:func:`compact_png`) to a temporary name beside ``out``, then rename it over ``out``."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.{os.getpid()}.tmp.png")
    try:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight")
        compact_png(tmp)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
        _plt().close(fig)
    return out


# ----------------------------------------------------------------------------- alignment


def align(series: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Put several (steps, values) series on one grid: the union of their steps between the latest
    first step and the earliest last step (the range every series covers), values interpolated
    linearly. Returns (grid, array of shape (series, grid)); empty arrays for no overlap."""
    series = [(np.asarray(s, float), np.asarray(v, float)) for s, v in series if len(s)]
    if not series:
        return np.zeros(0), np.zeros((0, 0))
    lo = max(s[0] for s, _ in series)
    hi = min(s[-1] for s, _ in series)
    if lo > hi:
        return np.zeros(0), np.zeros((len(series), 0))
    grid = np.unique(np.concatenate([s[(s >= lo) & (s <= hi)] for s, _ in series]))
    return grid, np.stack([np.interp(grid, s, v) for s, v in series])


def summarise(grid: np.ndarray, ys: np.ndarray) -> dict[str, Any]:
    std = ys.std(0, ddof=stats.DDOF) if len(ys) > stats.DDOF else np.zeros(ys.shape[1])
    return {"steps": grid, "mean": ys.mean(0), "std": std, "min": ys.min(0), "max": ys.max(0), "n": int(ys.shape[0])}


def _offline(method: str) -> bool:
    from uidil.algorithms.methods import get_method
    from uidil.errors import UidError

    try:
        return get_method(method).offline
    except UidError:
        return False


def group_curve(group: Group, key: str = RETURN_KEY) -> dict[str, Any] | None:
    """Mean, sample std (ddof=1), min and max over the group's seeds of metric ``key`` over steps.
    ``offline``: the group's method trains without interaction (its steps are gradient steps)."""
    series = [r.series(key) if key != RETURN_KEY else r.evals for r in group.runs]
    grid, ys = align(series)
    if grid.size == 0:
        return None
    out = {**summarise(grid, ys), "offline": all(_offline(r.method) for r in group.runs)}
    if out["offline"]:  # each seed's final return, as its summary records it (Run.final_return)
        out["per_seed_final"] = np.array(
            [r.final_return if r.final_return is not None else np.nan for r in group.runs], float
        )
    return out


def cell_curves(groups: list[Group], key: str = RETURN_KEY) -> dict[str, dict[str, Any]]:
    """label -> :func:`group_curve` for the groups given (those without evaluations left out)."""
    out = {}
    for g in groups:
        c = group_curve(g, key)
        if c is not None:
            out[g.label] = c
    return out


def _wrap(label: str, width: int = 60) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(label, width, subsequent_indent="  ")) or label


def _legend(ax: Any) -> None:
    """A legend outside the axes, on the right (long group labels wrapped)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)


def _band(ax: Any, c: dict[str, Any], label: str) -> None:
    (line,) = ax.plot(c["steps"], c["mean"], label=_wrap(label), marker="o" if len(c["steps"]) == 1 else None)
    if c["n"] > 1:
        ax.fill_between(c["steps"], c["mean"] - c["std"], c["mean"] + c["std"], alpha=0.2, color=line.get_color())


def _seeds(n: int) -> str:
    return f"{n} seed{'s' if n != 1 else ''}"


def offline_levels(curves: dict[str, dict[str, Any]]) -> dict[str, tuple[float, float, float, float]]:
    """label -> (first step, last step, level, spread) for each offline curve, where online curves are
    present: the mean and sample std (ddof=1) over seeds of each seed's final return, spanning the online
    curves' steps."""
    online = [c for c in curves.values() if not c.get("offline")]
    if not online:
        return {}
    lo = float(min(c["steps"][0] for c in online))
    hi = float(max(c["steps"][-1] for c in online))
    out = {}
    for label, c in curves.items():
        if c.get("offline"):
            finals = c["per_seed_final"][~np.isnan(c["per_seed_final"])]
            spread = float(finals.std(ddof=stats.DDOF)) if finals.size > stats.DDOF else 0.0
            out[label] = (lo, hi, float(finals.mean()), spread)
    return out


def plot_curves(
    curves: dict[str, dict[str, Any]],
    out: str | Path,
    title: str = "",
    ylabel: str = "evaluation return (mean action)",
    references: list[tuple[str, float]] | tuple = (),
) -> Path:
    """One line per curve (mean over seeds), shaded +- sample std (ddof=1) over seeds. Where online curves
    are present, an offline method's (behavioural cloning: its steps are gradient steps, not
    environment steps) is drawn as a dashed level at its seeds' mean final return, across the online
    curves' range. ``references``: (name, return) levels drawn as thin grey dashed lines, labelled at
    the right (the demonstrators' returns)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for name, level in references:
        ax.axhline(level, color="0.55", linewidth=0.8, linestyle=(0, (4, 3)), zorder=0)
        ax.annotate(
            f"{name} {level:.0f}",
            xy=(0.01, level),
            xycoords=("axes fraction", "data"),
            xytext=(0, 2),
            textcoords="offset points",
            fontsize=7,
            color="0.4",
            va="bottom",
        )
    if len(curves) > 10:  # matplotlib's default cycle repeats after 10 colours
        ax.set_prop_cycle(color=[plt.get_cmap("tab20")(i) for i in range(20)])
    levels = offline_levels(curves)
    for label, c in curves.items():
        if label in levels:
            lo, hi, level, spread = levels[label]
            (line,) = ax.plot(
                [lo, hi],
                [level, level],
                linestyle="--",
                label=_wrap(f"{label} (offline, final return, {_seeds(c['n'])})"),
            )
            if c["n"] > 1:
                ax.fill_between([lo, hi], level - spread, level + spread, alpha=0.12, color=line.get_color())
            continue
        _band(ax, c, f"{label} ({_seeds(c['n'])})")
    ax.set_xlabel("environment steps")
    ax.set_ylabel(ylabel)
    several = any(c["n"] > 1 for c in curves.values()) if isinstance(curves, dict) else True
    what = f"mean over seeds, band: +- std ({stats.STD_NAME})" if several else "one seed per curve: no band"
    ax.set_title(title + ("\n" if title else "") + what, fontsize=9)
    ax.grid(alpha=0.3)
    _legend(ax)
    return save_figure(fig, out)


def plot_learning_curves(
    run_dirs: list[Path],
    out: str | Path,
    title: str = "",
    key: str = RETURN_KEY,
    references: list[tuple[str, float]] | tuple = (),
) -> Path:
    """Learning curves of the finished runs among ``run_dirs``: one line per group of seeds (``references``:
    levels such as the demonstrators' returns, :func:`plot_curves`)."""
    grouping = group_runs([load_run(Path(d)) for d in run_dirs])
    multi = len(grouping.cells()) > 1
    curves = {}
    for g in grouping.groups:
        c = group_curve(g, key)
        if c is not None:
            curves[f"{g.label}, {g.task} {g.demos_name}" if multi else g.label] = c
    return plot_curves(curves, out, title, references=references)


# ----------------------------------------------------------------------------- Figure 3


def verdict_series(run: Run) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None:
    """(steps, accuracy on the optimal source = p_demo of it) and (steps, accuracy on the others =
    1 - mean p_demo over them), or None when the run logs no verdicts or its optimal source is unknown."""
    opt = run.optimal_source
    sources = run.p_demo_sources()
    if opt is None or opt not in sources:
        return None
    others = [s for s in sources if s != opt]
    rows = sorted(
        (r for r in run.metrics if r.get(P_DEMO + opt) is not None and r.get("step") is not None),
        key=lambda r: r["step"],
    )
    steps = np.array([float(r["step"]) for r in rows])
    acc_opt = np.array([float(r[P_DEMO + opt]) for r in rows])
    rows_n = [r for r in rows if others and all(r.get(P_DEMO + s) is not None for s in others)]
    steps_n = np.array([float(r["step"]) for r in rows_n])
    acc_non = np.array([1 - float(np.mean([r[P_DEMO + s] for s in others])) for r in rows_n])
    return (steps, acc_opt), (steps_n, acc_non)


def figure3_data(grouping: Grouping) -> tuple[dict[tuple[str, str], dict[str, dict[str, Any]]], list[str]]:
    """cell -> label -> {"optimal": curve, "non_optimal": curve} for every group whose runs log
    discriminator verdicts per source; and notes on what was left out."""
    data: dict[tuple[str, str], dict[str, dict[str, Any]]] = defaultdict(dict)
    notes, missing = [], 0
    for g in grouping.groups:
        if not any(r.p_demo_sources() for r in g.runs):
            continue
        got = [verdict_series(r) for r in g.runs]
        ok = [x for x in got if x is not None]
        missing += len(got) - len(ok)
        if not ok:
            continue
        entry = {}
        grid, ys = align([o for o, _ in ok])
        if grid.size:
            entry["optimal"] = summarise(grid, ys)
        grid, ys = align([n for _, n in ok if len(n[0])])
        if grid.size:
            entry["non_optimal"] = summarise(grid, ys)
        if entry:
            data[g.cell][g.label] = entry
    if missing:
        notes.append(
            f"figure 3: {missing} run(s) that log discriminator verdicts were left out: their optimal "
            f"source is unknown (no demo_sources in summary.json and no readable demonstration file) or "
            f"not among the logged sources"
        )
    return dict(data), notes


def figure3_markdown(data: dict[tuple[str, str], dict[str, dict[str, Any]]], tail: float = 0.1) -> str:
    """Figure 3 at the end of training, as a table: per cell and group, the discriminator's accuracy
    on the optimal source (share called "demonstration") and on the others (share called "agent"),
    each the mean of the seed-mean curve over the last ``tail`` of its steps, +- the mean std there."""

    def end(curve: dict[str, Any] | None) -> str:
        if curve is None or not len(curve["steps"]):
            return "-"
        steps = np.asarray(curve["steps"], dtype=float)
        keep = steps >= steps[-1] - tail * (steps[-1] - steps[0])
        return f"{float(np.mean(curve['mean'][keep])):.2f} +- {float(np.mean(curve['std'][keep])):.2f}"

    out = (
        f"Discriminator accuracy at the end of training (mean of the seed-mean curve over the last "
        f"{tail:.0%} of the steps, +- the std over seeds there):\n\n"
        "| task | demos | group | seeds | optimal: called demonstration | non-optimal: called agent |\n"
        "|---|---|---|---|---|---|\n"
    )
    for cell in sorted(data):
        for label, entry in data[cell].items():
            n = max(int(entry[k]["n"]) for k in entry)
            out += (
                f"| {cell[0]} | {cell[1]} | {label} | {n} | {end(entry.get('optimal'))} | "
                f"{end(entry.get('non_optimal'))} |\n"
            )
    return out


def plot_figure3(data: dict[tuple[str, str], dict[str, dict[str, Any]]], out: str | Path, title: str = "") -> Path:
    """Rows = cells; left: share of the optimal source's pairs called "demonstration"; right: share of
    the other sources' pairs called "agent"; mean over seeds, +- std band."""
    plt = _plt()
    cells = sorted(data)
    fig, axes = plt.subplots(len(cells), 2, figsize=(11, 3.4 * len(cells)), squeeze=False)
    for row, cell in zip(axes, cells):
        for label, entry in data[cell].items():
            for ax, part in zip(row, ("optimal", "non_optimal")):
                if part in entry:
                    _band(ax, entry[part], f"{label} ({_seeds(entry[part]['n'])})")
        row[0].set_title(f"{cell[0]} {cell[1]}\noptimal demonstrations: share called demonstration", fontsize=9)
        row[1].set_title(f"{cell[0]} {cell[1]}\nnon-optimal demonstrations: share called agent", fontsize=9)
        for ax in row:
            ax.set_ylim(-0.02, 1.02)
            ax.set_xlabel("environment steps")
            ax.grid(alpha=0.3)
        _legend(row[1])
        row[0].set_ylabel("discriminator accuracy")
    fig.suptitle((title + ": " if title else "") + "discriminator verdicts (mean over seeds, band +- std)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out)


# ----------------------------------------------------------------------------- Figure 1


def figure1_data(grouping: Grouping) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """task -> line label -> points sorted by optimal share: {"share", "mean", "std", "n", "group"}.
    A line is one method's variant (UID: one per alpha) whatever its demonstration set; each point is
    one group (one training set). Only tasks whose runs span 2 or more optimal shares are kept."""

    out: dict[str, dict[str, list[dict[str, Any]]]] = {}
    by_task: dict[str, list[Group]] = defaultdict(list)
    for g in grouping.groups:
        by_task[g.task].append(g)
    for task, groups in by_task.items():
        points: list[tuple[dict[str, Any], dict[str, Any]]] = []
        for g in groups:
            shares = [r.optimal_share for r in g.runs if r.optimal_share is not None]
            if not shares:
                continue
            ident = {k: v for k, v in g.settings.items() if k not in DEMO_FIELDS and k != "task"}
            m, s, n = stats.mean_std(g.final_values())
            points.append((ident, {"share": float(np.mean(shares)), "mean": m, "std": s, "n": n, "group": g.label}))
        if len({round(p["share"], 4) for _, p in points}) < 2:
            continue
        lines: dict[str, list[dict[str, Any]]] = defaultdict(list)
        for label, p in zip(_line_labels([i for i, _ in points]), (p for _, p in points)):
            lines[label].append(p)
        out[task] = {k: sorted(v, key=lambda p: p["share"]) for k, v in lines.items()}
    return out


def _line_labels(idents: list[dict[str, Any]]) -> list[str]:
    """Method, alpha for UID methods, plus the settings that differ between lines of one method."""
    from uidil.reports.groups import format_value, varying_fields

    by_method: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for i in idents:
        by_method[i["method"]].append(i)
    vary = {m: varying_fields(v, ignore={"method"}) for m, v in by_method.items()}
    labels = []
    for i in idents:
        names = list(vary[i["method"]])
        if i["method"].startswith("uid") and "alpha" in i and "alpha" not in names:
            names = ["alpha"] + names
        parts = [f"{n}={format_value(n, i.get(n, '-'))}" for n in names]
        labels.append(i["method"] + (f" ({', '.join(parts)})" if parts else ""))
    return labels


def plot_figure1(data: dict[str, dict[str, list[dict[str, Any]]]], out: str | Path, title: str = "") -> Path:
    """Return against the optimal share of the training set, one panel per task, one line per
    method variant, error bars +- sample std (ddof=1) over seeds."""
    plt = _plt()
    tasks = sorted(data)
    fig, axes = plt.subplots(1, len(tasks), figsize=(6 * len(tasks), 4.2), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        for label, pts in sorted(data[task].items()):
            x = [100 * p["share"] for p in pts]
            ax.errorbar(
                x, [p["mean"] for p in pts], yerr=[p["std"] for p in pts], marker="o", capsize=3, label=_wrap(label)
            )
        ax.set_xlabel("optimal share of the training set (%)")
        ax.set_ylabel("return as in Table 2 (mean over seeds, +- std)")
        ax.set_title(task, fontsize=10)
        ax.grid(alpha=0.3)
        _legend(ax)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out)


# ----------------------------------------------------------------------------- IQM


def plot_iqm(rows: list[dict[str, Any]], out: str | Path, title: str = "") -> Path:
    """IQM of normalised returns per group with its 95% bootstrap interval."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 0.5 + 0.4 * max(len(rows), 1)))
    ys = np.arange(len(rows))[::-1]
    iqms = np.array([r["iqm"] for r in rows])
    err = np.array([[r["iqm"] - r["ci_low"] for r in rows], [r["ci_high"] - r["iqm"] for r in rows]])
    ax.errorbar(iqms, ys, xerr=err if rows else None, fmt="o", capsize=3)
    ax.set_yticks(ys, [r["group"] for r in rows], fontsize=7)
    ax.axvline(0, color="grey", lw=0.8)
    ax.axvline(1, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("IQM of normalised return (0 random, 1 best demonstrator), 95% CI")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    return save_figure(fig, out)


# ----------------------------------------------------------------------------- per-source verdicts


def plot_source_verdicts(
    run_dirs: list[Path], out: str | Path, title: str = "", prefix: str = "disc/D_mean/"
) -> Path | None:
    """The discriminator's mean output D(s, a) on each demonstration source during training, one panel
    per group of seeds, averaged over seeds (the paper's Figure 3 signal: a UID discriminator should
    rate the optimal source as "demonstration" and the others as "agent"). ``prefix="disc/p_demo/"``
    plots the share of pairs with D > 0.5 instead; note that UID's D settles at 1 - alpha everywhere
    once the agent matches the demonstrations (Theorem 2), below 0.5 for alpha = 0.7."""
    plt = _plt()
    grouping = group_runs([load_run(Path(d)) for d in run_dirs])
    # unfinished runs get a panel each (any run folder with verdicts is plotted)
    groups = list(grouping.groups) + [
        Group(r.settings, [r], label=f"{r.method} (unfinished)") for r in grouping.unfinished
    ]
    panels = []
    for g in groups:
        sources: dict[str, None] = {}
        for r in g.runs:
            for row in r.metrics:
                for k in row:
                    if k.startswith(prefix):
                        sources[k[len(prefix) :]] = None
        if sources:
            panels.append((g, list(sources)))
    if not panels:
        return None
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.6), squeeze=False, sharey=True)
    for ax, (g, names) in zip(axes[0], panels):
        for src in sorted(names):
            grid, ys = align([r.series(prefix + src) for r in g.runs])
            if grid.size:
                ax.plot(grid, ys.mean(0), label=src)
        ax.set_title(f"{g.label} ({_seeds(g.n_seeds)})", fontsize=8)
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("mean D(s, a)" if "D_mean" in prefix else "share with D > 0.5")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, out)
