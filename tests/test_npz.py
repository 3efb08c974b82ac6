"""Plain .npz demonstrations: round trips through export_npz/import_npz and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from helpers import assert_same_demos  # noqa: E402
from uidil.data import Demonstrations, import_uid_h5
from uidil.data.npz_io import export_npz, import_npz
from uidil.errors import UidError


def small(rewards: bool = True) -> Demonstrations:
    """Two sources, three episodes (5 rows): terminated, truncated, terminated with an unknown next."""
    obs = np.arange(15, dtype=np.float32).reshape(5, 3)
    nxt = obs + 100
    return Demonstrations(
        observations=obs,
        actions=np.arange(10, dtype=np.float32).reshape(5, 2) / 7,
        next_observations=nxt,
        next_known=np.array([1, 1, 1, 1, 0], bool),
        terminated=np.array([0, 1, 0, 0, 1], bool),
        truncated=np.array([0, 0, 0, 1, 0], bool),
        rewards=np.array([1, 2, 3, 4, 5], np.float32) if rewards else None,
        source=np.array([1, 1, 0, 0, 2]),
        source_names=("b", "a", "c"),
        task=None,
        metadata={"note": "x"},
    )


assert_same = assert_same_demos


@pytest.mark.parametrize("rewards", [True, False])
def test_round_trip_keeps_everything(tmp_path: Path, rewards: bool) -> None:
    demos = small(rewards)
    path = export_npz(demos, tmp_path / "d.npz")
    back = import_npz(path)
    assert_same(demos, back)
    assert back.metadata["note"] == "x" and back.metadata["importer"]["format"] == "npz"
    with pytest.raises(UidError, match="already exists.*overwrite"):
        export_npz(demos, path)
    export_npz(small(not rewards), path, overwrite=True)
    assert (import_npz(path).rewards is None) == rewards


def test_round_trip_of_the_authors_d2_files(d2_files, tmp_path: Path) -> None:
    demos = import_uid_h5([str(f) for f in d2_files], task="HalfCheetah-v5")
    back = import_npz(export_npz(demos, tmp_path / "d2.npz"))
    assert_same(demos, back)
    assert [r["mean_return"] for r in back.source_table()] == [r["mean_return"] for r in demos.source_table()]


def test_minimal_file_with_dones(tmp_path: Path) -> None:
    # 2 episodes, rows 0-2 and 3-4; no task, so both (shorter than 1000 steps) are terminated
    obs = np.arange(10, dtype=np.float64).reshape(5, 2)
    np.savez(
        tmp_path / "m.npz",
        obs=obs,
        acts=np.zeros((5, 1)),
        dones=np.array([0, 0, 1, 0, 1]),
        sources=np.array(["good", "good", "good", "bad", "bad"]),
    )
    demos = import_npz(tmp_path / "m.npz")
    np.testing.assert_array_equal(demos.next_observations[:2], obs[1:3])  # the next row's observation
    np.testing.assert_array_equal(demos.next_known, [1, 1, 0, 1, 0])
    np.testing.assert_array_equal(demos.terminated, [0, 0, 1, 0, 1])  # both shorter than 1000 steps
    assert demos.source_names == ("good", "bad") and demos.source.tolist() == [0, 0, 0, 1, 1]
    assert demos.rewards is None


def test_episode_ends_and_int_sources_with_a_task(tmp_path: Path) -> None:
    obs = np.zeros((400, 3))
    np.savez(
        tmp_path / "p.npz",
        obs=obs,
        acts=np.zeros((400, 1)),
        episode_ends=np.array([200, 210, 400]),
        sources=np.repeat([7, 3, 7], [200, 10, 190]),
        rewards=np.ones(400),
    )
    demos = import_npz(tmp_path / "p.npz", task="Pendulum-v1")  # max_episode_steps 200
    assert demos.task == "Pendulum-v1"
    assert demos.episode_bounds() == [(0, 200), (200, 210), (210, 400)]
    np.testing.assert_array_equal(np.flatnonzero(demos.truncated), [199])  # 200 steps: the time limit
    np.testing.assert_array_equal(np.flatnonzero(demos.terminated), [209, 399])
    assert demos.source_names == ("3", "7") and demos.source[:3].tolist() == [1, 1, 1]


def write(path: Path, **arrays) -> Path:
    base = {"obs": np.zeros((4, 3)), "acts": np.zeros((4, 1)), "dones": np.array([0, 1, 0, 1])}
    np.savez(path, **{k: v for k, v in {**base, **arrays}.items() if v is not None})
    return path


@pytest.mark.parametrize(
    "arrays, message",
    [
        ({"acts": None}, r"missing key\(s\) acts; keys present: dones, obs"),
        ({"dones": None}, r"missing key\(s\) dones \(or episode_ends\); keys present: acts, obs"),
        ({"acts": np.zeros((3, 1))}, "acts has 3 rows but obs has 4"),
        ({"rewards": np.ones(5)}, "rewards has 5 rows but obs has 4"),
        (
            {"obs": np.array([[0, 0, 0], [0, np.nan, 0], [0, 0, 0], [0, 0, 0]])},
            r"obs has a non-finite value \(nan\) at row 1",
        ),
        ({"rewards": np.array([0, 0, np.inf, 0])}, r"rewards has a non-finite value \(inf\) at row 2"),
        ({"dones": np.array([0, 1, 0, 0])}, r"the last row \(3\) must end an episode"),
        ({"dones": np.array([0, 2, 0, 1])}, "dones must hold 0/1"),
        ({"dones": None, "episode_ends": np.array([2, 5])}, "episode_ends must be increasing exclusive stops"),
        ({"sources": np.array([0, 1, 2, 0]), "source_names": np.array(["a", "b"])}, "label 2 at row 2 does not index"),
        ({"sources": np.array(["a", "a"])}, r"sources must have shape \(4,\)"),
        ({"next_known": np.ones(4)}, "next_known is given without next_obs"),
        ({"task": np.array("Hopper-v5")}, "does not fit task Hopper-v5"),
        ({"obs": np.array(["a", "b", "c", "d"])[:, None]}, "obs must hold numbers"),
    ],
)
def test_bad_input(tmp_path: Path, arrays: dict, message: str) -> None:
    path = write(tmp_path / "bad.npz", **arrays)
    with pytest.raises(UidError, match=message) as err:
        import_npz(path)
    assert str(path) in str(err.value)


def test_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(UidError, match="does not exist"):
        import_npz(tmp_path / "nothing.npz")
    (tmp_path / "empty.npz").write_bytes(b"")
    with pytest.raises(UidError, match="empty.npz is empty"):
        import_npz(tmp_path / "empty.npz")
    good = write(tmp_path / "good.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(good[: len(good) // 2])
    with pytest.raises(UidError, match="cut.npz is corrupt"):
        import_npz(tmp_path / "cut.npz")
    (tmp_path / "junk.npz").write_bytes(b"not numpy at all" * 10)
    with pytest.raises(UidError, match="junk.npz is corrupt or not an .npz file"):
        import_npz(tmp_path / "junk.npz")
    np.save(tmp_path / "one.npy", np.zeros(3))
    with pytest.raises(UidError, match="single array, not an .npz archive"):
        import_npz(tmp_path / "one.npy")
    np.savez(tmp_path / "obj.npz", obs=np.array([{"a": 1}], dtype=object))
    with pytest.raises(UidError, match="Python objects"):
        import_npz(tmp_path / "obj.npz")
    with pytest.raises(UidError, match="is a folder"):
        import_npz(tmp_path)


def test_conflicting_task_and_bad_metadata(tmp_path: Path) -> None:
    with pytest.raises(UidError, match="recorded on task Pendulum-v1, not Hopper-v5"):
        import_npz(write(tmp_path / "t.npz", task=np.array("Pendulum-v1")), task="Hopper-v5")
    with pytest.raises(UidError, match="metadata is not JSON"):
        import_npz(write(tmp_path / "m.npz", metadata=np.array("{oops")))
    assert import_npz(write(tmp_path / "ok.npz", metadata=np.array(json.dumps({"k": 1})))).metadata["k"] == 1


def test_export_refuses_a_folder_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    with pytest.raises(UidError, match="is a folder"):
        export_npz(small(), tmp_path)
    export_npz(small(), tmp_path / "sub" / "d.npz")
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == ["d.npz"]


def test_the_command_line_exports_and_imports_npz(tmp_path):
    from typer.testing import CliRunner

    from uidil.cli import app
    from uidil.data import load
    from uidil.quickstart import shipped_dataset

    runner = CliRunner()
    src = shipped_dataset("halfcheetah-v5-d2.h5")
    res = runner.invoke(app, ["demos", "export", str(src), "--format", "npz", "--out", str(tmp_path / "d.npz")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(
        app,
        [
            "demos",
            "import",
            str(tmp_path / "d.npz"),
            "--format",
            "npz",
            "--task",
            "HalfCheetah-v5",
            "--out",
            str(tmp_path / "back.h5"),
        ],
    )
    assert res.exit_code == 0, res.output
    a, b = load(src), load(tmp_path / "back.h5")
    assert a.n == b.n and a.source_names == b.source_names
    assert np.array_equal(a.observations, b.observations) and np.array_equal(a.source, b.source)
    assert np.array_equal(a.terminated, b.terminated) and np.array_equal(a.truncated, b.truncated)
    res = runner.invoke(app, ["demos", "export", str(src), "--format", "parquet", "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "Valid: lerobot, minari, npz" in res.output
