"""What an analysis script may use: reading finished runs and kept-run archives, the statistics the reports use, and
evaluating a policy. The scripts under ``results/`` import from here (and ``uidil.api``), not from uidil's
internals, so that the internals can move without breaking a study's analysis (issue 39).

- runs: :func:`open_runs` (a folder, or a place inside a report's ``runs.tar.xz``), :func:`read_metrics`,
  :func:`read_summary`, :func:`read_config` of one run folder, :func:`collect_runs` (runs grouped as ``uid report``
  groups them), :func:`keep_runs` (what ``uid report --keep-runs`` keeps of runs, merged into ``OUT/runs.tar.xz``),
  :data:`P_DEMO` (the prefix of the discriminator's per-source verdicts in a run's metrics) and
  :func:`source_return` (a summary's source entry's mean return), :func:`selection_candidates` (a bc-select run's
  candidates, their criterion and selection-rollout returns, and its choice);
- statistics: :func:`mean_std` (sample std, ddof 1), :func:`welch` (Welch's t-test, one- or two-sided),
  :func:`ttest` (Student's, equal variances, as the paper's Table 3), :func:`holm` (Holm's step-down correction);
- policies: :func:`uidil.api.load_policy`, :func:`evaluate_policy` (episodes of the mean or sampled action).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

from uidil.evaluate import evaluate_policy
from uidil.reports.groups import P_DEMO, Grouping, source_return
from uidil.reports.groups import collect as _collect
from uidil.reports.stats import holm, mean_std, ttest, welch
from uidil.runs import RunDir, open_runs

__all__ = [
    "P_DEMO",
    "Selection",
    "collect_runs",
    "evaluate_policy",
    "holm",
    "keep_runs",
    "mean_std",
    "open_runs",
    "read_config",
    "read_metrics",
    "read_summary",
    "selection_candidates",
    "source_return",
    "ttest",
    "welch",
]


def read_metrics(run: str | Path) -> list[dict[str, Any]]:
    """A run folder's metrics rows (``metrics.jsonl``, or a kept run's ``metrics.jsonl.xz``), in order."""
    return RunDir(open_runs(run)).read_metrics()


def read_summary(run: str | Path) -> dict[str, Any]:
    """A finished run's ``summary.json``."""
    return json.loads((open_runs(run) / "summary.json").read_text())


def read_config(run: str | Path) -> dict[str, Any]:
    """A run's ``config.json`` (every setting it was started with)."""
    return json.loads((open_runs(run) / "config.json").read_text())


class Selection(NamedTuple):
    """A bc-select run's choice: its candidates' ``names``, ``criterion`` (the lowest is chosen) and
    selection-rollout mean ``returns``, the ``chosen`` index and the mean ensemble of all its clones' return
    (``all_ensemble``; None in runs before commit 188c1fd logged it)."""

    names: list[str]
    criterion: list[float]
    returns: list[float]
    chosen: int
    all_ensemble: float | None


def selection_candidates(run: str | Path) -> Selection | None:
    """A finished bc-select run's :class:`Selection`, from its last metrics row; None while it has not chosen."""
    rows = read_metrics(run)
    if not rows or "select/chosen" not in rows[-1]:
        return None
    last = rows[-1]
    names = [
        k[len("select/") : -len("/criterion")]
        for k in last
        if k.startswith("select/") and k.endswith("/criterion") and k != "select/criterion"
    ]
    ens = last.get("select/all-ensemble/return")
    return Selection(
        names,
        [float(last[f"select/{n}/criterion"]) for n in names],
        [float(last[f"select/{n}/return"]) for n in names],
        int(last["select/chosen"]),
        None if ens is None else float(ens),
    )


def collect_runs(roots: list[str | Path] | str | Path) -> Grouping:
    """The finished runs under ``roots`` grouped as ``uid report`` groups them (``.groups``, each with ``.runs``)."""
    return _collect([open_runs(r) for r in ([roots] if isinstance(roots, (str, Path)) else roots)])


def keep_runs(roots: list[Path], runs: Path) -> tuple[int, int]:
    """Keep the small files of every finished run under ``roots`` in ``runs``' archive (``runs`` = ``OUT/runs``:
    ``OUT/runs.tar.xz``, merged with what it holds), as ``uid report --keep-runs`` does; returns (kept, unfinished
    runs skipped)."""
    from uidil.reports.cli import copy_run_files

    return copy_run_files(roots, runs)
