"""Local Minari datasets: import one made by minari itself, round trips, and bad input.

Every test points MINARI_DATASETS_PATH at its own temporary folder, so nothing touches ~/.minari.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from uidil.data import Demonstrations, import_uid_h5
from uidil.errors import UidError

minari = pytest.importorskip("minari", reason='Minari is not installed: pip install -e ".[minari]"')

from helpers import assert_same_demos  # noqa: E402
from uidil.data.minari_io import export_minari, import_minari  # noqa: E402


@pytest.fixture(autouse=True)
def minari_root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    root = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root


def pendulum_dataset(dataset_id: str, lengths=(12, 5), info_labels=None, dict_obs: bool = False):
    """A dataset written by minari: random actions on Pendulum-v1 with a 12-step time limit, so a
    12-step episode ends truncated and a shorter one is cut (neither flag set)."""
    import gymnasium as gym
    from minari.data_collector.episode_buffer import EpisodeBuffer

    env = gym.make("Pendulum-v1", max_episode_steps=12)
    rng = np.random.default_rng(0)
    buffers = []
    for i, steps in enumerate(lengths):
        obs, _ = env.reset(seed=i)
        o, a, r, te, tr = [obs], [], [], [], []
        for _ in range(steps):
            act = rng.uniform(-2, 2, size=1).astype(np.float32)
            obs, rew, term, trunc, _ = env.step(act)
            o.append(obs), a.append(act), r.append(rew), te.append(term), tr.append(trunc)
        observations = np.array(o)
        if dict_obs:
            observations = {"angle": observations[:, :2], "speed": observations[:, 2:]}
        infos = None if info_labels is None else {"source": [info_labels[i]] * (steps + 1)}
        buffers.append(
            EpisodeBuffer(
                observations=observations,
                actions=np.array(a),
                rewards=np.array(r),
                terminations=np.array(te),
                truncations=np.array(tr),
                infos=infos,
            )
        )
    space = None
    if dict_obs:
        space = gym.spaces.Dict({"angle": gym.spaces.Box(-1, 1, (2,)), "speed": gym.spaces.Box(-8, 8, (1,))})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # minari warns about every metadata field left out
        ds = minari.create_dataset_from_buffers(
            dataset_id, buffers, env=env, observation_space=space, algorithm_name="random", description="test"
        )
    return ds, buffers


assert_same = assert_same_demos


def test_import_a_dataset_made_by_minari(minari_root: Path) -> None:
    _, buffers = pendulum_dataset("test/pendulum-random-v0")
    demos = import_minari("test/pendulum-random-v0")
    assert demos.n == 17 and demos.obs_dim == 3 and demos.act_dim == 1
    assert demos.task == "Pendulum-v1"  # from the dataset's env spec
    assert demos.source_names == ("test/pendulum-random-v0",)  # no labels: one source per dataset
    np.testing.assert_array_equal(demos.observations[:12], buffers[0].observations[:12].astype(np.float32))
    np.testing.assert_array_equal(demos.next_observations[:12], buffers[0].observations[1:].astype(np.float32))
    np.testing.assert_array_equal(demos.next_observations[12:], buffers[1].observations[1:].astype(np.float32))
    assert demos.next_known.all()
    np.testing.assert_allclose(demos.rewards, np.concatenate([buffers[0].rewards, buffers[1].rewards]), rtol=1e-6)
    # row 11: the time limit; row 16: the data stops mid-episode, marked truncated
    np.testing.assert_array_equal(np.flatnonzero(demos.truncated), [11, 16])
    assert not demos.terminated.any()
    assert demos.metadata["importer"]["cut_episodes"] == 1
    by_path = import_minari(str(minari_root / "test" / "pendulum-random-v0"))
    assert_same(demos, by_path)
    assert_same(demos, import_minari(str(minari_root / "test" / "pendulum-random-v0" / "data")))


def test_sources_from_infos_or_episode_metadata() -> None:
    pendulum_dataset("test/labelled-v0", lengths=(12, 3, 4), info_labels=["good", "bad", "good"])
    demos = import_minari("test/labelled-v0")
    assert demos.source_names == ("good", "bad")
    assert demos.episode_sources().tolist() == [0, 1, 0] and demos.source[12:15].tolist() == [1, 1, 1]

    ds, _ = pendulum_dataset("test/meta-v0", lengths=(12, 3))
    ds.storage.update_episode_metadata([{"who": "expert"}, {"who": "novice"}], [0, 1])
    demos = import_minari("test/meta-v0", source_key="who")
    assert demos.source_names == ("expert", "novice") and demos.source.tolist() == [0] * 12 + [1] * 3
    ds.storage.update_episode_metadata([{"other": 1}], [1])
    with pytest.raises(UidError, match="carry no source label under 'nobody'"):
        import_minari("test/meta-v0", source_key="nobody")


def test_round_trip_of_the_authors_d2_files(d2_files, minari_root: Path) -> None:
    demos = import_uid_h5([str(f) for f in d2_files], task="HalfCheetah-v5")
    assert not demos.next_known.all()  # the authors' files do not record an episode's last next state
    path = export_minari(demos, "uidil/halfcheetah-d2-v0")
    assert path == minari_root / "uidil" / "halfcheetah-d2-v0"
    back = import_minari("uidil/halfcheetah-d2-v0")
    assert_same(demos, back)
    assert back.metadata["sources"] == demos.metadata["sources"]
    # minari itself reads it: one episode per uidil episode, its source in the episode metadata
    ds = minari.load_dataset("uidil/halfcheetah-d2-v0")
    assert ds.total_steps == demos.n and ds.total_episodes == len(demos.episode_bounds())
    assert ds.env_spec.id == "HalfCheetah-v5"
    first = next(ds.storage.get_episode_metadata([0]))
    assert first["source"] == demos.source_names[demos.episode_sources()[0]]
    assert "uidil/halfcheetah-d2-v0" in minari.list_local_datasets()


def small(task: str | None = None, rewards: bool = True) -> Demonstrations:
    obs = np.arange(15, dtype=np.float32).reshape(5, 3)
    nxt = np.concatenate([obs[1:], [[-1, -1, -1]]]).astype(np.float32)
    nxt[1] = obs[1]  # row 1 ends its episode with an unknown next observation (a copy)
    return Demonstrations(
        observations=obs,
        actions=np.linspace(-1, 1, 5, dtype=np.float32)[:, None],
        next_observations=nxt,
        next_known=np.array([1, 0, 1, 1, 1], bool),
        terminated=np.array([0, 1, 0, 0, 0], bool),
        truncated=np.array([0, 0, 0, 0, 1], bool),
        rewards=np.arange(5, dtype=np.float32) if rewards else None,
        source=np.array([2, 2, 0, 0, 0]),
        source_names=("late", "unused", "early"),
        task=task,
        metadata={"env_kwargs": {}, "note": 1},
    )


@pytest.mark.parametrize("task, rewards", [(None, True), ("Pendulum-v1", False)])
def test_round_trip_keeps_order_of_sources_unknown_next_and_missing_rewards(task, rewards) -> None:
    demos = small(task, rewards)
    export_minari(demos, f"small-{int(rewards)}-v1", description="tiny")
    back = import_minari(f"small-{int(rewards)}-v1")
    assert_same(demos, back)
    assert back.metadata["note"] == 1


def test_existing_dataset_needs_overwrite(minari_root: Path) -> None:
    export_minari(small(), "keep-v0")
    with pytest.raises(UidError, match="a Minari dataset 'keep-v0' already exists.*overwrite=True"):
        export_minari(small(rewards=False), "keep-v0")
    assert import_minari("keep-v0").rewards is not None  # unchanged
    export_minari(small(rewards=False), "keep-v0", overwrite=True)
    assert import_minari("keep-v0").rewards is None
    assert sorted(p.name for p in minari_root.iterdir()) == ["keep-v0"]  # no temporary folder left
    export_minari(small(), "ns-v0/inner-v0")
    with pytest.raises(UidError, match="not a Minari dataset .* not replacing it"):
        export_minari(small(), "ns-v0", overwrite=True)  # a namespace folder is not a dataset to replace


def test_bad_input(minari_root: Path, tmp_path: Path) -> None:
    export_minari(small(), "present-v0")
    missing = r"no local Minari dataset 'absent-v0' under .*minari.*local datasets: present-v0.*minari download"
    with pytest.raises(UidError, match=missing):
        import_minari("absent-v0")
    with pytest.raises(UidError, match="is not a Minari dataset id"):
        import_minari("no version here")
    with pytest.raises(UidError, match="is not a Minari dataset id"):
        export_minari(small(), "missing-version")
    with pytest.raises(UidError, match="a folder without data/metadata.json"):
        import_minari(str(tmp_path))
    (minari_root / "present-v0" / "data" / "main_data.hdf5").write_bytes(b"garbage")
    with pytest.raises(UidError, match=r"present-v0\) is corrupt: OSError"):
        import_minari("present-v0")


def test_task_must_agree_and_fit() -> None:
    pendulum_dataset("test/p-v0", lengths=(3,))
    with pytest.raises(UidError, match="recorded on Pendulum-v1, not Hopper-v5: drop --task"):
        import_minari("test/p-v0", task="Hopper-v5")
    assert import_minari("test/p-v0", task="Pendulum-v1").task == "Pendulum-v1"
    with pytest.raises(UidError, match="does not fit task Hopper-v5"):
        export_minari(small("Hopper-v5"), "wrong-v0")


def test_dict_observations_are_refused() -> None:
    pendulum_dataset("test/dict-v0", lengths=(3,), dict_obs=True)
    with pytest.raises(UidError, match="observation space Dict.*flat Box"):
        import_minari("test/dict-v0")


def test_export_refuses_what_a_minari_episode_cannot_hold() -> None:
    demos = small()
    bad_next = demos.next_observations.copy()
    bad_next[2] += 1  # row 2's next observation is not row 3's observation
    with pytest.raises(UidError, match="row 2's next observation differs from row 3's"):
        export_minari(Demonstrations(**{**vars(demos), "next_observations": bad_next}), "x-v0")
    mixed = demos.source.copy()
    mixed[4] = 1  # the last episode (rows 2-4) was 'early' only
    with pytest.raises(UidError, match="the episode at rows 2-4 mixes sources"):
        export_minari(Demonstrations(**{**vars(demos), "source": mixed}), "x-v0")


def test_a_clear_error_without_minari(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "minari", None)  # import minari now raises ImportError
    with pytest.raises(UidError, match=r'need the minari package: pip install -e "\.\[minari\]"'):
        import_minari("anything-v0")


def test_the_command_line_exports_and_imports_minari(minari_root: Path, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from uidil.cli import app
    from uidil.data import load, save

    runner = CliRunner()
    src = save(small("Pendulum-v1"), tmp_path / "s.h5")
    res = runner.invoke(app, ["demos", "export", str(src), "--format", "minari", "--out", "uidil/cli-v0"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["demos", "export", str(src), "--format", "minari", "--out", "uidil/cli-v0"])
    assert res.exit_code == 2 and "overwrite" in res.output
    res = runner.invoke(
        app,
        [
            "demos",
            "import",
            "uidil/cli-v0",
            "--format",
            "minari",
            "--task",
            "Pendulum-v1",
            "--out",
            str(tmp_path / "back.h5"),
        ],
    )
    assert res.exit_code == 0, res.output
    assert_same(load(src), load(tmp_path / "back.h5"))
