"""The Ray backend under a killed worker: SIGKILL of a run's training process inside its Ray task
(what the out-of-memory killer does). The sweep must see it, retry the run from its checkpoint,
finish it, and leave every other run's folder as it was, also when the driver runs on another node
than the task (a cluster: the driver cannot see the task's processes and reads its lock instead).
The sweep starts its own local Ray, on the toy task, so nothing here needs a cluster or ../shared."""

import dataclasses
import hashlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from helpers import RESUMABLE_SETTINGS, ScriptedBackend, wait_for_step
from uidil.cli import app
from uidil.data import Demonstrations, save
from uidil.envs.toy import TASK_ID, scripted_demos

pytest.importorskip("ray", reason="the ray extra is not installed: pip install 'uidil[ray]'")

runner = CliRunner()

STEPS = 16000

#: the sweep's driver as if on another node than its Ray tasks: its host name differs from theirs
#: (the Ray workers are started by the raylet, so they keep the real one)
OTHER_NODE = "import socket; socket.gethostname = lambda: 'head-node'; from uidil.cli import main; main()"


@pytest.fixture
def toy_demos(tmp_path) -> Path:
    demos = Demonstrations.concatenate(
        [scripted_demos(4, 0.0, seed=1, name="expert"), scripted_demos(4, 1.0, seed=2, name="noisy")]
    )
    return save(demos, tmp_path / "toy.h5")


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.md5(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _pid(run: Path) -> int:
    """The PID of the worker process training ``run`` (from the sweep's lock of the run), or 0."""
    from uidil.experiments.sweep import LOCK

    try:
        return int(json.loads((run / LOCK).read_text())["pid"])
    except (OSError, ValueError, KeyError):
        return 0


@pytest.mark.parametrize("driver", ["same node", "another node"])
def test_a_ray_runs_worker_killed_as_by_the_oom_killer_is_retried_resumes_and_touches_no_other_run(
    tmp_path, toy_demos, driver
):
    """A finished run (seed 1, trained first) and a run (seed 0) whose training process, started by its
    Ray task, gets SIGKILL mid-run: the sweep reports ``killed by signal 9``, retries it once, the retry
    starts from the run's checkpoint and finishes, the finished run's files are byte-identical, and the
    sweep exits 0 with every run done. With the driver on another node, the lock the killed process could
    not remove read as a live run for an hour: the retry was skipped as "running" and the sweep said
    "1 done" and exited 0 with the run neither retried nor done (the driver now drops the lock of its
    own ended attempt, ``release_ended``)."""
    from uidil.experiments.spec import load_spec
    from uidil.experiments.sweep import run_sweep, sweep_status

    spec = tmp_path / "spec.toml"
    spec.write_text(
        f'tasks = ["{TASK_ID}"]\nmethods = ["gail"]\nseeds = [0, 1]\nsteps = {STEPS}\n'
        f'[demo_sets.toy]\npath = "{toy_demos}"\n' + RESUMABLE_SETTINGS
    )
    out = tmp_path / "sweep"
    s = load_spec(spec)
    (first,) = [r for r in s.runs if r.config.seed == 1]
    run_sweep(dataclasses.replace(s, runs=[first]), out, ScriptedBackend(lambda _: False), poll_seconds=0)
    other, name = first.name, next(r.name for r in s.runs if r.config.seed == 0)
    before = _digest(out / other)
    assert before and "summary.json" in before

    how = ["-c", OTHER_NODE] if driver == "another node" else ["-m", "uidil.cli"]
    proc = subprocess.Popen(
        [sys.executable, *how, "sweep", str(spec), "--out", str(out), "--backend", "ray", "--cpus-per-run", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    run = out / name
    try:
        wait_for_step(run, 3000, STEPS - 3000, proc, "killed", timeout=90, accept=lambda _: _pid(run) > 0)
        pid = _pid(run)
        assert pid != proc.pid  # the training process of the Ray task, not the sweep's driver
        os.kill(pid, signal.SIGKILL)
        output, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    log = (run / "log.txt").read_text()
    assert proc.returncode == 0, output + log
    assert "(ray, " in output and "Traceback" not in output
    assert output.count("killed by signal 9") == 1 and output.count("[retry]") == 1, output + log
    assert f"[done] {name}" in output and f"[start] {other}" not in output, output + log

    # the retry resumed from the checkpoint the killed attempt left, and trained to the end once
    starts = [
        int(ln.split("start at step ")[1].split("/")[0].replace(",", ""))
        for ln in log.splitlines()
        if "start at step " in ln
    ]
    assert len(starts) == 2 and starts[0] == 0 and 1000 <= starts[1] < STEPS, log
    steps = [json.loads(x)["step"] for x in (run / "metrics.jsonl").read_text().splitlines()]
    assert steps == sorted(set(steps)) and steps[-1] == STEPS
    assert json.loads((run / "summary.json").read_text())["steps"] == STEPS
    assert json.loads((run / "sweep-status.json").read_text())["attempts"] == 1  # the killed attempt

    assert _digest(out / other) == before
    assert [s.state for s in sweep_status(out)] == ["done", "done"]
    res = runner.invoke(app, ["sweep", "status", str(out)], terminal_width=300)
    assert res.exit_code == 0 and "2 done, 0 running, 0 failed, 0 interrupted, 0 pending" in res.output, res.output
