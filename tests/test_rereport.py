"""Every committed report can be remade from its kept runs: `uid report results/NAME/runs` gives the summary.csv
that is committed (each run's numbers; run paths and timings aside). Marked slow: about a minute per report."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "results"
REPORTS = sorted(p.parent.name for p in ROOT.glob("*/runs.tar.xz") if (p.parent / "summary.csv").is_file())
#: the columns that identify a run and the numbers it gives (paths, wall times and speeds vary by machine)
KEY = ("task", "demos", "group", "seed")
NUMBERS = ("final_return", "return_last100", "best_return", "evaluations")


def _rows(path: Path) -> dict[tuple[str, ...], dict[str, str]]:
    with open(path) as f:
        return {tuple(r[k] for k in KEY): r for r in csv.DictReader(f)}


def _same(a: str, b: str) -> bool:
    if a == b:
        return True
    try:
        x, y = float(a), float(b)
    except ValueError:
        return False
    return math.isclose(x, y, rel_tol=1e-5, abs_tol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("name", REPORTS)
def test_a_committed_report_is_remade_from_its_kept_runs(name, tmp_path, monkeypatch):
    from uidil.reports.report import make_report
    from uidil.runs import open_runs

    monkeypatch.setenv("UIDIL_CACHE", str(tmp_path / "cache"))
    make_report([open_runs(ROOT / name / "runs")], tmp_path / "out")
    committed, remade = _rows(ROOT / name / "summary.csv"), _rows(tmp_path / "out" / "summary.csv")
    missing = sorted(set(committed) - set(remade))
    assert not missing, f"{len(missing)} committed rows have no kept run, e.g. {missing[:3]}"
    differ = [(k, c) for k in committed for c in NUMBERS if not _same(committed[k].get(c, ""), remade[k].get(c, ""))]
    assert not differ, f"{len(differ)} numbers differ, e.g. {differ[:3]}"
