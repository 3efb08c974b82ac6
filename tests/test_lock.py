"""One run folder, one writer: an OS file lock held while a process trains into a folder."""

import subprocess
import sys
import textwrap
import time

import pytest

from uidil.algorithms.run import train_run
from uidil.config import TrainConfig
from uidil.errors import UidError
from uidil.runs import RunDir

HOLD = textwrap.dedent("""
    import sys, time
    from uidil.runs import RunDir
    RunDir(sys.argv[1]).acquire()
    print("held", flush=True)
    time.sleep(60)
""")


@pytest.fixture
def other_writer(tmp_path):
    """A second process that holds the lock of a run folder (as a run still training does)."""
    procs = []

    def start(folder):
        p = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdout=subprocess.PIPE, text=True)
        assert p.stdout.readline().strip() == "held"
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.kill()
        p.wait()


def test_a_second_writer_is_refused_with_the_pid_that_holds_the_folder(d2_demos, tmp_path, other_writer):
    out = tmp_path / "run"
    cfg = TrainConfig.from_preset("fast", method="gail", demos=str(d2_demos), out=str(out), steps=1000)
    train_run(cfg, progress=False)
    before = (out / "metrics.jsonl").read_text()
    p = other_writer(out)
    for kwargs in ({"resume": True}, {"overwrite": True}):
        more = TrainConfig.from_preset("fast", method="gail", demos=str(d2_demos), out=str(out), steps=3000)
        with pytest.raises(UidError, match=f"process {p.pid}"):
            train_run(more, progress=False, **kwargs)
    assert (out / "metrics.jsonl").read_text() == before  # nothing of the run was touched
    assert RunDir(out).holder() == p.pid


def test_the_lock_dies_with_its_process(d2_demos, tmp_path, other_writer):
    out = tmp_path / "run"
    p = other_writer(out)
    assert RunDir(out).holder() == p.pid
    p.kill()
    p.wait()
    deadline = time.time() + 5
    while RunDir(out).holder() is not None and time.time() < deadline:
        time.sleep(0.05)
    assert RunDir(out).holder() is None  # a killed writer leaves no stale lock
    cfg = TrainConfig.from_preset("fast", method="bc", demos=str(d2_demos), out=str(out))
    assert train_run(cfg, overwrite=True, progress=False)["steps"] > 0


def test_a_finished_run_releases_its_folder(d2_demos, tmp_path):
    out = tmp_path / "run"
    train_run(TrainConfig.from_preset("fast", method="bc", demos=str(d2_demos), out=str(out)), progress=False)
    assert RunDir(out).holder() is None
    train_run(
        TrainConfig.from_preset("fast", method="bc", demos=str(d2_demos), out=str(out), seed=1),
        overwrite=True,
        progress=False,
    )
