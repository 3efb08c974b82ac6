"""``python -m uidil.experiments.worker SWEEP_DIR RUN``: train one run of a sweep in this process.

Started by the sweep driver (locally or inside a Ray task). It marks the run folder as running
while it lives, dies with its parent (Linux), and exits 2 with an ``error:`` line on bad input.
"""

from __future__ import annotations

import ctypes
import signal
import sys
from pathlib import Path


def _die_with_parent() -> None:
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG: a killed sweep takes its runs with it
    except (OSError, AttributeError):  # not Linux: the run goes on and the next sweep resumes it
        pass


def main(argv: list[str]) -> int:
    from uidil.errors import RunInterrupted, UidError
    from uidil.experiments.sweep import execute, lock, unlock
    from uidil.fileio import disk_full, disk_full_message

    root, name = Path(argv[0]), argv[1]
    _die_with_parent()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        lock(root / name)
        summary = execute(root, name)
    except UidError as exc:
        print(f"error: {' '.join(str(exc).split())}", flush=True)
        return 2
    except OSError as exc:
        if not disk_full(exc):
            raise
        print(f"error: {disk_full_message(exc)}", flush=True)
        return 2
    except RunInterrupted as exc:
        print(str(exc), flush=True)
        return exc.exit_code
    finally:
        unlock(root / name)
    print(f"done: {name} final return {summary.get('final_return')}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
