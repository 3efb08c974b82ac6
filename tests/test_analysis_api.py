"""The scripts under results/ reach uidil through its public surface (``uidil``, ``uidil.api``, ``uidil.analysis``),
so that internals can move without breaking a study's analysis (issue 39 item 4); the few that study an internal
on purpose are listed here with why."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PUBLIC = {"uidil", "uidil.api", "uidil.analysis"}
#: scripts that measure an internal piece itself (a trainer's reward, a collector's noise model, a replay), with why
INTERNAL_ON_PURPOSE = {
    "results/shipped-demos/calibrate.py": "collects D1/D2 candidates with the collector's own noise models",
    "results/table2-baselines/rex_extrapolation.py": "reads T-REX's learned reward network out of a trainer",
    "results/backfill_file_returns.py": "rewrites old summaries with the run module's own source table",
    "results/nutassembly-replay/run.py": "replays the files through the Nut Assembly adapter's own replay",
}


def uidil_imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "uidil")
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "uidil":
            found.add(node.module)
    return found


def test_results_scripts_use_the_public_surface_only():
    scripts = sorted(ROOT.glob("results/**/*.py"))
    assert len(scripts) > 10
    offenders = {}
    for p in scripts:
        rel = str(p.relative_to(ROOT))
        internal = uidil_imports(p) - PUBLIC
        if internal and rel not in INTERNAL_ON_PURPOSE:
            offenders[rel] = sorted(internal)
    assert not offenders, f"results scripts importing uidil internals (use uidil.analysis): {offenders}"
    for rel in INTERNAL_ON_PURPOSE:
        assert (ROOT / rel).is_file(), f"{rel} is listed but gone: drop it from INTERNAL_ON_PURPOSE"


def test_the_analysis_surface_reads_a_kept_run_and_tests_like_the_reports(tmp_path, monkeypatch):
    from uidil import analysis

    monkeypatch.setenv("UIDIL_CACHE", str(tmp_path / "cache"))
    run = ROOT / "results" / "label-free" / "runs" / "Walker2d-v5" / "D2-realigned" / "bc" / "seed0"  # in the archive
    assert analysis.read_summary(run)["method"] == "bc" and analysis.read_config(run)["seed"] == 0
    rows = analysis.read_metrics(run)
    assert rows and rows[-1]["eval/return_mean"] == pytest.approx(analysis.read_summary(run)["final_return"], rel=1e-6)
    m, s, n = analysis.mean_std([1.0, 2.0, 3.0])
    assert (m, s, n) == (2.0, 1.0, 3)
    assert analysis.welch([5.0, 6.0, 7.0], [1.0, 2.0, 3.0], "greater")[1] < 0.01
    assert analysis.holm([0.01, 0.04]) == pytest.approx([0.02, 0.04])
    groups = analysis.collect_runs(run.parent).groups
    assert len(groups) == 1 and len(groups[0].runs) == 5


def test_selection_candidates_reads_a_kept_bc_select_runs_choice(tmp_path, monkeypatch):
    """A bc-select run of the kept archive: its candidates, criterion, selection returns and choice, the chosen one
    the lowest criterion; a run that chose nothing (BC) gives None."""
    from uidil import analysis

    monkeypatch.setenv("UIDIL_CACHE", str(tmp_path / "cache"))
    cell = ROOT / "results" / "label-free" / "runs" / "Walker2d-v5" / "D2-realigned"
    got = analysis.selection_candidates(cell / "bc-select" / "seed0")
    assert got is not None and len(got.names) == len(got.criterion) == len(got.returns) >= 9
    assert got.criterion[got.chosen] == min(got.criterion)
    last = analysis.read_metrics(cell / "bc-select" / "seed0")[-1]
    assert got.returns[got.chosen] == pytest.approx(float(last[f"select/{got.names[got.chosen]}/return"]))
    assert analysis.selection_candidates(cell / "bc" / "seed0") is None
