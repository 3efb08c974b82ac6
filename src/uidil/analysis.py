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
- policies: :func:`uidil.api.load_policy`, :func:`evaluate_policy` (episodes of the mean or sampled action),
  :func:`clone_error` (how far a run's policy moved from its demonstrations: the mean action's squared error on the
  pairs ``--init-policy bc`` held out, as its ``init/val_mse``).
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
    "clone_error",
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


def clone_error(run: str | Path, checkpoint: str = "latest") -> float:
    """The mean action's squared error (summed over action dimensions, averaged over pairs) of a run's policy
    (``checkpoint``: ``latest`` or ``best``) on the demonstration pairs that ``--init-policy bc`` holds out at the
    run's seed: the quantity its ``init/val_mse`` reports for the clone it started from, so the two say how far
    training moved the policy from what cloning found. The run's training set is built again from its config's
    ``demos`` as the run built it (a path relative to where the run was started: call from there)."""
    import numpy as np
    import torch

    from uidil.algorithms.online import init_split
    from uidil.algorithms.run import validate
    from uidil.api import load_policy
    from uidil.config import TrainConfig
    from uidil.errors import UidError

    cfg = TrainConfig.from_dict(read_config(run))
    if not cfg.demos:
        raise UidError(f"{run} has no demonstrations in its config: nothing to compare its policy with")
    policy = load_policy(open_runs(run), checkpoint)
    if policy.kind != "mlp":
        raise UidError(f"clone_error compares a feed-forward policy's mean action; {run} has a {policy.kind} policy")
    _, demos, _ = validate(cfg)  # the training set as the run built it from its file (mixing, ratio, ...)
    assert demos is not None  # cfg.demos names a file
    _, _, held = init_split(demos, cfg.seed, policy.action_low, policy.action_high)
    if held is None:
        raise UidError(f"{cfg.demos} is too small to hold out pairs ({demos.n} pairs)")
    obs, act = (torch.as_tensor(np.asarray(x, np.float32)) for x in held)
    with torch.no_grad():
        means = torch.stack([net(obs)[0] for net in policy.networks]).mean(0)
    return float(((means - act) ** 2).sum(-1).mean())
