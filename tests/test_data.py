"""Demonstration sets: validation, file format, the UID authors' importer, training-set builders."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from uidil.data import (
    SCHEMA,
    Demonstrations,
    authors_mix,
    build_training_set,
    episodes_mix,
    formats,
    import_uid_h5,
    load,
    save,
)
from uidil.errors import UidError

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "uid-official"


def real(pattern: str) -> list[Path]:
    files = sorted(DATA.glob(pattern))
    if not files:
        pytest.skip(
            f"real demonstration files not found under {DATA} (get them: uid demos fetch uid-official --out ../shared/data/uid-official)"
        )
    return files


def make(lengths=(3, 2), sources=(0, 1), obs_dim=3, act_dim=2, with_rewards=True, **kw) -> Demonstrations:
    """Episodes of the given lengths (the last one truncated, the others terminated)."""
    n = sum(lengths)
    obs = np.arange(n * obs_dim, dtype=np.float32).reshape(n, obs_dim)
    ends = np.cumsum(lengths) - 1
    term, trunc = np.zeros(n, bool), np.zeros(n, bool)
    term[ends[:-1]], trunc[ends[-1]] = True, True
    nxt = np.roll(obs, -1, axis=0)
    nxt[ends] = obs[ends]
    known = np.ones(n, bool)
    known[ends] = False
    src = np.repeat(sources, lengths)
    args = dict(
        observations=obs, actions=np.ones((n, act_dim)), next_observations=nxt, next_known=known,
        terminated=term, truncated=trunc, rewards=np.arange(n, dtype=np.float32) if with_rewards else None,
        source=src, source_names=tuple(f"s{i}" for i in range(max(sources) + 1)), task="Pendulum-v1",
        metadata={"note": "hand-made"},
    )  # fmt: skip
    args.update(kw)
    return Demonstrations(**args)


def write_uid(path: Path, states, actions, masks, rewards, drop=()) -> Path:
    data = {
        "expert_states": np.asarray(states, np.float64),
        "expert_actions": np.asarray(actions, np.float32),
        "expert_masks": np.asarray(masks, np.int32),
        "expert_rewards": np.asarray(rewards, np.float64),
        "expert_source_path": b"policy.pt",
    }
    with h5py.File(path, "w") as f:
        for k, v in data.items():
            if k not in drop:
                f[k] = v
    return path


def uid_episodes(path: Path, lengths, obs_dim=3, act_dim=1, cut=False, **kw) -> Path:
    n = sum(lengths)
    masks = np.ones(n)
    masks[np.cumsum(lengths) - 1] = 0
    if cut:
        masks[-1] = 1
    states = np.arange(n * obs_dim, dtype=float).reshape(n, obs_dim)
    return write_uid(path, states, 3.0 * np.ones((n, act_dim)), masks, np.ones(n), **kw)


# --- the container ----------------------------------------------------------------------------


def test_basic_properties_and_episodes():
    d = make()
    assert (d.n, d.obs_dim, d.act_dim) == (5, 3, 2)
    assert d.observations.dtype == np.float32 and d.actions.dtype == np.float32
    assert d.source.dtype == np.int64 and d.next_known.dtype == bool
    assert d.episode_bounds() == [(0, 3), (3, 5)]
    np.testing.assert_allclose(d.episode_returns(), [0 + 1 + 2, 3 + 4])
    assert list(d.episode_sources()) == [0, 1]
    table = d.source_table()
    assert [r["name"] for r in table] == ["s0", "s1"]
    assert table[0] == {
        "name": "s0", "transitions": 3, "episodes": 1, "mean_return": 3.0, "min_return": 3.0, "max_return": 3.0
    }  # fmt: skip
    assert "n=5" in repr(d)


def test_source_defaults_and_no_rewards():
    d = make(lengths=(4,), sources=(0,), with_rewards=False, source=None, source_names=("unlabeled",))
    assert list(d.source) == [0] * 4
    assert d.source_table()[0]["mean_return"] is None
    with pytest.raises(UidError, match="no rewards"):
        d.episode_returns()


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(actions=np.ones((4, 2))), "actions has 4 rows"),
        (dict(next_observations=np.ones((5, 2))), "next_observations has shape"),
        (dict(observations=np.ones(5)), "observations must have 2 dimension"),
        (
            dict(observations=np.ones((0, 3)), actions=np.ones((0, 2)), next_observations=np.ones((0, 3))),
            "at least one",
        ),
        (dict(terminated=np.ones(4, bool)), r"terminated must have shape \(5,\)"),
        (dict(terminated=np.array([0, 0, 2, 0, 0])), "booleans"),
        (dict(rewards=np.ones(4)), "rewards must have shape"),
        (dict(source=np.array([0, 0, 0, 1, 2])), "source index 2 at row 4 is out of range"),
        (dict(source=np.array([0, 0, 0, 1, -1])), "out of range"),
        (dict(source=np.zeros(5)), "integers"),
        (dict(source_names=("a", "a")), "unique"),
        (dict(metadata={"bad": object()}), "JSON"),
    ],
)
def test_validation_errors(change, message):
    with pytest.raises(UidError, match=message):
        make(**change)


def test_nan_and_inf_name_field_and_row():
    obs = make().observations.copy()
    obs[3, 1] = np.nan
    with pytest.raises(UidError, match=r"observations has a non-finite value \(nan\) at row 3"):
        make(observations=obs)
    rew = np.arange(5, dtype=np.float32)
    rew[2] = np.inf
    with pytest.raises(UidError, match="rewards has a non-finite value.*row 2"):
        make(rewards=rew)
    act = np.ones((5, 2))
    act[4, 0] = -np.inf
    with pytest.raises(UidError, match="actions.*row 4"):
        make(actions=act)


def test_episode_end_rules():
    d = make()
    both = d.truncated.copy()
    both[2] = True
    with pytest.raises(UidError, match="row 2 is both terminated and truncated"):
        make(truncated=both)
    with pytest.raises(UidError, match="last row"):
        make(truncated=np.zeros(5, bool))


def test_frozen():
    with pytest.raises(AttributeError):
        make().task = "x"  # type: ignore[misc]


def test_select_marks_cuts_truncated():
    d = make(lengths=(3, 2))
    sub = d.select([0, 1, 3, 4])
    assert sub.n == 4
    assert list(sub.truncated) == [False, True, False, True]  # row 1 lost its successor: cut
    assert list(sub.next_known) == [True, True, True, False]  # its next observation is still real
    assert sub.episode_bounds() == [(0, 2), (2, 4)]
    mask = d.select(np.array([True, True, True, False, False]))
    assert list(mask.terminated) == [False, False, True] and not mask.truncated.any()
    assert d.select([-1]).n == 1
    with pytest.raises(UidError, match="empty"):
        d.select(np.zeros(5, bool))
    with pytest.raises(UidError, match="out of range"):
        d.select([7])
    with pytest.raises(UidError, match="mask must have shape"):
        d.select(np.ones(3, bool))


def test_concatenate_merges_sources():
    a = make(lengths=(2, 2), sources=(0, 1), metadata={"sources": {"s0": {"x": 1}}, "k": "a"})
    b = make(lengths=(3,), sources=(0,), source_names=("s1",), metadata={"sources": {"s1": {"x": 2}}, "k": "b"})
    c = Demonstrations.concatenate([a, b])
    assert c.n == 7 and c.source_names == ("s0", "s1")
    assert list(c.source) == [0, 0, 1, 1, 1, 1, 1]
    assert [r["transitions"] for r in c.source_table()] == [2, 5]
    assert c.metadata == {"sources": {"s0": {"x": 1}, "s1": {"x": 2}}, "k": "a"}
    assert Demonstrations.concatenate([a, make(with_rewards=False)]).rewards is None
    with pytest.raises(UidError, match="different tasks"):
        Demonstrations.concatenate([a, make(task="HalfCheetah-v5")])
    with pytest.raises(UidError, match="nothing"):
        Demonstrations.concatenate([])


def test_without_labels_hides_sources_and_rewards():
    d = make(metadata={"sources": {"s0": {"file": "best.h5"}}, "task": "Pendulum-v1"})
    u = d.without_labels()
    assert u.rewards is None and u.source_names == ("unlabeled",) and not u.source.any()
    assert u.metadata == {"task": "Pendulum-v1"}
    np.testing.assert_array_equal(u.observations, d.observations)
    assert d.rewards is not None and d.source_names == ("s0", "s1")  # the original is unchanged


# --- own file format --------------------------------------------------------------------------


@pytest.mark.parametrize("rewards, task", [(True, "Pendulum-v1"), (False, None)])
def test_save_load_round_trip(tmp_path, rewards, task):
    d = make(with_rewards=rewards, task=task, metadata={"env_kwargs": {"g": 9.8}, "sources": {"s0": {}}})
    path = save(d, tmp_path / "sub" / "demos.h5")
    with h5py.File(path, "r") as f:
        assert f.attrs["schema"] == SCHEMA and f.attrs["schema_version"] == 1
    e = load(path)
    for name in ("observations", "actions", "next_observations", "next_known", "terminated", "truncated", "source"):
        np.testing.assert_array_equal(getattr(e, name), getattr(d, name))
        assert getattr(e, name).dtype == getattr(d, name).dtype
    assert (e.rewards is None) == (not rewards)
    if rewards:
        np.testing.assert_array_equal(e.rewards, d.rewards)
    assert (e.source_names, e.task, e.metadata) == (d.source_names, d.task, d.metadata)


def test_save_refuses_to_overwrite(tmp_path):
    path = save(make(), tmp_path / "d.h5")
    with pytest.raises(UidError, match="already exists"):
        save(make(lengths=(1,), sources=(0,)), path)
    assert load(path).n == 5
    save(make(lengths=(1,), sources=(0,)), path, overwrite=True)
    assert load(path).n == 1


def test_failed_save_keeps_existing_file(tmp_path, monkeypatch):
    path = save(make(), tmp_path / "d.h5")

    def broken(f, demos):
        f.create_dataset("observations", data=demos.observations)
        raise RuntimeError("disk full")

    monkeypatch.setattr(formats, "_write", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        save(make(lengths=(1,), sources=(0,)), path, overwrite=True)
    assert load(path).n == 5
    assert [p.name for p in tmp_path.iterdir()] == ["d.h5"]  # no temporary file left behind


def test_load_errors(tmp_path):
    with pytest.raises(UidError, match="does not exist"):
        load(tmp_path / "missing.h5")
    with pytest.raises(UidError, match="folder"):
        load(tmp_path)
    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    with pytest.raises(UidError, match="not an HDF5 file or is corrupt"):
        load(text)
    good = save(make(), tmp_path / "good.h5")
    broken = tmp_path / "truncated.h5"
    broken.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(UidError, match="corrupt"):
        load(broken)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["schema"] = "something.else"
    with pytest.raises(UidError, match="not a uidil demonstration file"):
        load(other)
    with pytest.raises(UidError, match="--format uid-h5"):
        load(uid_episodes(tmp_path / "authors.h5", [3]))
    with h5py.File(good, "a") as f:
        del f["actions"]
    with pytest.raises(UidError, match="missing dataset.*actions"):
        load(good)
    newer = save(make(), tmp_path / "newer.h5")
    with h5py.File(newer, "a") as f:
        f.attrs["schema_version"] = 2
    with pytest.raises(UidError, match="schema_version 2"):
        load(newer)


# --- the UID authors' format ------------------------------------------------------------------


def test_import_small_file_termination_and_cut(tmp_path):
    d = import_uid_h5(uid_episodes(tmp_path / "a.h5", [3, 2]))
    assert d.source_names == ("a",) and d.task is None
    assert list(d.terminated) == [0, 0, 1, 0, 1] and not d.truncated.any()
    assert list(d.next_known) == [1, 1, 0, 1, 0]
    np.testing.assert_array_equal(d.next_observations[0], d.observations[1])
    np.testing.assert_array_equal(d.next_observations[2], d.observations[2])
    assert d.actions.max() == 3.0  # kept unclipped
    assert d.metadata["sources"]["a"]["expert_source_path"] == "policy.pt"
    cut = import_uid_h5(uid_episodes(tmp_path / "cut.h5", [3, 2], cut=True))
    assert list(cut.terminated) == [0, 0, 1, 0, 0] and list(cut.truncated) == [0, 0, 0, 0, 1]
    assert not cut.next_known[-1] and cut.metadata["sources"]["cut"]["cut_mid_episode"]


def test_import_time_limit_is_truncation(tmp_path):
    # Pendulum-v1 has a 200-step time limit, observation 3 and action 1.
    d = import_uid_h5([uid_episodes(tmp_path / "p.h5", [200, 50])], task="Pendulum-v1", env_kwargs={"g": 9.8})
    assert d.truncated[199] and not d.terminated[199] and d.terminated[-1] and not d.truncated[-1]
    assert d.task == "Pendulum-v1"
    assert d.metadata["task"] == "Pendulum-v1" and d.metadata["env_kwargs"] == {"g": 9.8}
    assert d.metadata["importer"]["max_episode_steps"] == 200
    # Without a task the default limit is 1000 steps, so a 200-step episode terminated.
    assert import_uid_h5(tmp_path / "p.h5").terminated[199]


def test_import_errors(tmp_path):
    with pytest.raises(UidError, match="does not exist"):
        import_uid_h5([tmp_path / "nope.h5"])
    with pytest.raises(UidError, match=r"k\.h5.*missing key\(s\) expert_masks, expert_rewards"):
        import_uid_h5(uid_episodes(tmp_path / "k.h5", [3], drop=("expert_masks", "expert_rewards")))
    states = np.zeros((4, 3))
    states[2, 0] = np.nan
    with pytest.raises(UidError, match=r"nan\.h5.*observations.*row 2"):
        import_uid_h5(write_uid(tmp_path / "nan.h5", states, np.zeros((4, 1)), [1, 1, 1, 0], np.ones(4)))
    with pytest.raises(UidError, match="expert_masks"):
        import_uid_h5(write_uid(tmp_path / "m.h5", np.zeros((4, 3)), np.zeros((4, 1)), [1, 3, 1, 0], np.ones(4)))
    with pytest.raises(UidError, match="observation size 4.*observation size 3"):
        import_uid_h5(uid_episodes(tmp_path / "big.h5", [3], obs_dim=4), task="Pendulum-v1")
    with pytest.raises(UidError, match="unknown task 'Pendulum-v9'"):
        import_uid_h5(uid_episodes(tmp_path / "ok.h5", [3]), task="Pendulum-v9")
    (tmp_path / "x").mkdir()
    uid_episodes(tmp_path / "x" / "ok.h5", [3])
    with pytest.raises(UidError, match="same source name"):
        import_uid_h5([tmp_path / "ok.h5", tmp_path / "x" / "ok.h5"])
    with pytest.raises(UidError, match="need a task"):
        import_uid_h5(tmp_path / "ok.h5", env_kwargs={"g": 1})


def test_import_real_halfcheetah_d2():
    files = real("TRAJ_h5_D2/HalfCheetah-v2/*.h5")
    assert len(files) == 4
    d = import_uid_h5(files, task="HalfCheetah-v5")
    assert d.source_names[1] == "HalfCheetah-v2_TRAJ-N1000_normal0.25"
    assert (d.n, d.obs_dim, d.act_dim, len(d.episode_bounds())) == (13000, 17, 6, 13)
    table = d.source_table()
    assert [r["episodes"] for r in table] == [10, 1, 1, 1]
    np.testing.assert_allclose([r["mean_return"] for r in table], [4129.0, 1853.1, 1090.1, 567.9], atol=0.1)
    assert np.abs(d.actions).max() > 1.5  # stored unclipped
    assert d.truncated.sum() == 13 and not d.terminated.any()  # every episode ran the full 1000 steps
    assert all(s["expert_source_path"] for s in d.metadata["sources"].values())


def test_import_real_walker_terminations():
    t1, t4 = [f for f in real("TRAJ_h5_D1/Walker2d-v2/*.h5") if f.stem.endswith(("_t1", "_t4"))]
    d = import_uid_h5([t1, t4])
    table = d.source_table()
    assert [r["episodes"] for r in table] == [4, 2]
    np.testing.assert_allclose(table[0]["mean_return"], 523.6, atol=0.1)
    ends = np.flatnonzero(d.dones)
    assert list(d.terminated[ends]) == [True] * 4 + [True, False]  # falls, then a full 1000-step run
    assert list(d.truncated[ends]) == [False] * 5 + [True]


# --- training-set builders --------------------------------------------------------------------


def test_authors_mix_small():
    d = make(lengths=(3, 2, 4), sources=(0, 0, 1))
    m = authors_mix(d, per_source=4)
    assert m.n == 8 and [r["transitions"] for r in m.source_table()] == [4, 4]
    assert list(m.truncated) == [0, 0, 0, 1, 0, 0, 0, 1]  # source 0 cut inside its 2nd episode
    assert not m.next_known[3]
    np.testing.assert_array_equal(m.next_observations[3], m.observations[3])
    assert m.metadata["mixing"] == {"name": "authors", "per_source": 4}
    with pytest.raises(UidError, match="at least 1"):
        authors_mix(d, per_source=0)


def test_episodes_mix_small():
    d = make(lengths=(3, 2, 4, 5), sources=(0, 0, 0, 1))
    e = episodes_mix(d)  # target = 5, the smaller source
    assert e.episode_bounds() == [(0, 3), (3, 5), (5, 10)]
    assert [r["transitions"] for r in e.source_table()] == [5, 5]
    one = episodes_mix(d, per_source=1)  # at least one episode per source
    assert [r["episodes"] for r in one.source_table()] == [1, 1]


def test_mixes_on_real_files():
    d = import_uid_h5(real("TRAJ_h5_D2/HalfCheetah-v2/*.h5"))
    m = build_training_set(d, "authors")
    assert m.n == 4000 and [r["transitions"] for r in m.source_table()] == [1000] * 4
    np.testing.assert_allclose(m.source_table()[0]["mean_return"], 4250.4, atol=0.1)
    e = build_training_set(d, "episodes")
    assert [r["transitions"] for r in e.source_table()] == [1000] * 4
    with pytest.raises(UidError, match="Did you mean 'authors'"):
        build_training_set(d, "author")

    w = import_uid_h5(real("TRAJ_h5_D1/Walker2d-v2/*.h5"))
    wm = authors_mix(w)
    first = wm.source_table()[0]
    assert first["transitions"] == 1000 and first["episodes"] == 4
    assert wm.truncated[999] and not wm.next_known[999]  # t1 cut inside its 4th episode
    we = episodes_mix(w)
    assert [r["transitions"] for r in we.source_table()] == [856, 1000, 1000, 833]
    original = {(w.observations[a].tobytes(), b - a) for a, b in w.episode_bounds()}
    assert all((we.observations[a].tobytes(), b - a) in original for a, b in we.episode_bounds())
    assert we.metadata["mixing"] == {"name": "episodes", "per_source": 1000}


def test_shipped_sets_by_name_on_the_command_line_and_in_python(tmp_path, monkeypatch):
    """Issue 25: `uid demos info halfcheetah-v5-d2` and `uid train --demos halfcheetah-v5-d2` said the file
    does not exist while uidil.load_demonstrations("halfcheetah-v5-d2") worked."""
    from typer.testing import CliRunner

    import uidil
    from uidil.cli import app

    monkeypatch.chdir(tmp_path)  # no file of that name here
    runner = CliRunner()
    res = runner.invoke(app, ["demos", "info", "halfcheetah-v5-d2"])
    assert res.exit_code == 0, res.output
    assert "HalfCheetah-v5" in res.output
    res = runner.invoke(
        app, ["train", "--method", "bc", "--demos", "halfcheetah-v5-d2", "--preset", "fast", "--out", "run", "--quiet"]
    )
    assert res.exit_code == 0, res.output
    assert uidil.load_demonstrations("halfcheetah-v5-d1").task == "HalfCheetah-v5"
    res = runner.invoke(app, ["demos", "info", "halfcheetah-v5-d3"])
    assert res.exit_code == 2 and "halfcheetah-v5-d2" in res.output  # the error names the shipped sets
