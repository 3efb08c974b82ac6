"""The robomimic importer on small files written here (h5py only; robomimic is not needed)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from uidil.cli_demos import app
from uidil.data import load
from uidil.data.robomimic import import_robomimic, read_robomimic
from uidil.errors import UidError

runner = CliRunner()
#: demo name -> (length, mask)
DEMOS = {"demo_0": (3, "worse"), "demo_1": (4, "okay"), "demo_2": (2, "better"), "demo_10": (5, "worse")}


def write(
    path: Path,
    demos=DEMOS,
    masks: dict[str, list[str]] | None = None,
    next_obs: bool = False,
    image: bool = True,
    done: int = 1,
) -> Path:
    """A robomimic-layout file: obs keys ``b`` [N, 2] (row index, demo number), ``a`` [N] (10 x
    row index), an image key; actions [N, 2] = demo number; rewards = row index."""
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_args"] = '{"env_name": "Lift", "type": 1}'
        for name, (n, _) in demos.items():
            k = int(name.split("_")[1])
            g = data.create_group(name)
            g.attrs["num_samples"] = n
            rows = np.arange(n, dtype=np.float64)
            g["obs/b"] = np.stack([rows, np.full(n, k)], axis=1)
            g["obs/a"] = 10 * rows
            if image:
                g["obs/agentview_image"] = np.zeros((n, 4, 4, 3), np.uint8)
            if next_obs:
                g["next_obs/b"] = np.stack([rows + 1, np.full(n, k)], axis=1)
                g["next_obs/a"] = 10 * (rows + 1)
            g["actions"] = np.full((n, 2), float(k))
            g["rewards"] = rows
            g["dones"] = np.r_[np.zeros(n - 1), done]
            g["states"] = np.zeros((n, 5))
        if masks is None:
            masks = {}
            for name, (_, m) in demos.items():
                masks.setdefault(m, []).append(name)
        for m, names in masks.items():
            f[f"mask/{m}"] = np.array([s.encode() for s in names])
    return path


def test_layout_sources_and_default_keys(tmp_path):
    d = read_robomimic(write(tmp_path / "mh.hdf5"))
    # demos in numeric order (demo_10 last); default keys: low-dim only, sorted: a, then b
    assert d.n == 3 + 4 + 2 + 5 and d.obs_dim == 3 and d.act_dim == 2
    np.testing.assert_array_equal(d.actions[:, 0], [0] * 3 + [1] * 4 + [2] * 2 + [10] * 5)
    np.testing.assert_array_equal(d.observations[:3], [[0, 0, 0], [10, 1, 0], [20, 2, 0]])
    assert d.source_names == ("worse", "okay", "better")
    np.testing.assert_array_equal(d.source, [0] * 3 + [1] * 4 + [2] * 2 + [0] * 5)
    # one episode per demo; no next_obs group: the following row, unknown after the last
    assert [b - a for a, b in d.episode_bounds()] == [3, 4, 2, 5]
    np.testing.assert_array_equal(d.next_observations[0], d.observations[1])
    assert not d.next_known[2] and d.next_known[:2].all()
    # dones = 1 at the end of a demo shorter than the limit: terminated
    assert d.terminated[[2, 6, 8, 13]].all() and not d.truncated.any()
    np.testing.assert_array_equal(d.rewards[:3], [0, 1, 2])
    assert d.metadata["sources"]["worse"]["demos"] == ["demo_0", "demo_10"]


def test_obs_keys_order_next_obs_and_time_limit(tmp_path):
    d = read_robomimic(write(tmp_path / "x.hdf5", next_obs=True, done=0), obs_keys=["b", "a"], max_steps=4)
    np.testing.assert_array_equal(d.observations[1], [1, 0, 10])
    np.testing.assert_array_equal(d.next_observations[2], [3, 0, 30])  # next_obs read, last row too
    assert d.next_known.all()
    # dones 0 at the end: the recording stopped there (truncated), never terminated
    assert d.truncated[[2, 6, 8, 13]].all() and not d.terminated.any()


def test_chosen_masks_and_files_without_masks(tmp_path):
    masks = {"train": ["demo_0", "demo_1", "demo_2"], "valid": ["demo_10"], "worse": ["demo_0", "demo_10"]}
    path = write(tmp_path / "t.hdf5", masks=masks)
    d = read_robomimic(path, masks=["valid", "train"])
    assert d.source_names == ("train", "valid")
    np.testing.assert_array_equal(np.bincount(d.source), [9, 5])
    plain = write(tmp_path / "plain.hdf5", masks={})
    assert read_robomimic(plain).source_names == ("plain",)


def test_several_files_prefix_sources(tmp_path):
    d = import_robomimic([write(tmp_path / "one.hdf5"), write(tmp_path / "two.hdf5")])
    assert d.source_names == ("one/worse", "one/okay", "one/better", "two/worse", "two/okay", "two/better")
    assert d.metadata["importer"]["obs_keys"] == ["a", "b"] and d.n == 28


@pytest.mark.parametrize(
    "case, message",
    [
        ("no-data", "has no 'data' group"),
        ("ghost-demo", "mask 'okay' names 'demo_7', which is not a demo"),
        ("missing-key", "has no observation key 'c'"),
        ("image-key", "only low-dimensional keys"),
        ("no-such-mask", "has no mask 'better'"),
        ("overlap", "is in both mask"),
        ("uncovered", "in none of the masks"),
    ],
)
def test_bad_input_is_a_clear_error(tmp_path, case, message):
    path = tmp_path / "bad.hdf5"
    kwargs: dict = {}
    if case == "no-data":
        with h5py.File(path, "w") as f:
            f["expert_states"] = np.zeros((2, 2))
    elif case == "ghost-demo":
        write(path, masks={"worse": ["demo_0", "demo_10"], "okay": ["demo_1", "demo_7"], "better": ["demo_2"]})
    elif case in ("missing-key", "image-key"):
        write(path)
        kwargs["obs_keys"] = ["a", "c"] if case == "missing-key" else ["agentview_image"]
    elif case == "no-such-mask":
        write(path, masks={"worse": list(DEMOS)})
        kwargs["masks"] = ["worse", "better"]
    elif case == "overlap":
        write(path, masks={"worse": ["demo_0", "demo_1"], "okay": ["demo_1", "demo_2", "demo_10"]})
    else:
        write(path, masks={"worse": ["demo_0"], "okay": ["demo_1"], "better": ["demo_2"]})
    with pytest.raises(UidError, match=message):
        read_robomimic(path, **kwargs)


def test_cli_import_and_size_check(tmp_path):
    src, out = write(tmp_path / "mh.hdf5"), tmp_path / "out.h5"
    res = runner.invoke(
        app,
        [
            "import",
            str(src),
            "--format",
            "robomimic",
            "--task",
            "uidil/PointGoal-v0",
            "--obs-keys",
            "b",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    d = load(out)
    assert d.task == "uidil/PointGoal-v0" and d.obs_dim == 2 and d.source_names == ("worse", "okay", "better")
    assert d.metadata["importer"]["format"] == "robomimic"
    # the default keys give 3 values, which PointGoal (2) does not take: refused, naming the keys
    res = runner.invoke(
        app,
        ["import", str(src), "--format", "robomimic", "--task", "uidil/PointGoal-v0", "--out", str(tmp_path / "o2.h5")],
    )
    assert res.exit_code == 2 and "observation keys a, b" in res.output
    # robomimic's options are refused with the authors' format
    res = runner.invoke(
        app,
        [
            "import",
            str(src),
            "--format",
            "uid-h5",
            "--task",
            "uidil/PointGoal-v0",
            "--masks",
            "worse",
            "--out",
            str(tmp_path / "o3.h5"),
        ],
    )
    assert res.exit_code == 2 and "--masks is for --format robomimic" in res.output
