"""Helpers shared by the tests: a scripted sweep backend, and a check that two demonstration sets hold the same transitions."""

import json
import time
from collections.abc import Callable
from pathlib import Path

#: spec settings of a run that takes a few seconds, with a checkpoint at every evaluation (kill tests)
RESUMABLE_SETTINGS = """
[settings]
batch_size = 500
num_envs = 2
num_workers = 0
eval_every = 1000
eval_episodes = 2
checkpoint_every = 1000
hidden = [16, 16]
disc_updates = 2
"""


class ScriptedBackend:
    """Fails every attempt of the runs ``fails(name)`` picks (reporting ``error``), trains the rest in
    this process; counts the attempts of each run."""

    workers = 1

    def __init__(self, fails: Callable[[str], bool], error: str = "exit code 1") -> None:
        self.fails, self.error = fails, error
        self.attempts: dict[str, int] = {}

    def submit(self, root, name):
        from uidil.experiments.sweep import execute

        self.attempts[name] = self.attempts.get(name, 0) + 1
        if self.fails(name):
            return "failed"
        execute(root, name)
        return "ok"

    def poll(self, handle):
        return True, None if handle == "ok" else self.error

    def stop(self, handle):
        pass

    def close(self):
        pass


def assert_same_demos(a, b) -> None:
    """Every transition, flag, reward and source of ``a`` equals ``b``'s (next observations where known)."""
    import numpy as np

    for name in ("observations", "actions", "next_known", "terminated", "truncated", "source"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.next_observations[a.next_known], b.next_observations[b.next_known])
    assert (a.rewards is None) == (b.rewards is None)
    if a.rewards is not None:
        np.testing.assert_array_equal(a.rewards, b.rewards)
    assert a.source_names == b.source_names
    assert a.task == b.task


def wait_for_step(
    run: Path,
    lo: int,
    hi: int,
    proc,
    what: str = "stopped",
    timeout: float = 120.0,
    accept: Callable[[dict], bool] = lambda progress: True,
) -> dict:
    """Poll ``run/progress.json`` until its step is in [lo, hi) and ``accept(progress)``; returns it.
    Fails when ``proc`` (the process training the run) ends first."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            progress = json.loads((Path(run) / "progress.json").read_text())
        except (OSError, ValueError):
            progress = {}
        if lo <= int(progress.get("step", 0)) < hi and accept(progress):
            return progress
        assert proc.poll() is None, f"the run ended before it could be {what}"
        time.sleep(0.02)
    raise AssertionError(f"{run} did not reach step {lo} within {timeout:.0f} s")
