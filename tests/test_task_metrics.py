"""Task metrics (issue 38 item 2): a task's own per-episode measures beside the return (Nut Assembly: the share of
episodes that reach the handle, and the step of the first reach) reach every evaluation's log line, the run's
summary and the report."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from uidil.cli import app
from uidil.data import Demonstrations, save
from uidil.envs.toy import scripted_demos
from uidil.envs.vector import Collector, SerialVecEnv, run_episodes, run_episodes_in_rounds, task_means
from uidil.nets import GaussianPolicy, NumpyActor

TASK = "task_metrics_env:Reach-v0"
runner = CliRunner()


@pytest.fixture(scope="module")
def reach_demos(tmp_path_factory):
    import task_metrics_env  # noqa: F401  (registers the task)

    demos = Demonstrations.concatenate(
        [scripted_demos(4, 0.0, seed=1, name="expert"), scripted_demos(4, 1.0, seed=2, name="noisy")]
    )
    return save(dataclasses.replace(demos, task=TASK), tmp_path_factory.mktemp("reach") / "reach.h5")


def _actor(seed: int = 0) -> NumpyActor:
    import torch

    torch.manual_seed(seed)
    return NumpyActor(GaussianPolicy(2, 2, (8,), 0.0, False, False))


def test_episodes_carry_their_last_steps_task_metrics():
    import task_metrics_env  # noqa: F401

    venv = SerialVecEnv(TASK, 6)
    task: dict[str, np.ndarray] = {}
    returns, lengths = run_episodes(venv, _actor(), 3, task)
    assert set(task) == {"steps", "reached", "first_reach_step"}
    np.testing.assert_array_equal(task["steps"], lengths)  # the value at the episode's last step
    reached = task["reached"] == 1
    assert reached.any() and not reached.all(), task  # the seeds give both kinds of episode
    np.testing.assert_array_equal(np.isfinite(task["first_reach_step"]), reached)
    means = task_means(task)
    assert means["reached"] == pytest.approx(reached.mean())
    assert means["first_reach_step"] == pytest.approx(task["first_reach_step"][reached].mean())
    # the same episodes in rounds, and through a collector's worker processes
    again: dict[str, np.ndarray] = {}
    run_episodes_in_rounds(TASK, 6, None, _actor(), 3, again)
    np.testing.assert_array_equal(again["steps"], task["steps"])
    with Collector(TASK, 2, 16, eval_episodes=6, seed=0, num_workers=2) as col:
        from_workers: dict[str, np.ndarray] = {}
        rets, lens = col.evaluate(_actor(), from_workers)
        np.testing.assert_array_equal(from_workers["steps"], lens)
    # a task that reports none: no metrics, nothing logged
    none: dict[str, np.ndarray] = {}
    run_episodes(SerialVecEnv("uidil/PointGoal-v0", 2), _actor(), 3, none)
    assert none == {} and task_means(none) == {}


@pytest.mark.parametrize("method", ["bc", "gail"])
def test_a_runs_log_and_summary_hold_the_task_metrics(reach_demos, tmp_path, method):
    out = tmp_path / method
    res = runner.invoke(
        app,
        [
            "train",
            "--method",
            method,
            "--task",
            TASK,
            "--demos",
            str(reach_demos),
            "--preset",
            "fast",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    evals = [r for r in rows if "eval/return_mean" in r]
    assert evals and all(0.0 <= r["eval/task/reached"] <= 1.0 for r in evals)
    assert all(r["eval/task/steps"] == pytest.approx(r["eval/length_mean"]) for r in evals)
    summary = json.loads((out / "summary.json").read_text())
    last = evals[-summary["final_window"] :] if method == "gail" else evals[-1:]
    assert summary["task_metrics"]["reached"] == pytest.approx(np.mean([r["eval/task/reached"] for r in last]))
    assert set(summary["task_metrics"]) >= {"steps", "reached"}


def test_the_report_shows_the_task_metrics(reach_demos, tmp_path):
    for seed in (0, 1):
        res = runner.invoke(
            app,
            ["train", "--method", "bc", "--task", TASK, "--demos", str(reach_demos), "--preset", "fast", "--seed",
             str(seed), "--out", str(tmp_path / "runs" / f"seed{seed}")],
        )  # fmt: skip
        assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["report", str(tmp_path / "runs"), "--out", str(tmp_path / "rep")])
    assert res.exit_code == 0, res.output
    reached = [
        json.loads((tmp_path / "runs" / f"seed{s}" / "summary.json").read_text())["task_metrics"]["reached"]
        for s in (0, 1)
    ]
    csv_text = (tmp_path / "rep" / "summary.csv").read_text()
    assert "task/reached" in csv_text.splitlines()[0] and "task/first_reach_step" in csv_text.splitlines()[0]
    task_md = (tmp_path / "rep" / "task.md").read_text()
    assert "episodes reaching the handle" in task_md
    m, sd = np.mean(reached), np.std(reached, ddof=1)
    assert f"{100 * m:.0f}% ± {100 * sd:.0f}%" in task_md, task_md
    assert "## Task metrics" in (tmp_path / "rep" / "report.md").read_text()
