"""`uid sweep`: local and Ray backends, skip / resume / retry, and a killed sweep that resumes to
the same results as an uninterrupted one. Runs use the toy task, so nothing here needs ../shared."""

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from helpers import RESUMABLE_SETTINGS, ScriptedBackend, wait_for_step
from uidil.cli import app
from uidil.data import Demonstrations, save
from uidil.envs.toy import TASK_ID, scripted_demos
from uidil.experiments.spec import load_spec
from uidil.experiments.sweep import read_plan, run_sweep, sweep_status
from uidil.runs import RunDir, open_runs

runner = CliRunner()


@pytest.fixture
def toy_demos(tmp_path) -> Path:
    demos = Demonstrations.concatenate(
        [scripted_demos(4, 0.0, seed=1, name="expert"), scripted_demos(4, 1.0, seed=2, name="noisy")]
    )
    return save(demos, tmp_path / "toy.h5")


def write_spec(tmp_path, body: str, name: str = "spec.toml") -> Path:
    p = tmp_path / name
    p.write_text(f'tasks = ["{TASK_ID}"]\n' + textwrap.dedent(body) + '\n[demo_sets.toy]\npath = "toy.h5"\n')
    return p


SMALL = """
methods = ["gail", "uid-gail"]
seeds = [0, 1]
"""

#: a budget that takes a few seconds, with a checkpoint at every evaluation (for the kill test)
RESUMABLE = (
    """
methods = ["uid-gail"]
seeds = [0]
steps = 16000
"""
    + RESUMABLE_SETTINGS
)


def evals(run: Path) -> list[float]:
    return [json.loads(x)["eval/return_mean"] for x in (run / "metrics.jsonl").read_text().splitlines()]


def test_local_sweep_runs_skips_and_reports_status(tmp_path, toy_demos):
    spec = write_spec(tmp_path, SMALL)
    out = tmp_path / "sweep"
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--preset", "fast"])
    assert res.exit_code == 0, res.output
    plan = read_plan(out)
    assert len(plan) == 4
    states = sweep_status(out)
    assert [s.state for s in states] == ["done"] * 4
    for name in plan:
        assert (out / name / "summary.json").exists()
    stamp = {n: (out / n / "summary.json").stat().st_mtime_ns for n in plan}
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--preset", "fast"])
    assert res.exit_code == 0 and "4 done" in res.output
    assert stamp == {n: (out / n / "summary.json").stat().st_mtime_ns for n in plan}  # finished runs skipped
    res = runner.invoke(app, ["sweep", "status", str(out)], terminal_width=200)
    assert res.exit_code == 0 and "4 done" in res.output and "0 failed" in res.output
    # the report of the sweep, with the runs' small files kept beside it
    # ... and a run still going (config and metrics, no summary yet) is left out of the kept runs
    going = out / "still-going" / "seed0"
    going.mkdir(parents=True)
    first = out / next(iter(plan))
    for f in ("config.json", "metrics.jsonl"):
        (going / f).write_bytes((first / f).read_bytes())
    rep = tmp_path / "report"
    res = runner.invoke(app, ["report", str(out), "--out", str(rep), "--keep-runs"], terminal_width=200)
    assert res.exit_code == 0, res.output
    # kept as one archive beside the report (runs.tar.xz, metrics at 7 significant digits), read as runs/
    assert (rep / "runs.tar.xz").is_file() and not (rep / "runs").exists()
    kept_runs = open_runs(rep / "runs")
    assert (rep / "table2.md").exists() and len(list(kept_runs.rglob("summary.json"))) == 4
    assert not (kept_runs / "still-going").exists() and "1 unfinished not kept" in res.output
    assert not list(kept_runs.rglob("*.pt"))
    for name in plan:
        live, kept = RunDir(out / name).read_metrics(), RunDir(open_runs(rep / "runs" / name)).read_metrics()
        assert [r["step"] for r in kept] == [r["step"] for r in live]
        assert [r["eval/return_mean"] for r in kept] == pytest.approx([r["eval/return_mean"] for r in live], rel=1e-6)
    again = tmp_path / "again"
    assert runner.invoke(app, ["report", str(rep / "runs"), "--out", str(again)]).exit_code == 0
    assert (again / "table2.md").read_text() == (rep / "table2.md").read_text()


def test_a_changed_spec_never_overwrites_finished_runs(tmp_path, toy_demos):
    spec = write_spec(tmp_path, SMALL)
    out = tmp_path / "sweep"
    assert runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--preset", "fast"]).exit_code == 0
    before = {p: p.read_bytes() for p in out.rglob("summary.json")}
    # same run names, other settings: refused before anything runs
    changed = write_spec(tmp_path, SMALL + "[settings]\ndisc_lr = 0.001\n", "changed.toml")
    res = runner.invoke(app, ["sweep", str(changed), "--out", str(out), "--preset", "fast"])
    assert res.exit_code == 2 and "disc_lr" in res.output
    assert before == {p: p.read_bytes() for p in out.rglob("summary.json")}


def test_a_failing_run_is_retried_then_recorded_while_the_others_finish(tmp_path, toy_demos):
    spec = load_spec(write_spec(tmp_path, SMALL), preset="fast")
    backend = ScriptedBackend(lambda name: "uid-gail" in name)
    states = {s.name: s for s in run_sweep(spec, tmp_path / "sweep", backend, retries=2, poll_seconds=0)}
    for name, st in states.items():
        if "uid-gail" in name:
            assert st.state == "failed" and st.attempts == 3 and "exit code 1" in st.error
            assert backend.attempts[name] == 3
        else:
            assert st.state == "done" and backend.attempts[name] == 1


def _sweep_process(spec: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "uidil.cli", "sweep", str(spec), "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def test_killed_sweep_resumes_to_the_same_results(tmp_path, toy_demos):
    """kill -9 of the sweep and its worker mid-run; the next sweep resumes the run from its
    checkpoint, and the finished runs equal those of a sweep that was never interrupted."""
    from uidil.reports.report import make_report

    spec = write_spec(tmp_path, RESUMABLE)
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert runner.invoke(app, ["sweep", str(spec), "--out", str(whole)]).exit_code == 0
    name = next(iter(read_plan(whole)))
    proc = _sweep_process(spec, killed)
    wait_for_step(killed / name, 4000, 16000, proc, "killed")
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (killed / name / "summary.json").exists()
    deadline = time.time() + 30
    while sweep_status(killed)[0].state == "running" and time.time() < deadline:
        time.sleep(0.1)  # the killed worker is gone once it has been reaped
    assert [s.state for s in sweep_status(killed)] == ["interrupted"]
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(killed)])
    assert res.exit_code == 0, res.output
    assert evals(killed / name) == evals(whole / name)
    reports = []
    for root in (whole, killed):
        make_report([root], tmp_path / f"report-{root.name}")
        rows = (tmp_path / f"report-{root.name}" / "summary.csv").read_text().splitlines()
        header = rows[0].split(",")
        keep = [
            i
            for i, h in enumerate(header)
            if h in ("task", "demos", "method", "seed", "steps", "final_return", "return_last100", "best_return")
        ]
        reports.append([[r.split(",")[i] for i in keep] for r in rows])
    assert reports[0] == reports[1]


def test_ray_backend_runs_a_spec(tmp_path, toy_demos):
    pytest.importorskip("ray", reason="the ray extra is not installed: pip install 'uidil[ray]'")
    spec = write_spec(tmp_path, SMALL)
    out = tmp_path / "sweep"
    res = runner.invoke(
        app, ["sweep", str(spec), "--out", str(out), "--preset", "fast", "--backend", "ray", "--cpus-per-run", "1"]
    )
    assert res.exit_code == 0, res.output
    assert [s.state for s in sweep_status(out)] == ["done"] * 4


def test_seeds_and_steps_override_the_spec_and_a_longer_budget_extends_the_same_runs(tmp_path, toy_demos):
    spec = write_spec(tmp_path, RESUMABLE.replace("seeds = [0]", "seeds = [0, 1]"))
    out, whole = tmp_path / "sweep", tmp_path / "whole"
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--seeds", "0", "--steps", "4000"])
    assert res.exit_code == 0, res.output
    (name,) = read_plan(out)
    assert name.endswith("seed0") and json.loads((out / name / "summary.json").read_text())["steps"] == 4000
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--seeds", "0", "--steps", "8000"])
    assert res.exit_code == 0, res.output
    assert json.loads((out / name / "summary.json").read_text())["steps"] == 8000
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(whole), "--seeds", "0", "--steps", "8000"])
    assert res.exit_code == 0, res.output
    assert evals(out / name) == evals(whole / name)  # extended by resuming: the same as one 8,000-step run
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--seeds", "0,7"])
    assert res.exit_code == 2 and "the spec's seeds are 0, 1" in res.output


def test_a_sweep_on_a_new_machine_reuses_a_reports_kept_runs_and_trains_only_the_rest(tmp_path, toy_demos):
    spec = write_spec(tmp_path, SMALL)
    first = tmp_path / "first"
    assert (
        runner.invoke(app, ["sweep", str(spec), "--out", str(first), "--preset", "fast", "--seeds", "0"]).exit_code == 0
    )
    rep = tmp_path / "report"
    assert runner.invoke(app, ["report", str(first), "--out", str(rep), "--keep-runs"]).exit_code == 0
    # a new machine: the sweep folder is gone, the report's runs/ (committed) is all that is left
    out = tmp_path / "second"
    res = runner.invoke(
        app,
        ["sweep", str(spec), "--out", str(out), "--preset", "fast", "--reuse", str(rep / "runs")],
        terminal_width=300,
    )
    assert res.exit_code == 0, res.output
    reused = [ln for ln in res.output.splitlines() if ln.startswith("[reused]")]
    started = [ln.split()[1] for ln in res.output.splitlines() if ln.startswith("[start]")]
    assert len(reused) == 2 and all("seed0" in ln for ln in reused)
    assert sorted(started) == sorted(n for n in read_plan(out) if n.endswith("seed1"))  # only the others trained
    assert [s.state for s in sweep_status(out)] == ["done"] * 4
    for name in read_plan(out):
        if name.endswith("seed0"):
            a, b = (json.loads((f / name / "summary.json").read_text()) for f in (out, first))
            assert {**a, "demos": None, "settings": None} == {**b, "demos": None, "settings": None}
            assert a["settings"] == {**b["settings"], "demos": str(plan_demos(out, name).resolve())}
            assert not (out / name / "log.txt").exists()
            # plain metrics (a sweep folder's runs append to them), the kept rows
            assert (out / name / "metrics.jsonl").exists() and not (out / name / "metrics.jsonl.xz").exists()
            assert RunDir(out / name).read_metrics() == RunDir(open_runs(rep / "runs" / name)).read_metrics()
            # the reused run names this sweep's demonstration file, and says where it came from
            cfg = json.loads((out / name / "config.json").read_text())
            assert cfg["demos"] == str(plan_demos(out, name).resolve())
            assert json.loads((out / name / "reused.json").read_text())["demos_was"] == str(plan_demos(first, name))
    stamp = {p: p.stat().st_mtime_ns for p in out.rglob("summary.json")}
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--preset", "fast", "--reuse", str(rep / "runs")])
    assert res.exit_code == 0 and "[reused]" not in res.output and "4 done" in res.output
    assert stamp == {p: p.stat().st_mtime_ns for p in out.rglob("summary.json")}  # what the folder has stays
    # a kept run with other settings is not taken (it trains), and a run the folder has is never replaced
    changed = write_spec(tmp_path, SMALL + "[settings]\ndisc_lr = 0.001\n", "changed.toml")
    third = tmp_path / "third"
    res = runner.invoke(
        app,
        ["sweep", str(changed), "--out", str(third), "--preset", "fast", "--seeds", "0", "--reuse", str(rep / "runs")],
        terminal_width=300,
    )
    assert res.exit_code == 0, res.output
    assert "[reused]" not in res.output and res.output.count("[not reused]") == 2 and "disc_lr" in res.output
    assert all(json.loads((third / n / "config.json").read_text())["disc_lr"] == 0.001 for n in read_plan(third))
    # the same settings on other demonstrations (a file of the same name with other data) are not taken
    other = tmp_path / "other"
    other.mkdir()
    save(
        Demonstrations.concatenate(
            [scripted_demos(4, 0.0, seed=5, name="expert"), scripted_demos(4, 1.0, seed=6, name="noisy")]
        ),
        other / "toy.h5",
    )
    fourth = tmp_path / "fourth"
    res = runner.invoke(
        app,
        [
            "sweep",
            str(write_spec(other, SMALL)),
            "--out",
            str(fourth),
            "--preset",
            "fast",
            "--seeds",
            "0",
            "--reuse",
            str(rep / "runs"),
        ],
        terminal_width=300,
    )
    assert res.exit_code == 0, res.output
    assert "[reused]" not in res.output and res.output.count("training set is not") == 2


def test_a_sweep_reuses_the_runs_a_report_of_two_sweep_folders_kept_under_their_names(tmp_path, toy_demos):
    """A report of two sweep folders (results/fair-play/report.sh: a second process's folder beside the first) keeps
    each one's runs under its folder's name (first/..., first-b/...): a later sweep's --reuse finds them there."""
    spec = write_spec(tmp_path, SMALL)
    for out, seed in (("first", "0"), ("first-b", "1")):
        res = runner.invoke(
            app, ["sweep", str(spec), "--out", str(tmp_path / out), "--preset", "fast", "--seeds", seed]
        )
        assert res.exit_code == 0, res.output
    rep = tmp_path / "report"
    res = runner.invoke(
        app, ["report", str(tmp_path / "first"), str(tmp_path / "first-b"), "--out", str(rep), "--keep-runs"]
    )
    assert res.exit_code == 0, res.output
    from uidil.runs import unpack_runs

    kept = unpack_runs(rep / "runs.tar.xz")
    assert {p.relative_to(kept).parts[0] for p in kept.rglob("summary.json")} == {"first", "first-b"}
    res = runner.invoke(
        app,
        ["sweep", str(spec), "--out", str(tmp_path / "fresh"), "--preset", "fast", "--reuse", str(rep / "runs")],
        terminal_width=300,
    )
    assert res.exit_code == 0, res.output
    assert sum(ln.startswith("[reused]") for ln in res.output.splitlines()) == 4
    assert not any(ln.startswith("[start]") for ln in res.output.splitlines())


def plan_demos(root: Path, name: str) -> Path:
    return root / read_plan(root)[name].demos


def test_kept_runs_of_roots_with_the_same_name_do_not_overwrite_each_other(tmp_path):
    from uidil.reports.cli import copy_run_files

    roots = []
    for study, ret in (("table2", 1.0), ("recipe", 2.0)):
        run = tmp_path / study / "runs" / "D2" / "gail" / "seed0"
        run.mkdir(parents=True)
        (run / "config.json").write_text("{}")
        (run / "summary.json").write_text(json.dumps({"final_return": ret}))
        roots.append(run.parent)
    n, skipped = copy_run_files(roots + [roots[0]], tmp_path / "kept")  # the same root twice counts once
    assert (n, skipped) == (2, 0)
    from uidil.runs import unpack_runs

    base = unpack_runs(tmp_path / "kept.tar.xz")
    kept = sorted(base.rglob("summary.json"))
    assert [json.loads(p.read_text())["final_return"] for p in kept] == [2.0, 1.0]
    assert {p.relative_to(base).parts[0] for p in kept} == {"table2", "recipe"}


def test_a_kept_runs_metrics_are_read_appended_and_refused_when_corrupt(tmp_path):
    from uidil.errors import UidError
    from uidil.runs import kept_metrics

    run = RunDir(tmp_path / "r")
    run.path.mkdir()
    rows = '{"step": 1, "eval/return_mean": 0.12345678912}\n{"step": 2, "eval/return_mean": 3.0}\n{"step": 3, "eval/ret'
    (run.path / "metrics.jsonl.xz").write_bytes(kept_metrics(rows))
    assert kept_metrics(rows) == kept_metrics(rows)  # the same bytes for the same rows
    assert run.read_metrics() == [{"step": 1, "eval/return_mean": 0.1234568}, {"step": 2, "eval/return_mean": 3.0}]
    run.append_metrics({"step": 4})  # a resumed run appends to plain metrics
    assert not (run.path / "metrics.jsonl.xz").exists() and [r["step"] for r in run.read_metrics()] == [1, 2, 4]
    (run.path / "metrics.jsonl").unlink()
    (run.path / "metrics.jsonl.xz").write_bytes(b"not xz")
    with pytest.raises(UidError, match="not a readable xz file"):
        run.read_metrics()


@pytest.mark.parametrize(
    "body, message",
    [
        ('methods = ["uid-gail"]\nseeds = [0]\n[settings]\nalpha = 1.5\n', "alpha must be in"),
        ('methods = ["gail"]\nseeds = [-1]\n', "seed must be in"),
        ('methods = ["gail"]\nseeds = [0]\n[settings]\ngamma = 2.0\n', "gamma must be in"),
        (
            'methods = ["gail"]\nseeds = [0]\ndemos = ["gone"]\n[demo_sets.gone]\npath = "missing.h5"\n',
            "gives no .h5 file",
        ),
    ],
)
def test_a_dry_run_refuses_what_the_sweep_would_and_neither_writes_anything(tmp_path, toy_demos, body, message):
    spec = write_spec(tmp_path, body)
    out = tmp_path / "sweep"
    for extra in (["--dry-run"], []):
        res = runner.invoke(
            app, ["sweep", str(spec), "--out", str(out), "--preset", "fast", *extra], terminal_width=300
        )
        assert res.exit_code == 2 and message in res.output, res.output
        assert not out.exists()
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    res = runner.invoke(
        app,
        ["sweep", str(write_spec(tmp_path, SMALL, "ok.toml")), "--out", str(a_file), "--preset", "fast"],
        terminal_width=300,
    )
    assert res.exit_code == 2 and "is a file, not a folder" in res.output and a_file.read_text() == "x"


def test_a_dry_run_over_runs_of_other_settings_refuses_them_as_the_sweep_does(tmp_path, toy_demos):
    """Fast-preset runs in the folder of a full-budget plan: the sweep refuses them, so the dry run must too
    (it called them "interrupted" and projected hours from their speed); with the preset, they are done."""
    spec = write_spec(tmp_path, 'methods = ["gail"]\nseeds = [0]\n')
    out = tmp_path / "sweep"
    assert runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--preset", "fast"]).exit_code == 0
    before = sorted(p.name for p in out.rglob("*"))
    for extra in (["--dry-run"], []):
        res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), *extra], terminal_width=300)
        assert res.exit_code == 2 and "holds a run with other settings" in res.output, res.output
        assert "batch_size: 500 -> 5000" in res.output
    assert sorted(p.name for p in out.rglob("*")) == before
    res = runner.invoke(
        app, ["sweep", str(spec), "--out", str(out), "--preset", "fast", "--dry-run"], terminal_width=300
    )
    assert res.exit_code == 0 and "done" in res.output and "projected 0.0 hours" in res.output, res.output


def test_kept_runs_archive_is_deterministic_merges_and_migrates_the_older_layout(tmp_path, monkeypatch):
    from uidil.reports.cli import copy_run_files
    from uidil.runs import RUNS_ARCHIVE, kept_metrics, pack_runs, unpack_runs

    monkeypatch.setenv("UIDIL_CACHE", str(tmp_path / "cache"))

    def run(root: Path, name: str, ret: float) -> None:
        d = root / name
        d.mkdir(parents=True)
        (d / "config.json").write_text(json.dumps({"method": "bc", "task": TASK_ID}))
        (d / "summary.json").write_text(json.dumps({"final_return": ret}))
        (d / "metrics.jsonl").write_text(json.dumps({"step": 1, "eval/return_mean": ret}) + "\n")

    a = tmp_path / "a"
    run(a, "bc/seed0", 1.0)
    out = tmp_path / "report"
    assert copy_run_files([a], out / "runs") == (1, 0)
    first = (out / RUNS_ARCHIVE).read_bytes()
    assert copy_run_files([a], out / "runs") == (1, 0) and (out / RUNS_ARCHIVE).read_bytes() == first  # same bytes
    b = tmp_path / "b"
    run(b, "bc/seed1", 2.0)
    copy_run_files([b], out / "runs")  # merged: both seeds
    assert sorted(p.parent.name for p in open_runs(out / "runs").rglob("summary.json")) == ["seed0", "seed1"]
    # a run read back from the archive is named by its place in it, not by the cache folder it was unpacked into
    from uidil.runs import kept_path

    unpacked = open_runs(out / "runs" / "bc" / "seed1")
    assert unpacked != out / "runs" / "bc" / "seed1" and kept_path(unpacked) == out / "runs" / "bc" / "seed1"
    assert kept_path(b / "bc" / "seed1") == b / "bc" / "seed1"
    # a report folder of the older layout (runs/ with metrics.jsonl.xz) is packed, and the folder goes
    old = tmp_path / "old"
    run(old / "runs", "gail/seed0", 3.0)
    xz = old / "runs" / "gail" / "seed0"
    (xz / "metrics.jsonl.xz").write_bytes(kept_metrics((xz / "metrics.jsonl").read_text()))
    (xz / "metrics.jsonl").unlink()
    copy_run_files([b], old / "runs")
    assert not (old / "runs").exists() and (old / RUNS_ARCHIVE).is_file()
    assert RunDir(open_runs(old / "runs" / "gail" / "seed0")).read_metrics() == [{"step": 1, "eval/return_mean": 3.0}]
    (tmp_path / "bad.tar.xz").write_bytes(b"not an archive")
    from uidil.errors import UidError

    with pytest.raises(UidError, match="not a readable kept-runs archive"):
        unpack_runs(tmp_path / "bad.tar.xz")
    assert pack_runs(tmp_path / "a", tmp_path / "x.tar.xz") == 1


def test_dry_run_projects_offline_runs_by_their_clones_and_scales_by_a_probe(tmp_path, d2_demos):
    from uidil.config import TrainConfig
    from uidil.experiments.cost import gradient_steps, offline_seconds, probe_eval_speed, run_seconds

    bc, sel = TrainConfig(method="bc"), TrainConfig(method="bc-select")
    assert gradient_steps(sel) == 9 * sel.bc_steps + 5 * sel.score_steps and gradient_steps(bc) == bc.bc_steps
    assert run_seconds(sel) > 5 * run_seconds(bc)  # bc-select's nine clones and its scorer
    rnn = TrainConfig(method="bc-rnn", bc_ensemble=5)  # a recurrent step: 1/27 s of gradient time, not 1/970
    assert gradient_steps(rnn) == 5 * rnn.bc_steps
    # five clones of 10,000 recurrent steps: 50,000 / 27 s of LSTM on top of a feed-forward run's rate (about 37
    # minutes, as measured), not 36 times that rate (4 hours: the projection before 2026-12-25)
    assert offline_seconds(rnn) == pytest.approx(5 * rnn.bc_steps * (1 / 125 + 1 / 27 - 1 / 970))
    assert 30 * 60 < offline_seconds(rnn) < 45 * 60
    assert offline_seconds(TrainConfig(method="bc", bc_policy="chunk")) > offline_seconds(bc)
    assert run_seconds(bc, speed=0.5) == pytest.approx(2 * run_seconds(bc))
    assert probe_eval_speed("HalfCheetah-v5", seconds=0.2) > 100
    spec = tmp_path / "s.toml"
    spec.write_text(f'tasks = ["HalfCheetah-v5"]\nmethods = ["bc"]\nseeds = [0]\n[demo_sets.D]\npath = "{d2_demos}"\n')
    res = runner.invoke(app, ["sweep", str(spec), "--dry-run"], env={"COLUMNS": "250"})
    assert res.exit_code == 0 and "probe steps" in res.output and "projections scaled by it" in res.output, res.output


def test_a_sweep_says_each_running_runs_steps_every_log_interval(tmp_path, toy_demos, monkeypatch):
    """Between a run's [start] and [done] lines (ten minutes for Walker2d at 2M steps) the sweep prints a
    [progress] line every $UIDIL_LOG_SECONDS with each running run's steps, from its heartbeat."""
    from uidil.experiments.heartbeat import SweepHeartbeat

    lines: list[str] = []
    beat = SweepHeartbeat(tmp_path, {"a/seed0": 2_000_000, "b/seed0": 10, "c/seed0": 5}, lines.append, every=0.2)
    (tmp_path / "a" / "seed0").mkdir(parents=True)
    (tmp_path / "a" / "seed0" / "progress.json").write_text(json.dumps({"step": 250_000, "last_return": 1523.44}))

    class State:
        def __init__(self, name: str) -> None:
            self.name = name

    for kind, name in (("start", "a/seed0"), ("start", "b/seed0"), ("done", "b/seed0"), ("start", "c/seed0")):
        beat.event(kind, State(name))
    assert beat.line().startswith("[progress] 1 of 3 to train done, 0 failed, 2 running (0 min): ")
    assert beat.line().endswith(
        "a/seed0 250,000/2,000,000, last evaluation 1523.4; c/seed0 waiting for its first evaluation"
    )
    with beat:
        time.sleep(0.7)
    assert len(lines) >= 2 and lines[0] == beat.line()
    beat.event("failed", State("a/seed0"))
    beat.event("done", State("c/seed0"))
    assert beat.line() == "[progress] 2 of 3 to train done, 1 failed, 0 running (0 min)"

    monkeypatch.setenv("UIDIL_LOG_SECONDS", "0.3")
    spec = write_spec(tmp_path, RESUMABLE)
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "sweep"), "--preset", "fast"])
    assert res.exit_code == 0, res.output
    assert "[progress] 0 of 1 to train done, 0 failed, 1 running" in res.output, res.output
    assert re.search(r"running \(0 min\): \S+/seed0 [\d,]+/2,000", res.output), res.output  # the fast budget
