"""One battery of bad demonstration files against every command that reads one. The rule (issue 26):
bad input gets ONE ``error:`` line and exit code 2 before anything trains, never a traceback, and
nothing is written (no run folder, no output file, no other file). Every file is built here from a
valid toy-task file (``uidil/PointGoal-v0``), so nothing needs ../shared."""

from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from uidil.cli import app
from uidil.data import Demonstrations, save
from uidil.envs.toy import TASK_ID, scripted_demos

runner = CliRunner()


def _valid(path: Path) -> Path:
    demos = Demonstrations.concatenate(
        [scripted_demos(2, 0.0, seed=1, name="expert"), scripted_demos(2, 1.0, seed=2, name="noisy")]
    )
    return save(demos, path)


def _edit(**datasets) -> Callable[[Path], None]:
    """A valid file whose datasets (an array, a function of the stored array, or None: removed) and root
    attributes (``attr_NAME``) are replaced."""

    def make(path: Path) -> None:
        _valid(path)
        with h5py.File(path, "a") as f:
            for key, value in datasets.items():
                if key.startswith("attr_"):
                    f.attrs[key[5:]] = value
                    continue
                old = f[key][()]
                del f[key]
                if value is not None:
                    f[key] = value(old) if callable(value) else value

    return make


def _set(row: int, col: int, x: float) -> Callable[[np.ndarray], np.ndarray]:
    def put(a: np.ndarray) -> np.ndarray:
        a = a.copy()
        a[row, col] = x
        return a

    return put


def _truncated(path: Path) -> None:
    _valid(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _corrupt_chunk(path: Path) -> None:
    """A valid file with the compressed bytes of its observations overwritten (a bad disk sector)."""
    _valid(path)
    with h5py.File(path, "r") as f:
        chunk = f["observations"].id.get_chunk_info(0)
    with open(path, "r+b") as fh:
        fh.seek(chunk.byte_offset)
        fh.write(b"\xde\xad\xbe\xef" * (chunk.size // 4))


def _halfcheetah_with_wide_actions(path: Path) -> None:
    """HalfCheetah's 17 observation values with 12 action values (it has 6): replaying such an action in the
    simulator, or clipping it to the task's bounds, raised a NumPy broadcast error (a traceback, exit 1)."""
    pytest.importorskip("mujoco")
    n, rng = 60, np.random.default_rng(0)
    obs = rng.standard_normal((n, 17)).astype(np.float32)
    save(
        Demonstrations(
            observations=obs,
            actions=rng.uniform(-1, 1, (n, 12)),
            next_observations=obs,
            next_known=np.r_[np.ones(n - 1, bool), False],
            terminated=np.zeros(n, bool),
            truncated=np.r_[np.zeros(n - 1, bool), True],
            task="HalfCheetah-v5",
        ),
        path,
    )


def _h5(**datasets) -> Callable[[Path], None]:
    def make(path: Path) -> None:
        with h5py.File(path, "w") as f:
            for k, v in datasets.items():
                f[k] = v

    return make


def _text(content: bytes) -> Callable[[Path], None]:
    return lambda path: path.write_bytes(content)


#: (id, how the file is made (None: not made), what its error line says)
BAD_FILES = [
    ("missing", None, "does not exist"),
    ("empty", _text(b""), "is not an HDF5 file or is corrupt"),
    ("text", _text(b"observations,actions\n0.1,0.2\n"), "is not an HDF5 file or is corrupt"),
    ("random bytes", _text(bytes(range(256)) * 64), "is not an HDF5 file or is corrupt"),
    ("folder", lambda path: path.mkdir(), "is a folder"),
    ("truncated", _truncated, "corrupt"),
    ("corrupt chunk", _corrupt_chunk, "is corrupt"),
    ("other HDF5", _h5(x=np.zeros(3)), "is not a uidil demonstration file"),
    ("UID authors' file", _h5(expert_states=np.zeros((3, 4))), "uid demos import"),
    ("schema version", _edit(attr_schema_version=99), "schema_version 99"),
    ("no actions", _edit(actions=None), "missing dataset(s) actions"),
    ("metadata not JSON", _edit(attr_metadata="{not json"), "is corrupt"),
    ("NaN observation", _edit(observations=_set(3, 0, np.nan)), "observations has a non-finite value (nan) at row 3"),
    ("inf action", _edit(actions=_set(5, 1, np.inf)), "actions has a non-finite value (inf) at row 5"),
    ("NaN next observation", _edit(next_observations=_set(0, 1, np.nan)), "next_observations has a non-finite"),
    ("1-D observations", _edit(observations=lambda a: a[:, 0]), "observations must have 2 dimension(s)"),
    ("actions short a row", _edit(actions=lambda a: a[:-1]), "actions has"),
    (
        "observations as bytes",
        _edit(observations=lambda a: np.array([b"%r" % row.tolist() for row in a])),
        "observations must be numbers",
    ),
    ("flags not 0/1", _edit(terminated=lambda a: a.astype(np.int8) * 0 + 2), "terminated must hold booleans"),
    (
        "no transitions",
        _edit(
            observations=lambda a: a[:0],
            actions=lambda a: a[:0],
            next_observations=lambda a: a[:0],
            next_known=lambda a: a[:0],
            terminated=lambda a: a[:0],
            truncated=lambda a: a[:0],
            source=lambda a: a[:0],
            rewards=lambda a: a[:0],
        ),
        "at least one transition",
    ),
]

#: files whose arrays are sound but do not fit the task they name: refused by the commands that run on
#: a task (``uid demos info`` reads none: it shows a file of any task, one whose simulator is not installed too)
MISFITS = [
    (
        "observations wider than the task",
        _edit(observations=lambda a: np.c_[a, a], next_observations=lambda a: np.c_[a, a]),
        f"fit task {TASK_ID}",
    ),
    ("actions wider than the task", _edit(actions=lambda a: np.c_[a, a]), f"fit task {TASK_ID}"),
    ("HalfCheetah with 12 action values", _halfcheetah_with_wide_actions, "fit task HalfCheetah-v5"),
    ("unknown task", _edit(attr_task="NoSuchTask-v9"), "NoSuchTask-v9"),
]

#: the commands that read a demonstration file: (id, arguments given the file and an output path, runs on a task)
COMMANDS = [
    ("train", lambda f, out: ["train", "--demos", str(f), "--preset", "fast", "--out", str(out)], True),
    ("demos info", lambda f, out: ["demos", "info", str(f)], False),
    ("demos check", lambda f, out: ["demos", "check", str(f)], True),
    (
        "demos score",
        lambda f, out: ["demos", "score", str(f), "--by", "bc-likelihood", "--steps", "20", "--out", str(out)],
        True,
    ),
]

CASES = [
    pytest.param(make, says, args, id=f"{name}-{command}")
    for rows, tasks_only in ((BAD_FILES, False), (MISFITS, True))
    for name, make, says in rows
    for command, args, on_task in COMMANDS
    if on_task or not tasks_only
]


def _tree(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize(("make", "says", "command"), CASES)
def test_a_bad_demonstration_file_gets_one_error_line_exit_2_and_nothing_written(tmp_path, make, says, command):
    bad = tmp_path / "demos.h5"
    if make is not None:
        make(bad)
    out = tmp_path / "out"  # the run folder (train) or the file to write (score)
    before = _tree(tmp_path)
    res = runner.invoke(app, command(bad, out), terminal_width=300)
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    assert res.exit_code == 2, res.output
    assert lines and lines[0].startswith("error:"), res.output
    assert says in lines[0], res.output
    assert sum(ln.startswith("error:") for ln in lines) == 1 and "Traceback" not in res.output, res.output
    assert not out.exists() and _tree(tmp_path) == before, res.output
