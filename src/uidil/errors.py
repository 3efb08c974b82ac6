"""One exception type for every user-facing mistake.

The command line turns a :class:`UidError` into a one-line ``error: ...`` message and exit code 2,
so every check that can fail on bad input raises it *before* anything is trained or written.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class UidError(ValueError):
    """Bad input or configuration; the message says what was wrong and how to fix it."""


def unknown_name(kind: str, name: str, valid: Iterable[str]) -> UidError:
    """An error for a name that does not exist, listing the closest valid names."""
    valid = sorted(valid)
    lower = {v.lower(): v for v in valid}
    # case-insensitive: 'GAIL' suggests 'gail' first, 'halfcheetah-v5' 'HalfCheetah-v5'
    close = [lower[c] for c in difflib.get_close_matches(name.lower(), list(lower), n=3, cutoff=0.4)]
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    return UidError(f"unknown {kind} {name!r}.{hint} Valid: {', '.join(valid)}.")


class RunInterrupted(Exception):
    """A run stopped by SIGINT or SIGTERM after saving its checkpoint; ``exit_code`` is 128 + the signal."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


class TrainingDiverged(UidError):
    """A loss, the reward or a network's parameters became NaN or infinite during training."""
