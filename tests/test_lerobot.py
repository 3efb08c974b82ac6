"""LeRobot datasets: a round trip of the shipped set, v3.0 and v2.1 datasets written here, bad input."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow", reason='LeRobot datasets need pyarrow: pip install -e ".[lerobot]"')
pq = pytest.importorskip("pyarrow.parquet")

from typer.testing import CliRunner  # noqa: E402

import uidil  # noqa: E402
from uidil.cli import app  # noqa: E402
from uidil.data import load, save  # noqa: E402
from uidil.data.lerobot_io import export_lerobot, import_lerobot  # noqa: E402
from uidil.errors import UidError  # noqa: E402

runner = CliRunner()
BASE_FEATURES = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}


def vectors(values: np.ndarray) -> Any:
    values = np.asarray(values, np.float32)
    if values.ndim == 1:  # LeRobot: a feature of shape [1] is a scalar column
        return pa.array(values, pa.float32())
    return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])


def frames(episode: int, obs: np.ndarray, act: np.ndarray, start: int, **extra: Any) -> dict[str, Any]:
    n = len(obs)
    return {
        "observation.state": vectors(obs),
        "action": vectors(act),
        "timestamp": pa.array(np.arange(n, dtype=np.float32) / 10),
        "frame_index": pa.array(np.arange(n, dtype=np.int64)),
        "episode_index": pa.array(np.full(n, episode, np.int64)),
        "index": pa.array(np.arange(start, start + n, dtype=np.int64)),
        **extra,
    }


def info(version: str, features: dict[str, Any], episodes: int, frames_: int) -> dict[str, Any]:
    return {
        "codebase_version": version,
        "robot_type": None,
        "total_episodes": episodes,
        "total_frames": frames_,
        "total_tasks": 2,
        "chunks_size": 1000,
        "fps": 10,
        "splits": {"train": f"0:{episodes}"},
        "features": {**features, **BASE_FEATURES},
    }


def write_v21(root: Path, episodes: list[dict[str, Any]], features: dict[str, Any], version: str = "v2.1") -> Path:
    """A v2.x dataset: one parquet file per episode, the episodes and tasks as JSON lines."""
    (root / "meta").mkdir(parents=True)
    total = 0
    for i, ep in enumerate(episodes):
        file = root / "data" / "chunk-000" / f"episode_{i:06d}.parquet"
        file.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.table(ep), file)
        total += len(ep["index"])
    meta = info(version, features, len(episodes), total)
    meta["data_path"] = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
    (root / "meta" / "info.json").write_text(json.dumps(meta))
    lines = [
        {"episode_index": i, "tasks": ["pick the cube"], "length": len(ep["index"])} for i, ep in enumerate(episodes)
    ]
    (root / "meta" / "episodes.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    (root / "meta" / "tasks.jsonl").write_text(json.dumps({"task_index": 0, "task": "pick the cube"}) + "\n")
    return root


def pendulum_like(rng: np.random.Generator, lengths: tuple[int, ...] = (4, 3)) -> list[tuple[np.ndarray, np.ndarray]]:
    """Episodes of 3-dim states and 1-dim actions (Pendulum-v1's sizes)."""
    return [(rng.normal(size=(n, 3)).astype(np.float32), rng.normal(size=n).astype(np.float32)) for n in lengths]


def invoke_import(path: Path, out: Path, *extra: str, task: str = "Pendulum-v1") -> Any:
    return runner.invoke(
        app,
        ["demos", "import", str(path), "--format", "lerobot", "--task", task, "--out", str(out), *extra],
    )


# --- (a) round trip of the shipped set -------------------------------------------------------------


def test_round_trip_of_the_shipped_set(tmp_path: Path) -> None:
    demos = uidil.load_demonstrations("halfcheetah-v5-d2")
    src = save(demos, tmp_path / "d2.h5")
    res = runner.invoke(app, ["demos", "export", str(src), "--format", "lerobot", "--out", str(tmp_path / "lr")])
    assert res.exit_code == 0, res.output
    assert "wrote fps 20" in res.output  # the shipped set records no frame rate: the default, with a note

    root = tmp_path / "lr"
    meta = json.loads((root / "meta" / "info.json").read_text())
    assert meta["codebase_version"] == "v2.1" and meta["fps"] == 20
    assert {"total_episodes", "total_frames", "chunks_size", "data_path", "features", "splits"} <= meta.keys()
    assert meta["total_episodes"] == 13 and meta["total_frames"] == demos.n
    for name in ("observation.state", "action", "next.reward", "next.done", "episode_index", "frame_index"):
        assert {"dtype", "shape", "names"} <= meta["features"][name].keys(), name
    assert meta["features"]["observation.state"]["shape"] == [17] and meta["features"]["action"]["shape"] == [6]
    files = sorted((root / "data").rglob("*.parquet"))
    assert [f.relative_to(root).as_posix() for f in files] == [
        f"data/chunk-000/episode_{i:06d}.parquet" for i in range(13)
    ]
    table = pq.read_table(files[0])
    assert set(table.column_names) == {
        "observation.state", "action", "next.reward", "next.done", "timestamp", "frame_index",
        "episode_index", "index", "task_index",
    }  # fmt: skip
    assert table.num_rows == 1000
    episodes = [json.loads(x) for x in (root / "meta" / "episodes.jsonl").read_text().splitlines()]
    assert [e["uidil_source"] for e in episodes] == ["optimal"] * 10 + ["xi0.3625", "xi0.4625", "xi0.4875"]
    assert all(e["length"] == 1000 and e["tasks"] == ["HalfCheetah-v5"] for e in episodes)
    assert len((root / "meta" / "episodes_stats.jsonl").read_text().splitlines()) == 13
    assert json.loads((root / "meta" / "tasks.jsonl").read_text()) == {"task_index": 0, "task": "HalfCheetah-v5"}

    back_path = tmp_path / "back.h5"
    res = invoke_import(root, back_path, task="HalfCheetah-v5")
    assert res.exit_code == 0, res.output
    back = load(back_path)
    for name in ("observations", "actions", "rewards", "terminated", "truncated", "source"):
        np.testing.assert_array_equal(getattr(back, name), getattr(demos, name), err_msg=name)
    assert back.episode_bounds() == demos.episode_bounds()
    assert back.source_names == demos.source_names and back.task == "HalfCheetah-v5"
    # within an episode the next observation is the following frame's state; unknown after the last
    inner = ~demos.dones
    np.testing.assert_array_equal(back.next_observations[inner], demos.next_observations[inner])
    np.testing.assert_array_equal(back.next_known, inner)
    assert back.metadata["quality"] == demos.metadata["quality"]  # uidil's metadata travels in meta/uidil.json
    assert back.metadata["importer"]["fps"] == 20

    # exporting again needs --overwrite; a folder that is not a LeRobot dataset is never replaced
    res = runner.invoke(app, ["demos", "export", str(src), "--format", "lerobot", "--out", str(root)])
    assert res.exit_code == 2 and "--overwrite" in res.output
    res = runner.invoke(
        app, ["demos", "export", str(back_path), "--format", "lerobot", "--out", str(root), "--overwrite"]
    )
    assert res.exit_code == 0, res.output
    assert "note" not in res.output  # the frame rate now comes from the file's metadata
    other = tmp_path / "other"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    res = runner.invoke(app, ["demos", "export", str(src), "--format", "lerobot", "--out", str(other), "--overwrite"])
    assert res.exit_code == 2 and "not a LeRobot dataset" in res.output
    assert [p.name for p in other.iterdir()] == ["keep.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["back.h5", "d2.h5", "lr", "other"]  # no temporary folders


def test_export_refuses_what_lerobot_cannot_hold(tmp_path: Path) -> None:
    demos = uidil.load_demonstrations("halfcheetah-v5-d2")
    mixed = demos.source.copy()
    mixed[5] = 1  # one row of the first episode from another source
    with pytest.raises(UidError, match="mixes sources"):
        export_lerobot(uidil.Demonstrations(**{**vars(demos), "source": mixed}), tmp_path / "x")
    with pytest.raises(UidError, match="--fps must be a positive number"):
        export_lerobot(demos, tmp_path / "x", fps=0)
    assert list(tmp_path.iterdir()) == []


def test_a_clear_error_without_pyarrow(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = _good(tmp_path / "ds")
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow now raises ImportError
    with pytest.raises(UidError, match=r'need pyarrow .*pip install "pyarrow>=14'):
        import_lerobot(root)


# --- (b) a v3.0 dataset: several episodes per parquet file ----------------------------------------


def test_a_v30_dataset_with_two_episodes_in_one_file(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    (o0, a0), (o1, a1) = pendulum_like(rng)
    rewards = rng.normal(size=7).astype(np.float32)
    root = tmp_path / "v3set"
    data = root / "data" / "chunk-000" / "file-000.parquet"
    data.parent.mkdir(parents=True)
    e0 = frames(0, o0, a0, 0, task_index=pa.array(np.zeros(4, np.int64)))
    e1 = frames(1, o1, a1, 4, task_index=pa.array(np.ones(3, np.int64)))
    table = pa.concat_tables([pa.table(e0), pa.table(e1)])
    table = table.append_column("next.reward", pa.array(rewards))
    table = table.append_column("next.done", pa.array([False, False, False, True, False, False, False]))
    pq.write_table(table, data)
    features = {
        "observation.state": {"dtype": "float32", "shape": [3], "names": None},
        "action": {"dtype": "float32", "shape": [1], "names": None},
        "next.reward": {"dtype": "float32", "shape": [1], "names": None},
        "next.done": {"dtype": "bool", "shape": [1], "names": None},
    }
    meta = info("v3.0", features, 2, 7)
    meta["data_path"] = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    (root / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
    (root / "meta" / "info.json").write_text(json.dumps(meta))
    episodes = {
        "episode_index": [0, 1],
        "tasks": [["swing up"], ["hold still"]],
        "length": [4, 3],
        "data/chunk_index": [0, 0],
        "data/file_index": [0, 0],
        "dataset_from_index": [0, 4],
        "dataset_to_index": [4, 7],
        "meta/episodes/chunk_index": [0, 0],
        "meta/episodes/file_index": [0, 0],
    }
    pq.write_table(pa.table(episodes), root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    # as pandas writes it: the task text is the (unnamed) index
    pq.write_table(
        pa.table({"task_index": [0, 1], "__index_level_0__": ["swing up", "hold still"]}),
        root / "meta" / "tasks.parquet",
    )

    demos = import_lerobot(root, task="Pendulum-v1")
    np.testing.assert_array_equal(demos.observations, np.concatenate([o0, o1]))
    np.testing.assert_array_equal(demos.actions, np.concatenate([a0, a1])[:, None])
    np.testing.assert_array_equal(demos.rewards, rewards)
    assert demos.episode_bounds() == [(0, 4), (4, 7)]
    np.testing.assert_array_equal(demos.terminated, [0, 0, 0, 1, 0, 0, 0])  # next.done on episode 0's last frame
    np.testing.assert_array_equal(demos.truncated, [0, 0, 0, 0, 0, 0, 1])
    np.testing.assert_array_equal(demos.next_known, [1, 1, 1, 0, 1, 1, 0])
    np.testing.assert_array_equal(demos.next_observations[:3], o0[1:])
    assert demos.source_names == ("v3set",)  # no uidil_source: one source named after the folder
    assert demos.metadata["importer"]["codebase_version"] == "v3.0"
    assert demos.metadata["importer"]["tasks"] == ["swing up", "hold still"]

    by_task = import_lerobot(root, task="Pendulum-v1", source_key="task_index")  # a per-frame column
    assert by_task.source_names == ("swing up", "hold still") and by_task.source.tolist() == [0] * 4 + [1] * 3
    by_field = import_lerobot(root, source_key="tasks")  # an episodes-metadata field
    assert by_field.source_names == ("swing up", "hold still")
    with pytest.raises(UidError, match="no episodes-metadata field or data column 'operator'"):
        import_lerobot(root, source_key="operator")


# --- (c) a v2.1 dataset with images and next.done ---------------------------------------------------


def test_a_v21_dataset_with_images_and_next_done(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    eps = pendulum_like(rng, (3, 5))
    images = lambda n: pa.array(  # noqa: E731 (LeRobot stores an image feature as a struct of PNG bytes)
        [{"bytes": b"\x89PNG fake", "path": None}] * n, pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    )
    done = [np.array([0, 0, 0], bool), np.array([0, 0, 0, 0, 1], bool)]
    episodes = [
        frames(
            i, obs, act, 3 * i, **{"next.done": pa.array(done[i]), "observation.images.top": images(len(obs))},
            task_index=pa.array(np.zeros(len(obs), np.int64)),
        )
        for i, (obs, act) in enumerate(eps)
    ]  # fmt: skip
    features = {
        "observation.state": {"dtype": "float32", "shape": [3], "names": {"motors": ["x", "y", "v"]}},
        "action": {"dtype": "float32", "shape": [1], "names": None},
        "next.done": {"dtype": "bool", "shape": [1], "names": None},
        "observation.images.top": {"dtype": "image", "shape": [8, 8, 3], "names": ["height", "width", "channel"]},
        "observation.images.wrist": {"dtype": "video", "shape": [8, 8, 3], "names": ["height", "width", "channel"]},
    }
    root = write_v21(tmp_path / "cubes", episodes, features)
    out = tmp_path / "cubes.h5"
    res = invoke_import(root, out, "--skip-replay-check")
    assert res.exit_code == 0, res.output
    assert "note: not read: the image/video feature(s) observation.images.top, observation.images.wrist" in res.output
    demos = load(out)
    assert demos.episode_bounds() == [(0, 3), (3, 8)]
    np.testing.assert_array_equal(demos.terminated, [0, 0, 0, 0, 0, 0, 0, 1])  # next.done on its last frame
    np.testing.assert_array_equal(demos.truncated, [0, 0, 1, 0, 0, 0, 0, 0])  # no next.done: truncated
    np.testing.assert_array_equal(demos.observations, np.concatenate([o for o, _ in eps]))
    assert demos.rewards is None and demos.source_names == ("cubes",) and demos.task == "Pendulum-v1"
    assert demos.metadata["importer"]["ignored_features"] == ["observation.images.top", "observation.images.wrist"]


# --- (d) bad input: one error line, exit code 2, nothing written -----------------------------------


def _good(root: Path, **change: Any) -> Path:
    """A valid two-episode v2.1 dataset, with one thing changed: ``obs`` (episode, states -> states),
    ``frame`` (episode 1's frame_index), ``features`` or ``version``."""
    rng = np.random.default_rng(2)
    episodes = []
    for i, (obs, act) in enumerate(pendulum_like(rng)):
        if "obs" in change:
            obs = change["obs"](i, obs)
        ep = frames(i, obs, act, 4 * i)
        if i == 1 and "frame" in change:
            ep["frame_index"] = pa.array(np.asarray(change["frame"], np.int64))
        episodes.append(ep)
    features = change.get(
        "features",
        {
            "observation.state": {"dtype": "float32", "shape": [3], "names": None},
            "action": {"dtype": "float32", "shape": [1], "names": None},
        },
    )
    return write_v21(root, episodes, features, version=change.get("version", "v2.1"))


def _nan(episode: int, obs: np.ndarray) -> np.ndarray:
    obs = obs.copy()
    if episode == 1:
        obs[1, 2] = np.nan
    return obs


BAD = {
    "a file": (lambda p: (p.write_text("x"), p)[1], "is a file, not a LeRobot dataset folder"),
    "no info.json": (lambda p: (p.mkdir(), p)[1], "it has no meta/info.json"),
    "unknown version": (lambda p: _good(p, version="v1.6"), "unknown LeRobot codebase_version 'v1.6'"),
    "no state": (
        lambda p: _good(p, features={"action": {"dtype": "float32", "shape": [1], "names": None}}),
        "has no observation.state feature",
    ),
    "no action": (
        lambda p: _good(p, features={"observation.state": {"dtype": "float32", "shape": [3], "names": None}}),
        "has no action feature",
    ),
    "nan": (lambda p: _good(p, obs=_nan), r"observation.state has a non-finite value \(nan\) at episode 1, frame 1"),
    "frames skip": (lambda p: _good(p, frame=[0, 1, 3]), "frame_index is not consecutive within episode 1"),
    "wrong sizes": (lambda p: _good(p, obs=lambda i, o: np.c_[o, o]), "does not fit task Pendulum-v1"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_error_line(tmp_path: Path, case: str) -> None:
    make, message = BAD[case]
    path = make(tmp_path / "ds")
    out = tmp_path / "out.h5"
    res = invoke_import(path, out)
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.output
    if case == "no state":
        assert "its features: action, timestamp" in lines[0]  # says which features the dataset has
    assert re.search(message, lines[0]), lines[0]
    assert not out.exists()


def test_source_key_names_an_episodes_field(tmp_path: Path) -> None:
    root = _good(tmp_path / "ops")
    path = root / "meta" / "episodes.jsonl"
    episodes = [json.loads(x) for x in path.read_text().splitlines()]
    for ep, operator in zip(episodes, ["bob", "alice"]):
        ep["operator"] = operator
    path.write_text("".join(json.dumps(e) + "\n" for e in episodes))
    res = invoke_import(root, tmp_path / "plain.h5", "--skip-replay-check")
    assert res.exit_code == 0, res.output
    assert load(tmp_path / "plain.h5").source_names == ("ops",)  # not guessed from the operator field
    res = invoke_import(root, tmp_path / "ops.h5", "--skip-replay-check", "--source-key", "operator")
    assert res.exit_code == 0, res.output
    demos = load(tmp_path / "ops.h5")
    assert demos.source_names == ("bob", "alice") and demos.source.tolist() == [0] * 4 + [1] * 3
    del episodes[1]["operator"]
    path.write_text("".join(json.dumps(e) + "\n" for e in episodes))
    res = invoke_import(root, tmp_path / "x.h5", "--skip-replay-check", "--source-key", "operator")
    assert res.exit_code == 2 and "episode(s) 1 have no 'operator' field" in res.output


def test_source_key_is_for_lerobot_only(tmp_path: Path) -> None:
    res = runner.invoke(
        app,
        ["demos", "import", "x.npz", "--format", "npz", "--task", "Pendulum-v1", "--out", str(tmp_path / "o.h5"),
         "--source-key", "task_index"],
    )  # fmt: skip
    assert res.exit_code == 2 and "--source-key is for --format lerobot" in res.output
