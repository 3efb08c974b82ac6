"""Run folders: ``config.json``, ``metrics.jsonl`` (one row per evaluation) mirrored as TensorBoard
scalars in ``tb/``, ``progress.json`` (a heartbeat rewritten at every evaluation), ``checkpoints/``,
``summary.json``. Files are written atomically so an interrupted run never leaves a corrupt one.

One writer per folder: a process that trains into a folder holds an exclusive OS file lock on its
``.lock`` file (``flock``; the lock dies with the process, so a killed run leaves nothing stale) for as
long as it writes; a second writer (``--resume``, ``--overwrite``, a sweep worker) is refused with the
PID that holds it (:meth:`RunDir.writing`)."""

from __future__ import annotations

import json
import math
import os
import shutil
import socket
import sys
import time
from pathlib import Path
from typing import Any

import torch

from uidil.errors import UidError
from uidil.fileio import atomic_path, disk_full

LOCK_FILE = ".lock"
#: the file that makes a folder a uidil run folder (written when uidil creates or first trains into it): a command
#: trains, overwrites or deletes only in a folder that is absent, empty, or holds it (or, for runs made before it
#: existed, a config.json of uidil's)
RUN_MARKER = ".uidil-run"
#: the same for a sweep folder
SWEEP_MARKER = ".uidil-sweep"
MARKER_FORMAT = 1


def write_marker(folder: Path, name: str) -> None:
    """Mark ``folder`` as made by uidil (``name``: :data:`RUN_MARKER` or :data:`SWEEP_MARKER`); kept if there."""
    path = Path(folder) / name
    if not path.exists():
        atomic_write_text(path, json.dumps({"format": MARKER_FORMAT, "made_by": "uidil"}) + "\n")


def _json_dict(path: Path) -> dict[str, Any] | None:
    try:
        value = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def foreign_entries(folder: Path, marker: str, legacy: Any = None) -> list[str]:
    """The names in ``folder`` that make it a folder uidil did not make (empty: absent, empty, marked with
    ``marker``, or ``legacy(folder)`` true, a folder of an earlier version), at most 6."""
    folder = Path(folder)
    if not folder.is_dir() or (folder / marker).is_file() or (legacy is not None and legacy(folder)):
        return []
    names = []
    for entry in folder.iterdir():
        if entry.name == LOCK_FILE:  # uidil's own lock (a writer that died before its first file)
            continue
        names.append(entry.name)
        if len(names) == 6:
            break
    return sorted(names)


def legacy_run(folder: Path) -> bool:
    """A run folder of a version before :data:`RUN_MARKER`: its config.json is uidil's."""
    cfg = _json_dict(Path(folder) / "config.json")
    return cfg is not None and {"uidil_version", "method", "task"} <= cfg.keys()


def refuse_foreign(folder: Path, marker: str, legacy: Any, what: str) -> None:
    """Refuse (:class:`UidError`) a folder with files uidil did not write, before anything is written."""
    names = foreign_entries(folder, marker, legacy)
    if names:
        raise UidError(
            f"--out {folder} holds files that uidil did not write ({', '.join(names)}{', ...' if len(names) == 6 else ''}):"
            f" {what} goes into a new or empty folder, or one uidil made; nothing was changed. Choose another --out"
        )


#: a finished run's metrics as a study keeps them (``uid report --keep-runs``, :func:`kept_metrics`): xz of
#: ``metrics.jsonl`` with numbers at 7 significant digits, read the same way (:meth:`RunDir.read_metrics`);
#: a run that trains on writes ``metrics.jsonl``
METRICS_KEPT = "metrics.jsonl.xz"
#: significant digits of a kept run's numbers: float32's (the losses are float32; a return's 7th digit is
#: far below the spread of a seed)
KEPT_DIGITS = 7


def kept_metrics(text: str) -> bytes:
    """``metrics.jsonl`` text as a study keeps it (:func:`kept_metrics_text`), xz-compressed (the same bytes for
    the same rows)."""
    import lzma

    return lzma.compress(kept_metrics_text(text).encode(), preset=9)


def kept_metrics_text(text: str) -> str:
    """``metrics.jsonl`` text with every float at :data:`KEPT_DIGITS` significant digits. Rows that do not parse
    (a line cut by an interruption) are dropped, as :meth:`RunDir.read_metrics` drops them."""

    def short(v: Any) -> Any:
        return float(f"{v:.{KEPT_DIGITS}g}") if isinstance(v, float) and math.isfinite(v) else v

    rows = []
    for line in text.splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict):
            rows.append(json.dumps({k: short(v) for k, v in row.items()}) + "\n")
    return "".join(rows)


#: a study's kept runs, one archive beside its report (``uid report --keep-runs``): ``runs/<run>/...`` inside,
#: read wherever a ``runs/`` folder is (:func:`open_runs`)
RUNS_ARCHIVE = "runs.tar.xz"


def open_runs(path: str | os.PathLike) -> Path:
    """``path`` as a folder that can be read: itself when it exists, else, when it lies under a ``runs/`` folder
    kept as ``runs.tar.xz`` beside it, the same place in that archive unpacked (once per archive's content,
    into a cache folder). Other paths come back as given (the caller says they do not exist)."""
    p = Path(path)
    if p.exists():
        return p
    for up in (p, *p.parents):
        archive = up.parent / RUNS_ARCHIVE
        if up.name == "runs" and archive.is_file():
            return unpack_runs(archive) / p.relative_to(up)
    return p


def unpacked_from(path: str | os.PathLike) -> tuple[Path, Path] | None:
    """(the kept-runs archive, the place in its ``runs/`` folder) of a path inside an unpacked archive
    (:func:`open_runs`), or None for any other path."""
    p = Path(path)
    for up in (p, *p.parents):
        marker = up.parent / ".complete"
        if up.name == "runs" and up.parent.parent.name == "kept-runs" and marker.is_file():
            try:
                return Path(marker.read_text().strip()), p.relative_to(up)
            except OSError:
                return None
    return None


def kept_path(path: str | os.PathLike) -> Path:
    """Where ``path`` is kept: a run folder inside an unpacked kept-runs archive (:func:`open_runs`) as the place
    in the archive's ``runs/`` folder it came from (relative to the working folder where it lies under it), so a
    report remade from an archive names its runs the same on every machine; other paths as given."""
    p = Path(path)
    where = unpacked_from(p)
    if where is None:
        return p
    kept = where[0].parent / "runs" / where[1]
    try:
        return kept.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        return kept


def _cache_root() -> Path:
    import tempfile

    base = os.environ.get("UIDIL_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "uidil"
    )
    try:
        Path(base).mkdir(parents=True, exist_ok=True)
        return Path(base)
    except OSError:
        return Path(tempfile.gettempdir()) / "uidil-cache"


def unpack_runs(archive: Path) -> Path:
    """The ``runs/`` folder of a kept-runs archive, unpacked into the cache (keyed by the archive's SHA-256)."""
    import tarfile

    digest = file_sha256(archive)[:16]
    dest = _cache_root() / "kept-runs" / digest
    if not (dest / ".complete").exists():
        tmp = dest.with_name(f".{digest}.{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        try:
            with tarfile.open(archive, "r:xz") as tar:
                tar.extractall(tmp, filter="data")
        except (tarfile.TarError, OSError, EOFError) as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            raise UidError(f"{archive} is not a readable kept-runs archive ({exc}); restore it from git") from None
        (tmp / "runs").mkdir(exist_ok=True)
        (tmp / ".complete").write_text(str(archive) + "\n")
        shutil.rmtree(dest, ignore_errors=True)
        try:
            os.replace(tmp, dest)
        except OSError:  # another process unpacked it first
            shutil.rmtree(tmp, ignore_errors=True)
    return dest / "runs"


def pack_runs(folder: Path, archive: Path) -> int:
    """Write ``folder`` (a ``runs/`` tree) into ``archive`` as ``runs/...``, keeping the members of an existing
    archive that ``folder`` does not replace; deterministic (sorted, no times or owners: the same bytes for
    the same files). Returns the number of run folders (``config.json``) in the archive."""
    import io
    import tarfile

    files: dict[str, bytes] = {}
    if archive.is_file():
        base = unpack_runs(archive)
        for f in sorted(base.rglob("*")):
            if f.is_file():
                files[str(Path("runs") / f.relative_to(base))] = f.read_bytes()
    for f in sorted(Path(folder).rglob("*")):
        if f.is_file():
            files[str(Path("runs") / f.relative_to(folder))] = f.read_bytes()
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:xz", preset=9) as tar:
        for name in sorted(files):
            info = tarfile.TarInfo(name)
            info.size, info.mtime, info.mode = len(files[name]), 0, 0o644
            tar.addfile(info, io.BytesIO(files[name]))
    with atomic_path(archive) as tmp:
        tmp.write_bytes(buf.getvalue())
    return sum(1 for n in files if n.endswith("/config.json"))


#: the small files of a finished run: what a report keeps and a sweep takes back (``--reuse``)
RUN_FILES = ("config.json", "metrics.jsonl", METRICS_KEPT, "summary.json", "expert.json", "reused.json")
#: run folders this process holds the lock of (resolved path -> file descriptor)
_HELD: dict[str, int] = {}


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes (hex)."""
    import hashlib

    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as exc:
        raise UidError(f"cannot read {path}: {exc.strerror or exc}") from None
    return h.hexdigest()


def atomic_write_text(path: Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def atomic_torch_save(obj: Any, path: Path) -> None:
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def json_kind(value: Any) -> str:
    """A parsed JSON value's kind in words (``a list``, ``a string``, ...)."""
    kinds = {dict: "an object", list: "a list", str: "a string", bool: "true or false", type(None): "null"}
    return kinds.get(type(value), "a number")


def read_json_file(path: Path) -> tuple[Any, str | None]:
    """(parsed JSON, None), or (None, what is wrong: not readable, not UTF-8 text, not JSON)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        return None, f"it cannot be read ({exc.strerror or exc})"
    try:
        return json.loads(data.decode("utf-8")), None
    except UnicodeDecodeError as exc:
        return None, f"it is not UTF-8 text ({exc.reason} at byte {exc.start})"
    except json.JSONDecodeError as exc:
        return None, f"it is not JSON ({exc})"


#: the longest file name most file systems allow, in bytes (NAME_MAX)
NAME_MAX = 255


def _too_long(path: Path) -> str | None:
    """Why ``path`` cannot be a folder because of its length (a name over :data:`NAME_MAX` bytes), or None."""
    for part in path.parts:
        if len(os.fsencode(part)) > NAME_MAX:
            short = part if len(part) <= 40 else part[:20] + "..." + part[-10:]
            return (
                f"the name {short!r} is {len(os.fsencode(part))} bytes long, more than the {NAME_MAX} a file "
                f"name may have"
            )
    return None


class RunDir:
    """A run folder. ``create`` refuses a folder that already holds a run unless ``overwrite``."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    @property
    def config_path(self) -> Path:
        return self.path / "config.json"

    @property
    def metrics_path(self) -> Path:
        return self.path / "metrics.jsonl"

    @property
    def summary_path(self) -> Path:
        return self.path / "summary.json"

    @property
    def checkpoint_path(self) -> Path:
        return self.path / "checkpoints" / "latest.pt"

    @property
    def best_path(self) -> Path:
        """The policy of the best evaluation so far (``{"policy", "step", "eval_return"}``; BCND adds
        ``"ensemble"``), rewritten whenever an evaluation beats every earlier one."""
        return self.path / "checkpoints" / "best.pt"

    def save_best(self, state: dict[str, Any], step: int, eval_return: float, returns_before: list[float]) -> None:
        """Keep ``state`` as ``best.pt`` when ``eval_return`` beats every return in ``returns_before``."""
        if not returns_before or eval_return > max(returns_before) or not self.best_path.exists():
            atomic_torch_save({**state, "step": int(step), "eval_return": float(eval_return)}, self.best_path)

    @property
    def progress_path(self) -> Path:
        return self.path / "progress.json"

    @property
    def tensorboard_path(self) -> Path:
        return self.path / "tb"

    @property
    def inputs_path(self) -> Path:
        """``inputs.json``: the content hash of the demonstration file the run trains on (``--resume``
        refuses a changed file, whatever its path)."""
        return self.path / "inputs.json"

    def write_inputs(self, demos: str | None) -> None:
        info = {"demos": demos, "demos_sha256": file_sha256(demos) if demos else None}
        atomic_write_text(self.inputs_path, json.dumps(info, indent=2) + "\n")

    def check_inputs(self, demos: str | None) -> None:
        """Refuse to resume on a demonstration file whose content differs from the one the run started
        with (runs made before ``inputs.json`` existed are not checked)."""
        try:
            recorded = json.loads(self.inputs_path.read_text())
        except (OSError, json.JSONDecodeError):
            return
        want = recorded.get("demos_sha256")
        if not want or not demos:
            return
        got = file_sha256(demos)
        if got != want:
            raise UidError(
                f"the demonstration file {demos} has changed since {self.path} started (its content "
                f"hash differs from the one in inputs.json): resuming would train on other data; put "
                f"the original file back, or start a new run with another --out"
            )

    @property
    def lock_path(self) -> Path:
        return self.path / LOCK_FILE

    def holder(self) -> int | None:
        """The PID of the process writing this folder, or None when none is."""
        import fcntl

        if str(self.path.resolve()) in _HELD:
            return os.getpid()
        try:
            fd = os.open(self.lock_path, os.O_RDONLY)
        except OSError:
            return None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                text = os.read(fd, 32).decode(errors="replace").strip()
                return int(text) if text.isdigit() else -1
            fcntl.flock(fd, fcntl.LOCK_UN)
            return None
        finally:
            os.close(fd)

    def acquire(self) -> None:
        """Take the folder's write lock (making the folder if needed), or fail naming the PID holding it.
        Held until :meth:`release` or the end of this process."""
        import fcntl

        key = str(self.path.resolve())
        if key in _HELD:
            return
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            if disk_full(exc):
                raise UidError(
                    f"no space left on the device of {self.path} while writing {LOCK_FILE}: free some "
                    f"space, then run the same command again; nothing already written was changed"
                ) from None
            raise UidError(
                f"cannot write the run folder {self.path}: {exc.strerror or exc}; choose another --out"
            ) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            text = os.read(fd, 32).decode(errors="replace").strip()
            os.close(fd)
            who = f"process {text}" if text.isdigit() else "another process"
            raise UidError(
                f"{self.path} is being written by {who} (it holds {self.lock_path}); wait for it to end "
                f"or stop it, or choose another --out"
            ) from None
        try:  # the holder's PID, for the message a second writer gets (the lock holds without it)
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        except OSError:
            pass
        _HELD[key] = fd

    def discard_failed_start(self, had_files: bool) -> bool:
        """After a start that failed before the run had anything to keep (no checkpoint, no summary): remove
        what the start wrote (configuration, inputs, progress, metrics, TensorBoard files, a best
        checkpoint, the lock), and the folder itself when it held nothing before (``had_files`` False),
        so that the next try is not refused as "a run already there". Never touches other files.
        Returns whether it removed anything."""
        if self.checkpoint_path.exists() or self.summary_path.exists() or not self.path.is_dir():
            return False
        for p in (self.config_path, self.inputs_path, self.progress_path, self.metrics_path, self.best_path):
            p.unlink(missing_ok=True)
        shutil.rmtree(self.tensorboard_path, ignore_errors=True)
        for d in (self.checkpoint_path.parent,):
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()
        self.release()
        (self.path / LOCK_FILE).unlink(missing_ok=True)
        if not had_files:  # this start made the folder: its marker goes with it
            (self.path / RUN_MARKER).unlink(missing_ok=True)
        if not had_files and not any(self.path.iterdir()):
            self.path.rmdir()
        return True

    def release(self) -> None:
        fd = _HELD.pop(str(self.path.resolve()), None)
        if fd is not None:
            os.close(fd)  # closing the descriptor drops the flock

    def writing(self) -> Any:
        """A context that holds the write lock (:meth:`acquire`) and releases it at the end."""
        import contextlib

        @contextlib.contextmanager
        def held():
            fresh = str(self.path.resolve()) not in _HELD
            self.acquire()
            try:
                yield self
            finally:
                if fresh:
                    self.release()

        return held()

    def check_new(self, overwrite: bool = False) -> None:
        """Fail before training if this folder holds a run (so nothing is lost by accident) or files that
        uidil did not write (then neither a new run nor --overwrite may touch it)."""
        too_long = _too_long(self.path)  # the file system refuses even to look it up
        if too_long:
            raise UidError(f"cannot make the run folder {self.path}: {too_long}; choose a shorter --out")
        if self.path.exists() and not self.path.is_dir():
            raise UidError(f"--out {self.path} exists and is not a folder")
        refuse_foreign(self.path, RUN_MARKER, legacy_run, "a run")
        if self.config_path.exists() and not overwrite:
            raise UidError(
                f"{self.path} already holds a run; pass --overwrite to replace it, --resume to "
                f"continue it, or choose another --out"
            )
        pid = self.holder() if self.path.is_dir() else None
        if pid is not None and pid != os.getpid():
            raise UidError(
                f"{self.path} is being written by process {pid}; --overwrite cannot replace a run "
                f"that is training: wait for it to end or stop it, or choose another --out"
            )

    def create(self, config_json: str, overwrite: bool = False) -> None:
        self.check_new(overwrite)  # also refuses a name too long, before mkdir makes the folders above it
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UidError(
                f"cannot make the run folder {self.path}: {exc.strerror or exc}; choose another --out"
            ) from None
        self.acquire()  # held until the process ends or the trainer releases it
        write_marker(self.path, RUN_MARKER)
        if overwrite:
            for p in (
                self.metrics_path,
                self.path / METRICS_KEPT,
                self.summary_path,
                self.checkpoint_path,
                self.best_path,
                self.progress_path,
            ):
                p.unlink(missing_ok=True)
            shutil.rmtree(self.tensorboard_path, ignore_errors=True)
        atomic_write_text(self.config_path, config_json + "\n")

    def append_metrics(self, row: dict[str, Any]) -> None:
        self.unpack_metrics()
        with open(self.metrics_path, "a") as f:
            f.write(json.dumps(row) + "\n")
            f.flush()

    def metrics_text(self) -> str:
        """The metrics rows as text: ``metrics.jsonl``, or ``metrics.jsonl.xz`` (a kept run) when there is no
        plain file; empty when neither exists."""
        if self.metrics_path.exists():
            return self.metrics_path.read_text()
        gz = self.path / METRICS_KEPT
        if gz.exists():
            import lzma

            try:
                return lzma.decompress(gz.read_bytes()).decode()
            except (lzma.LZMAError, EOFError, UnicodeDecodeError) as exc:
                raise UidError(
                    f"{gz} is not a readable xz file ({exc}); restore it from git or remake the run"
                ) from None
        return ""

    def read_metrics(self) -> list[dict[str, Any]]:
        """The metrics rows (a line cut by an interruption is dropped). Raises UidError for a file that is not
        UTF-8 text or holds a row that is not an object with a numeric ``step``."""
        try:
            text = self.metrics_text()
        except UnicodeDecodeError as exc:
            raise UidError(
                f"{self.metrics_path} is corrupt: not UTF-8 text ({exc.reason} at byte {exc.start}); "
                f"restore it from a copy of the run, or remake the run"
            ) from None
        name = self.metrics_path if self.metrics_path.exists() else self.path / METRICS_KEPT
        rows = []
        for n, line in enumerate(text.splitlines(), 1):
            line = line.strip()
            if not line:
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError:  # a line cut by an interruption
                continue
            step = row.get("step") if isinstance(row, dict) else None
            if not isinstance(row, dict) or not (step is None or _is_number(step)):
                what = f"its step is {step!r}, not a number" if isinstance(row, dict) else "it is not a JSON object"
                raise UidError(
                    f"{name} is corrupt: line {n} is not a metrics row ({what}); "
                    f"restore it from a copy of the run, or remake the run"
                )
            rows.append(row)
        return rows

    def unpack_metrics(self) -> None:
        """A kept run's ``metrics.jsonl.xz`` as ``metrics.jsonl`` (before a run appends to it)."""
        gz = self.path / METRICS_KEPT
        if gz.exists() and not self.metrics_path.exists():
            atomic_write_text(self.metrics_path, self.metrics_text())
            gz.unlink()

    def truncate_metrics(self, max_step: int) -> None:
        """Drop rows logged after ``max_step`` (used when resuming from an earlier checkpoint)."""
        self.unpack_metrics()
        rows = [r for r in self.read_metrics() if r.get("step", 0) <= max_step]
        atomic_write_text(self.metrics_path, "".join(json.dumps(r) + "\n" for r in rows))

    def read_config(self) -> dict[str, Any]:
        """The run's ``config.json``, checked to be a stored configuration (:func:`uidil.config.stored_config_problem`):
        UidError naming the file and what is wrong otherwise."""
        from uidil.config import stored_config_problem

        try:
            found = self.config_path.exists()
        except OSError as exc:  # a name too long, say
            raise UidError(f"{self.path} is not a run folder: {exc.strerror or exc}") from None
        if not found:
            raise UidError(f"{self.path} is not a run folder (no config.json)")
        value, problem = read_json_file(self.config_path)
        problem = problem or stored_config_problem(value)
        if problem:
            raise UidError(
                f"{self.config_path} is not a uidil run configuration: {problem}; correct the file or restore it "
                f"from a copy of the run, or remake the run"
            )
        return value

    def read_summary(self) -> dict[str, Any] | None:
        """The run's ``summary.json`` (None before the run finished); UidError when it is not a JSON object."""
        if not self.summary_path.exists():
            return None
        value, problem = read_json_file(self.summary_path)
        if problem is None and not isinstance(value, dict):
            problem = f"it holds {json_kind(value)}, not an object"
        if problem:
            raise UidError(
                f"{self.summary_path} is corrupt: {problem}; restore it from a copy of the run, or remake the run"
            )
        return value

    def write_summary(self, summary: dict[str, Any]) -> None:
        atomic_write_text(self.summary_path, json.dumps(summary, indent=2) + "\n")

    def write_progress(self, step: int, steps: int, last_return: float | None) -> None:
        """The heartbeat a sweep's status command reads: where the run is, when, and who runs it."""
        beat = {
            "step": int(step),
            "steps": int(steps),
            "last_return": last_return,
            "time": time.time(),
            "pid": os.getpid(),
            "host": socket.gethostname(),
        }
        atomic_write_text(self.progress_path, json.dumps(beat) + "\n")

    def read_progress(self) -> dict[str, Any] | None:
        try:
            return json.loads(self.progress_path.read_text())
        except (OSError, json.JSONDecodeError):
            return None


class MetricsLog:
    """Appends metrics rows to ``metrics.jsonl`` and mirrors every numeric value of a row as a
    TensorBoard scalar at the row's ``step`` in ``<run>/tb/`` (``tensorboard --logdir SWEEP_DIR``
    watches a whole sweep). Rows are written at evaluations only, and the event file is flushed with
    each row, so the cost is a few writes per evaluation.

    ``resume_step``: when continuing a run, TensorBoard hides the earlier session's events after
    this step (the rows that ``truncate_metrics`` dropped). Without the ``tensorboard`` package the
    log is ``metrics.jsonl`` alone (one warning).
    """

    def __init__(self, run: RunDir, tensorboard: bool = True, resume_step: int | None = None) -> None:
        self.run = run
        self._tensorboard = tensorboard
        self._purge = None if resume_step is None else int(resume_step) + 1
        self._writer: Any = None

    def _tb(self) -> Any:
        if self._writer is None and self._tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError as exc:  # pragma: no cover - tensorboard is a dependency
                print(f"warning: no TensorBoard log ({exc}); metrics.jsonl has every row", file=sys.stderr)
                self._tensorboard = False
                return None
            self._writer = SummaryWriter(str(self.run.tensorboard_path), purge_step=self._purge, flush_secs=3600)
        return self._writer

    def append(self, row: dict[str, Any]) -> None:
        self.run.append_metrics(row)
        writer = self._tb()
        if writer is None:
            return
        step = int(row.get("step", 0))
        for key, value in row.items():
            if key == "step" or isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            if math.isfinite(value):
                writer.add_scalar(key, float(value), step)
        writer.flush()

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> MetricsLog:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
