"""Faults outside the program: writers killed mid-write, a full disk under a sweep. Each test is
built so that it fails when the protection it checks is taken away (a plain write instead of the
atomic one, a status write that raises on a full disk)."""

import errno
import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from helpers import RESUMABLE_SETTINGS, ScriptedBackend, wait_for_step
from uidil.cli import app
from uidil.data import Demonstrations, save
from uidil.envs.toy import TASK_ID, scripted_demos

runner = CliRunner()

#: A child that rewrites every kind of file the tool writes, as fast as it can, each version
#: self-checking (a checksum or a known constant), until it is killed.
WRITER = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    import numpy as np, torch
    from uidil.data import Demonstrations, save
    from uidil.runs import RunDir, atomic_torch_save, atomic_write_text
    from uidil.reports.tables import write_summary_csv
    from uidil.reports.plots import _plt, save_figure

    d = Path(sys.argv[1]); v = int(sys.argv[2])
    run = RunDir(d)
    plt = _plt()
    while True:
        v += 1
        x = torch.full((15_000_000,), float(v))  # 60 MB: a write takes long enough to be cut
        atomic_torch_save({"v": v, "x": x}, d / "latest.pt")
        pad = "x" * (200_000 + v % 1000)
        atomic_write_text(d / "summary.json", json.dumps({"v": v, "pad": pad, "n": len(pad)}))
        n = 20_000
        demos = Demonstrations(observations=np.full((n, 3), v, np.float32), actions=np.full((n, 2), v, np.float32),
                               next_observations=np.full((n, 3), v, np.float32), next_known=np.ones(n, bool),
                               terminated=np.zeros(n, bool), truncated=np.r_[np.zeros(n - 1, bool), True])
        save(demos, d / "demos.h5", overwrite=True)
        write_summary_csv([{"task": "t", "seed": i, "final_return": v} for i in range(2000)], d / "summary.csv")
        fig, ax = plt.subplots(figsize=(8, 6)); ax.plot(np.arange(5000) * v); save_figure(fig, d / "curve.png")
        run.append_metrics({"step": v, "pad": "y" * 50_000, "check": v * 7})
        print(v, flush=True)
""")


def _check_all(d: Path) -> int:
    """Read back every file as the tool would; each must be absent or whole. Returns how many exist."""
    import torch
    from matplotlib import image

    from uidil.data.formats import load
    from uidil.runs import RunDir

    found = 0
    if (d / "latest.pt").exists():
        ck = torch.load(d / "latest.pt", weights_only=False)
        assert ck["x"].shape == (15_000_000,) and bool((ck["x"] == ck["v"]).all())
        found += 1
    if (d / "summary.json").exists():
        s = json.loads((d / "summary.json").read_text())
        assert len(s["pad"]) == s["n"]
        found += 1
    if (d / "demos.h5").exists():
        demos = load(d / "demos.h5")
        assert demos.n == 20_000 and np.all(demos.observations == demos.observations[0, 0])
        found += 1
    if (d / "summary.csv").exists():
        lines = (d / "summary.csv").read_text().splitlines()
        assert len(lines) == 2001 and lines[-1].split(",")[1] == "1999"
        found += 1
    if (d / "curve.png").exists():
        assert image.imread(d / "curve.png").ndim == 3
        found += 1
    for row in RunDir(d).read_metrics():  # a line cut by the kill is skipped, never read half
        assert row["check"] == row["step"] * 7 and len(row["pad"]) == 50_000
    return found


def test_writers_killed_mid_write_never_leave_a_file_that_reads_back_wrong(tmp_path):
    rng = random.Random(0)
    version, cut = 0, 0
    rounds = 0
    while rounds < 4 or (cut == 0 and rounds < 30):  # 4 kills, more until one lands inside a write
        rounds += 1
        proc = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(tmp_path), str(version)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        first = proc.stdout.readline()  # one whole round written, so every file exists from then on
        assert first.strip(), proc.stderr.read()
        time.sleep(rng.uniform(0.0, 0.6))
        proc.send_signal(signal.SIGKILL)
        out, _ = proc.communicate()
        version = int((first + out).split()[-1]) + 1000  # later versions are told apart from earlier ones
        cut += any(p.name.endswith((".tmp", ".tmp.png")) for p in tmp_path.iterdir())
        assert _check_all(tmp_path) == 5
        for p in tmp_path.iterdir():  # what a kill leaves behind is hidden and never taken for a result
            if p.name.startswith("."):
                p.unlink()
    assert cut >= 1, "no kill landed inside a write; the test checked nothing"


def test_a_write_that_fills_the_disk_says_so_and_leaves_the_old_file(tmp_path, monkeypatch):
    from uidil import fileio
    from uidil.errors import UidError
    from uidil.runs import atomic_write_text

    target = tmp_path / "summary.json"
    atomic_write_text(target, '{"old": true}')

    def full(*_a, **_k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full)
    with pytest.raises(UidError, match="no space left on the device"):
        atomic_write_text(target, '{"new": true}')
    monkeypatch.undo()
    assert json.loads(target.read_text()) == {"old": True}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]
    assert fileio.no_space(RuntimeError("unexpected pos"), tmp_path) is False  # a roomy disk: not a full one


@pytest.fixture
def toy_demos(tmp_path) -> Path:
    demos = Demonstrations.concatenate(
        [scripted_demos(4, 0.0, seed=1, name="expert"), scripted_demos(4, 1.0, seed=2, name="noisy")]
    )
    return save(demos, tmp_path / "toy.h5")


def _spec(folder: Path, seeds: list[int], demos: Path) -> Path:
    p = folder / f"spec{len(seeds)}.toml"
    p.write_text(f'tasks = ["{TASK_ID}"]\nmethods = ["gail"]\nseeds = {seeds}\n[demo_sets.toy]\npath = "{demos}"\n')
    return p


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.md5(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_a_full_disk_fails_the_new_run_cleanly_and_touches_no_finished_run(tmp_path, toy_demos):
    """A real full disk: the sweep folder on a 4 MiB tmpfs (needs root; skipped otherwise), one run
    finished, the rest of the space filled, one more seed added to the spec."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here (needs root): the full-disk test needs one")
    try:
        out = mnt / "sweep"
        res = runner.invoke(app, ["sweep", str(_spec(tmp_path, [0], toy_demos)), "--out", str(out), "--preset", "fast"])
        assert res.exit_code == 0, res.output
        finished = out / f"{TASK_ID.replace('/', '-')}/toy/gail/seed0"
        assert (finished / "summary.json").exists()
        before = _digest(finished)
        free = os.statvfs(mnt).f_bavail * os.statvfs(mnt).f_frsize
        (mnt / "filler").write_bytes(b"\0" * (free - 40_000))
        spec2 = _spec(tmp_path, [0, 1], toy_demos)
        res = runner.invoke(app, ["sweep", str(spec2), "--out", str(out), "--preset", "fast", "--retries", "0"])
        assert res.exit_code == 1, res.output
        logs = "".join(p.read_text() for p in out.rglob("log.txt"))
        assert "[failed]" in res.output and "no space left on the device" in res.output, res.output + logs
        assert "Traceback" not in res.output and "--retry-failed" in res.output
        assert _digest(finished) == before
        # space freed: the failed run runs again, the finished one is still untouched
        (mnt / "filler").unlink()
        res = runner.invoke(app, ["sweep", str(spec2), "--out", str(out), "--preset", "fast", "--retry-failed"])
        assert res.exit_code == 0, res.output
        assert (out / f"{TASK_ID.replace('/', '-')}/toy/gail/seed1/summary.json").exists()
        assert _digest(finished) == before
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_a_runs_error_line_is_reported_over_a_library_traceback_printed_after_it(tmp_path):
    """On a full disk TensorBoard's writer thread prints its own OSError traceback after the
    worker's 'error:' line (seen in CI): the sweep must still report the line that says what to do."""
    from uidil.experiments.sweep import _last_lines

    log = tmp_path / "log.txt"
    log.write_text(
        "gail seed 1: start\n"
        "error: no space left on the device: free some space, then run the same command again\n"
        "Exception in thread Thread-1:\nTraceback (most recent call last):\n"
        '  File "gfile.py", line 171, in _write\nOSError: [Errno 28] No space left on device\n'
    )
    assert _last_lines(log).startswith("error: no space left on the device")
    log.write_text("step 10\nTraceback (most recent call last):\nValueError: bad\n")
    assert _last_lines(log) == "ValueError: bad"


def test_a_sweep_whose_status_file_cannot_be_written_keeps_going(tmp_path, toy_demos, monkeypatch):
    """Without root: the status writes of the sweep driver fail as on a full disk; the failing run is
    retried and recorded in memory, the other run finishes, and nothing raises."""
    from uidil.experiments import sweep as sweep_mod
    from uidil.experiments.spec import load_spec

    spec = load_spec(_spec(tmp_path, [0, 1], toy_demos), preset="fast")
    real = sweep_mod.atomic_write_text

    def write(path, text):
        if path.name == sweep_mod.STATUS:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real(path, text)

    monkeypatch.setattr(sweep_mod, "atomic_write_text", write)

    be = ScriptedBackend(lambda name: name.endswith("seed1"), "exit code 2: error: no space left on the device")
    states = {
        s.name.rsplit("/", 1)[1]: s for s in sweep_mod.run_sweep(spec, tmp_path / "sw", be, retries=1, poll_seconds=0)
    }
    assert states["seed0"].state == "done"
    assert states["seed1"].state == "failed" and "no space" in states["seed1"].error
    assert sorted(be.attempts.values()) == [1, 2]


RESUMABLE = RESUMABLE_SETTINGS


@pytest.mark.slow  # about a minute; kill -9 of a sweep and its worker stays in the default run (test_sweep.py)
def test_a_worker_killed_as_by_the_oom_killer_is_retried_and_resumes(tmp_path, toy_demos):
    """SIGKILL of one run's worker process only (what the out-of-memory killer does), twice at
    different points: the sweep sees it, records it, retries the run from its checkpoint, and
    finishes the other run; the killed run's evaluations equal those of a run that was never killed."""
    from uidil.experiments.sweep import LOCK, read_plan, sweep_status

    def spec(seeds: list[int], name: str) -> Path:
        p = tmp_path / name
        p.write_text(
            f'tasks = ["{TASK_ID}"]\nmethods = ["uid-gail"]\nseeds = {seeds}\nsteps = 16000\n'
            f'[demo_sets.toy]\npath = "{toy_demos}"\n' + RESUMABLE
        )
        return p

    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert runner.invoke(app, ["sweep", str(spec([0], "one.toml")), "--out", str(whole)]).exit_code == 0
    proc = subprocess.Popen(
        [sys.executable, "-m", "uidil.cli", "sweep", str(spec([0, 1], "two.toml")), "--out", str(killed)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        name = next(n for n in read_plan(whole))
        run = killed / name
        killed_pids: list[int] = []

        def worker_pid() -> int:
            try:
                return int(json.loads((run / LOCK).read_text())["pid"])
            except (OSError, ValueError, KeyError):
                return 0

        for at in (3000, 9000):  # killed at two points: the first attempt and its retry
            wait_for_step(run, at, 16000, proc, "killed", accept=lambda _: worker_pid() not in (0, *killed_pids))
            pid = worker_pid()
            os.kill(pid, signal.SIGKILL)
            killed_pids.append(pid)
        out, _ = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, out
    assert out.count("killed by signal 9") == 2 and out.count("[retry]") == 2
    assert [s.state for s in sweep_status(killed)] == ["done", "done"]
    rows = lambda d: [json.loads(x)["eval/return_mean"] for x in (d / "metrics.jsonl").read_text().splitlines()]
    assert rows(run) == rows(whole / name)


@pytest.mark.parametrize("how", [pytest.param("SIGINT, driver in the background", marks=pytest.mark.slow), "SIGTERM"])
def test_a_signal_to_a_sweep_checkpoints_its_run_and_the_next_sweep_resumes_it(tmp_path, toy_demos, how):
    """SIGINT to the sweep's process group (a Ctrl-C in its terminal, or kill -INT of a job started
    with ``&``, where SIGINT is ignored by the driver unless it says otherwise) or SIGTERM (a batch
    scheduler): exit 130 with the command that resumes, the run stopped at a checkpoint, no
    further run started, and the resumed sweep equal to an uninterrupted one."""
    from uidil.experiments.sweep import read_plan, sweep_status

    def spec(seeds: list[int], name: str) -> Path:
        p = tmp_path / name
        p.write_text(
            f'tasks = ["{TASK_ID}"]\nmethods = ["uid-gail"]\nseeds = {seeds}\nsteps = 16000\n'
            f'[demo_sets.toy]\npath = "{toy_demos}"\n' + RESUMABLE
        )
        return p

    background = how.startswith("SIGINT")
    sig = signal.SIGINT if background else signal.SIGTERM
    whole, stopped = tmp_path / "whole", tmp_path / "stopped"
    assert runner.invoke(app, ["sweep", str(spec([0], "one.toml")), "--out", str(whole)]).exit_code == 0
    name = next(iter(read_plan(whole)))
    two = spec([0, 1], "two.toml")
    ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if background else None
    proc = subprocess.Popen(
        [sys.executable, "-m", "uidil.cli", "sweep", str(two), "--out", str(stopped)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        preexec_fn=ignore,
    )
    try:
        wait_for_step(stopped / name, 4000, 14000, proc)
        os.killpg(proc.pid, sig)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, out
    flat = " ".join(out.split())
    assert f"uid sweep {two} --out {stopped}" in flat and "Traceback" not in out and "[retry]" not in out
    assert [s.state for s in sweep_status(stopped)] == ["interrupted", "pending"]
    assert runner.invoke(app, ["sweep", str(two), "--out", str(stopped)]).exit_code == 0
    rows = lambda d: [json.loads(x)["eval/return_mean"] for x in (d / "metrics.jsonl").read_text().splitlines()]
    assert rows(stopped / name) == rows(whole / name)


def test_environment_workers_die_with_a_killed_run(d2_demos, tmp_path):
    """Issue 26: after kill -9 of `uid train --num-workers 2` its two environment workers lived on with
    PPID 1 forever. They now get SIGKILL from the kernel when their parent dies."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uidil.cli",
            "train",
            "--demos",
            str(d2_demos),
            "--method",
            "gail",
            "--steps",
            "200000",
            "--batch-size",
            "1000",
            "--num-envs",
            "4",
            "--num-workers",
            "2",
            "--out",
            str(out),
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    children: list[int] = []
    deadline = time.time() + 60
    while time.time() < deadline and len(children) < 2:
        time.sleep(0.2)
        try:
            text = open(f"/proc/{proc.pid}/task/{proc.pid}/children").read()
        except OSError:
            break
        children = [int(c) for c in text.split()]
    assert len(children) >= 2, "the run did not start its workers"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 10
    alive = children
    while alive and time.time() < deadline:
        time.sleep(0.1)
        alive = [
            c for c in children if os.path.exists(f"/proc/{c}") and "Z" not in open(f"/proc/{c}/stat").read().split()[2]
        ]
    assert not alive, f"workers {alive} outlived their run"


def test_a_run_dies_with_a_sweep_driver_killed_in_its_first_second(tmp_path, toy_demos):
    """Issue 26: kill -9 of the `uid sweep` driver in a run's first 1.5 s (before the worker had set its own
    signal handlers) left the worker training to the end as an orphan. The driver's child gets SIGTERM from the
    kernel when the driver dies (set before the worker's slow imports), whenever that is."""
    p = tmp_path / "spec.toml"
    p.write_text(
        f'tasks = ["{TASK_ID}"]\nmethods = ["gail"]\nseeds = [0]\nsteps = 400000\n'
        f'[demo_sets.toy]\npath = "{toy_demos}"\n'
    )
    proc = subprocess.Popen(
        [sys.executable, "-m", "uidil.cli", "sweep", str(p), "--out", str(tmp_path / "sweep")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    children: list[int] = []
    deadline = time.time() + 60
    while time.time() < deadline and not children:
        time.sleep(0.05)
        try:
            children = [int(c) for c in open(f"/proc/{proc.pid}/task/{proc.pid}/children").read().split()]
        except OSError:
            break
    assert children, "the sweep did not start its worker"
    os.kill(proc.pid, signal.SIGKILL)  # at once: the worker is still importing
    proc.wait()

    def alive(pid: int) -> bool:
        try:
            return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
        except OSError:
            return False

    deadline = time.time() + 15
    while any(alive(c) for c in children) and time.time() < deadline:
        time.sleep(0.1)
    assert not any(alive(c) for c in children), f"worker {children} outlived its sweep driver"
    assert not list((tmp_path / "sweep").rglob("summary.json"))


def test_sigint_to_a_background_quickstart_stops_it(tmp_path):
    """`uid quickstart ... &` ignores SIGINT unless it says otherwise: kill -INT of its driver alone went on training
    (seen at step 2.1M of 3M 90 s later). It now stops as a Ctrl-C does: exit 130, the run stopped at a checkpoint."""
    from helpers import wait_for_step

    out = tmp_path / "qs"
    proc = subprocess.Popen(
        [sys.executable, "-m", "uidil.cli", "quickstart", "--methods", "gail", "--steps", "2000000", "--workers", "1"]
        + ["--out", str(out), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    run = out / "HalfCheetah-v5" / "D2" / "gail" / "seed0"
    try:
        wait_for_step(run, 5000, 1_500_000, proc)
        os.kill(proc.pid, signal.SIGINT)  # the driver alone, not its process group
        text, _ = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, text
    assert "interrupted" in text and "Traceback" not in text
    step = json.loads((run / "progress.json").read_text())["step"]
    assert step < 2_000_000 and not (run / "summary.json").exists()
