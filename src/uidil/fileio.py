"""Atomic writes: a result is written beside its destination and renamed over it only when complete,
so an interrupted or failed write never leaves a corrupt or half-written file behind."""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s folder; when the block succeeds, it replaces ``path``
    (with the permissions a newly created file would get), otherwise it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as exc:
        full = no_space(exc, path.parent)
        Path(tmp).unlink(missing_ok=True)
        if full:
            from uidil.errors import UidError

            raise UidError(
                f"no space left on the device of {path.parent} while writing {path.name}: "
                f"free some space, then run the same command again (a run resumes with --resume, "
                f"a sweep where it stopped); nothing already written was changed"
            ) from exc
        raise


#: below this many free bytes a failed write is taken to be a full disk (torch.save reports one as a
#: RuntimeError about the write position, h5py as a bare OSError)
LOW_SPACE = 1 << 20


def no_space(exc: BaseException, folder: Path) -> bool:
    """Whether ``exc``, raised while writing into ``folder``, means that its device is full."""
    if disk_full(exc):
        return True
    if not isinstance(exc, (OSError, RuntimeError)):
        return False
    try:
        return shutil.disk_usage(folder).free < LOW_SPACE
    except OSError:
        return False


def disk_full(exc: BaseException) -> bool:
    """Whether ``exc`` is the operating system saying that a device (or a quota) is full."""
    return isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT)


def disk_full_message(exc: OSError) -> str:
    where = f" while writing {exc.filename}" if exc.filename else ""
    return (
        f"no space left on the device{where}: free some space, then run the same command again "
        f"(a run resumes with --resume, a sweep where it stopped); nothing already written was changed"
    )


def die_with_parent(sig: int | None = None) -> None:
    """Ask the kernel to send this process ``sig`` (default SIGKILL) when its parent dies (Linux
    ``prctl(PR_SET_PDEATHSIG)``; nothing elsewhere), and exit at once if the parent is already gone:
    an environment worker or a sweep's run must not live on, orphaned, after a ``kill -9`` of the
    process that started it."""
    import ctypes
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL if sig is None else sig), 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent or parent == 1:  # the parent died before the request took effect
        os._exit(1)


# ----------------------------------------------------------------------------- loading without running code


def _numpy_safe_globals() -> list[Any]:
    """The few NumPy names a checkpoint needs beyond torch's own (arrays, their dtypes, NumPy scalars: RNG
    states, environment snapshots, normaliser statistics), each under the module name pickles use for it
    (``numpy.core`` in files of NumPy 1 and 2, ``numpy._core`` in NumPy 2's own). Loading them constructs
    arrays only: an object array's items go through the same restricted unpickler."""
    import numpy as np

    try:
        from numpy._core import multiarray
    except ImportError:  # NumPy 1
        from numpy.core import multiarray  # type: ignore[no-redef]
    out: list[Any] = [np.ndarray, np.dtype]
    for module in ("numpy.core.multiarray", "numpy._core.multiarray"):
        # numpy's stubs leave out the pickle helpers _reconstruct and scalar, which multiarray has at run time
        out += [(multiarray._reconstruct, f"{module}._reconstruct"), (multiarray.scalar, f"{module}.scalar")]  # type: ignore[attr-defined]
    dtypes = getattr(np, "dtypes", None)  # NumPy >= 1.25: a dtype pickles as its class, e.g. Float64DType
    if dtypes is not None:
        out += [getattr(dtypes, n) for n in dir(dtypes) if n.endswith("DType") and n != "StringDType"]
    return out


def load_torch_data(path: str | os.PathLike, what: str = "file") -> Any:
    """``torch.load`` that never runs code from the file: ``weights_only=True`` (tensors, numbers, strings,
    lists, tuples, dicts) plus NumPy arrays and scalars, on the CPU. A file holding anything else (a pickled
    function or object, as a malicious file would) is refused in one line without executing it, as is a
    corrupt or foreign one."""
    import pickle

    import torch

    from uidil.errors import UidError

    path = Path(path)
    try:
        with torch.serialization.safe_globals(_numpy_safe_globals()):
            return torch.load(path, weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as exc:
        text = str(exc)
        if "GLOBAL" not in text:  # not uidil's kind of data: corrupt, or an opcode the restricted loader refuses
            why = next((ln.strip() for ln in text.splitlines() if "Unsupported" in ln), "")
            why = why or (text.splitlines() or [""])[0]
            raise UidError(
                f"cannot read {path} ({what}): corrupt or not a torch file uidil wrote ({why}); nothing in it was executed"
            ) from None
        found = next(ln.strip() for ln in text.splitlines() if "GLOBAL" in ln)
        name = found.split("GLOBAL", 1)[1].split()[0]
        raise UidError(
            f"refused to load {path} ({what}): it holds {name}, which uidil never writes (a file made by other "
            f"code, possibly to run commands on this machine); nothing in it was executed. uidil loads only "
            f"tensors, arrays, numbers and strings: load only files from people you trust"
        ) from None
    except FileNotFoundError:
        raise UidError(f"{path} ({what}) does not exist") from None
    except Exception as exc:  # noqa: BLE001 - torch raises many kinds for a truncated or foreign file
        first = (str(exc).splitlines() or [""])[0]
        raise UidError(
            f"cannot read {path} ({what}; corrupt or not a torch file): {type(exc).__name__}: {first}"
        ) from None
