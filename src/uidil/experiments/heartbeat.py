"""A sweep's progress line: every ``$UIDIL_LOG_SECONDS`` seconds (default 30) while runs train, how many are done
and each running run's steps and last evaluation, read from the runs' heartbeats (``progress.json``)::

    [progress] 12/80 done, 0 failed, 2 running (4 min): HalfCheetah-v5/D2/gail/seed0 250,000/2,000,000, last
    evaluation 1523.4; HalfCheetah-v5/D2/uid-gail/seed0 waiting for its first evaluation

A Walker2d run of 2M steps takes ten minutes on a laptop; without this a sweep says nothing between its
``[start]`` and ``[done]`` lines.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


class SweepHeartbeat:
    """``event(kind, state)`` follows the sweep's events; inside ``with``, a thread calls ``say(line())``
    every ``every`` seconds (default ``$UIDIL_LOG_SECONDS``) while some run is running. ``budgets``: the runs
    this call has to train (name -> budget), those already finished left out."""

    def __init__(
        self, root: Path, budgets: dict[str, int], say: Callable[[str], None], every: float | None = None
    ) -> None:
        from uidil.algorithms.progress import log_seconds

        self.root, self.budgets, self.say = Path(root), budgets, say
        self.every = log_seconds() if every is None else every
        self.running: dict[str, None] = {}  # insertion-ordered
        self.done = self.failed = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._started = time.monotonic()

    def event(self, kind: str, state: Any) -> None:
        name = getattr(state, "name", None)
        if name is None:
            return
        with self._lock:
            if kind in ("start", "resume"):
                self.running[name] = None
            elif kind in ("done", "reused"):
                self.running.pop(name, None)
                self.done += 1
            elif kind in ("failed", "interrupted", "retry"):
                self.running.pop(name, None)
                self.failed += kind == "failed"

    def beat(self, name: str) -> str:
        """One running run: its steps of its budget and last evaluation (or that none came yet)."""
        try:
            beat = json.loads((self.root / name / "progress.json").read_text())
            step, ret = int(beat["step"]), beat.get("last_return")
        except (OSError, ValueError, KeyError, TypeError):
            return f"{name} waiting for its first evaluation"
        last = "" if ret is None else f", last evaluation {float(ret):.1f}"
        return f"{name} {step:,}/{self.budgets.get(name, 0):,}{last}"

    def line(self) -> str:
        with self._lock:
            running = list(self.running)
            done, failed = self.done, self.failed
        minutes = (time.monotonic() - self._started) / 60
        head = (
            f"[progress] {done} of {len(self.budgets)} to train done, {failed} failed, {len(running)} running "
            f"({minutes:.0f} min)"
        )
        return head + (": " + "; ".join(self.beat(n) for n in running) if running else "")

    def _loop(self) -> None:
        while not self._stop.wait(self.every if self.every > 0 else 1.0):
            if self.running:
                self.say(self.line())

    def __enter__(self) -> SweepHeartbeat:
        self._started = time.monotonic()
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
