"""Progress of one run on stderr.

On a terminal, a rich progress bar. Anywhere else (``nohup``, a batch scheduler, a sweep worker
writing to a log file) one plain line every ``UIDIL_LOG_SECONDS`` seconds (default 30), and one at
the start and at the end, e.g.::

    uid-gail HalfCheetah-v5 seed 0: step 250,000/1,000,000, return 1523.4, 15,812 steps/s, 31 s
"""

from __future__ import annotations

import os
import sys
import time
from typing import IO, TYPE_CHECKING

from uidil.errors import UidError

if TYPE_CHECKING:
    from rich.progress import Progress, TaskID

LOG_SECONDS_ENV = "UIDIL_LOG_SECONDS"
DEFAULT_LOG_SECONDS = 30.0


def log_seconds() -> float:
    """Seconds between plain progress lines: ``$UIDIL_LOG_SECONDS``, default 30."""
    raw = os.environ.get(LOG_SECONDS_ENV, "").strip()
    if not raw:
        return DEFAULT_LOG_SECONDS
    try:
        value = float(raw)
    except ValueError:
        raise UidError(f"{LOG_SECONDS_ENV} must be a number of seconds, got {raw!r}") from None
    if not value >= 0:
        raise UidError(f"{LOG_SECONDS_ENV} must be >= 0, got {raw!r}")
    return value


def _fmt_return(ret: float | None) -> str:
    return "-" if ret is None else f"{ret:.1f}"


class ProgressReporter:
    """``start``, ``update`` (as often as you like; it rate-limits itself) and ``stop``.

    ``label``: who is training (method, task, seed); ``total``: the step budget; ``unit``: what a
    step is ("step": environment steps; "gradient step" for offline methods). ``enabled=False`` prints
    nothing. ``stream`` (default stderr) and ``tty`` (default: whether the stream is a terminal)
    choose between the bar and plain lines. ``evaluations=False``: work without evaluations (scoring a
    set), so no "last evaluation" column.
    """

    def __init__(
        self,
        enabled: bool,
        label: str,
        total: int,
        unit: str = "step",
        stream: IO[str] | None = None,
        tty: bool | None = None,
        evaluations: bool = True,
    ) -> None:
        self.enabled, self.label, self.total, self.unit = enabled, label, total, unit
        self.evaluations = evaluations
        self.note: str | None = None
        self.stream = stream if stream is not None else sys.stderr
        if tty is None:
            isatty = getattr(self.stream, "isatty", None)
            tty = bool(isatty and isatty())
        self.tty = tty
        self.every = log_seconds() if enabled and not tty else 0.0
        self._bar: Progress | None = None
        self._task: TaskID | None = None
        self._last_line = 0.0
        self._started = time.monotonic()

    def start(self, step: int = 0) -> None:
        if not self.enabled:
            return
        self._started = time.monotonic()
        if self.tty:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self._bar = Progress(
                TextColumn(f"[bold]{self.label}[/]"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[sps]} " + self.unit + "s/s"),
                TextColumn("last evaluation {task.fields[ret]}" if self.evaluations else ""),
                TimeRemainingColumn(),
                console=Console(file=self.stream),
                transient=False,
            )
            self._bar.start()
            self._task = self._bar.add_task("train", total=self.total, completed=step, ret="-", sps="-")
            return
        self._line(f"start at {self.unit} {step:,}/{self.total:,}")
        self._last_line = time.monotonic()

    def update(
        self, step: int, last_return: float | None, per_second: float | None = None, note: str | None = None
    ) -> None:
        """``note``: what the run is doing besides its steps (e.g. bc-select's "selection rollouts 4/13"), shown
        until the next update without one."""
        if not self.enabled:
            return
        self.note = note
        if self._bar is not None:
            assert self._task is not None  # start() sets both
            self._bar.update(
                self._task,
                completed=min(step, self.total),
                ret=_fmt_return(last_return) + ("" if note is None else f", {note}"),
                sps="-" if per_second is None else f"{per_second:,.0f}",
            )
            return
        now = time.monotonic()
        if now - self._last_line >= self.every:
            self._last_line = now
            self._line(self._status(step, last_return, per_second))

    def stop(
        self, step: int, last_return: float | None, per_second: float | None = None, finished: bool = True
    ) -> None:
        """The end line (``finished=False``: training stopped early, e.g. on an error or Ctrl-C)."""
        if not self.enabled:
            return
        if self._bar is not None:
            self.update(step, last_return, per_second)
            self._bar.stop()
            self._bar = None
            return
        self._line(("done, " if finished else "stopped, ") + self._status(step, last_return, per_second))

    def _status(self, step: int, last_return: float | None, per_second: float | None) -> str:
        speed = "" if per_second is None else f", {per_second:,.0f} {self.unit}s/s"
        last = f", last evaluation {_fmt_return(last_return)}" if self.evaluations else ""
        note = "" if self.note is None else f", {self.note}"
        return f"{self.unit} {step:,}/{self.total:,}{last}{speed}{note}, {time.monotonic() - self._started:,.0f} s"

    def _line(self, text: str) -> None:
        print(f"{self.label}: {text}", file=self.stream, flush=True)
