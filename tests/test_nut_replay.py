"""robosuite/NutAssemblyRound against its files: open-loop replay and starting from their first states.

Tests that need robosuite skip without it (``pip install -e ".[robosuite]"``); those that read the
RoboTurk files skip when ``../shared/data/roboturk-nutassembly-round`` is absent. Two environments
are built (about 3 s each) and shared by the module.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import h5py
import numpy as np
import pytest

from uidil.data import Demonstrations, import_uid_h5, save
from uidil.envs import registry
from uidil.envs.robosuite_nut import (
    FILE_REWARD_THRESHOLD,
    TASK_ID,
    NutAssemblyRoundEnv,
    load_start_observations,
    replay_demonstration,
)
from uidil.errors import UidError

HAVE_ROBOSUITE = importlib.util.find_spec("robosuite") is not None
INSTALL = 'robosuite is not installed: pip install -e ".[robosuite]"'
FILES_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "roboturk-nutassembly-round"
FILES = sorted(FILES_DIR.glob("*.h5"))
#: largest difference between a file's first observation and the observation after setting it
#: (measured: 9.1e-8 over the ten files' first rows, 1.7e-7 over every third row of all ten)
STATE_TOL = 1e-6


def read(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    with h5py.File(path, "r") as f:
        return f["expert_states"][()], f["expert_actions"][()], f["expert_rewards"][()]


@pytest.fixture(scope="module")
def files() -> list[Path]:
    if len(FILES) != 10:
        pytest.skip(f"the ten RoboTurk files are not in {FILES_DIR}")
    return FILES


@pytest.fixture(scope="module")
def env():
    if not HAVE_ROBOSUITE:
        pytest.skip(INSTALL)
    e = NutAssemblyRoundEnv()
    yield e
    e.close()


@pytest.fixture(scope="module")
def demos_env(files):
    if not HAVE_ROBOSUITE:
        pytest.skip(INSTALL)
    e = registry.make_env(TASK_ID, {"start": "demos", "start_file": str(FILES_DIR)})  # as --env-kwarg builds it
    yield e
    e.close()


# ----------------------------------------------------------------------------- the replay


def test_state_set_reproduces_each_first_observation(env, files):
    """Every file's first state, including demo 291 and 580 whose joint 6 lies past pi (atan2 alone
    gives the other turn and a negated hand quaternion)."""
    for path in files:
        first = read(path)[0][0]
        env.reset(seed=0)
        env.set_from_observation(first)
        np.testing.assert_allclose(env.observation(), first, rtol=0, atol=STATE_TOL, err_msg=path.name)
    env.set_from_observation(read(files[2])[0][0])  # 291: atan2 gives -3.096, the file's arm is at +3.187
    assert env.mj_data.qpos[env._qpos][6] == pytest.approx(3.187, abs=1e-3)


def test_replay_row_has_its_fields_in_range(env, files):
    states, actions, rewards = (x[:200] for x in read(files[0]))  # demo 12's first 200 rows (2 s)
    row = replay_demonstration(env, states, actions, rewards, name="12")
    assert row["name"] == "12" and row["steps"] == 200
    assert row["state_error"] < STATE_TOL
    # the stored 0/1 is exactly 10 x reach >= 0.3 at the stored states
    assert row["within_stored"] == row["within_file"] == int(rewards.sum())
    assert 0 <= row["within_replayed"] <= 200 and 0.0 <= row["indicator_agreement"] <= 1.0
    for key in ("reach_stored", "reach_replayed"):
        assert 0.0 <= row[key] <= 1.0
    assert row["reach_replayed_rows"][0] == pytest.approx(row["reach_stored_rows"][0], abs=1e-9)  # same state
    assert (row["reach_stored_rows"] >= FILE_REWARD_THRESHOLD).sum() == row["within_stored"]
    eef = row["eef_error"]
    assert eef.shape == (200,) and eef[0] < 1e-6 and (eef >= 0).all() and eef.max() < 1.0
    assert row["eef_error_100"] == pytest.approx(eef[-1]) and row["eef_error_50"] == pytest.approx(eef[100])
    assert row["eef_error_mean"] <= row["eef_error_max"] == pytest.approx(eef.max())
    assert 0.0 < row["eef_error_one_step"] < 0.005  # one 10 ms step from a file state: under 5 mm
    assert row["first_row_over_5cm"] is None or 0 < row["first_row_over_5cm"] < 200
    assert 0.0 <= row["nut_moved"] < 0.1 and 0.0 < row["eef_travel"] < 1.0


def test_replay_refuses_mismatched_arrays(env):
    with pytest.raises(UidError, match=r"states \[N, 44\] and actions \[N, 7\]"):
        replay_demonstration(env, np.zeros((5, 44)), np.zeros((4, 7)))


# ----------------------------------------------------------------------------- start=demos


def test_start_demos_resets_to_the_chosen_first_state(demos_env, files):
    firsts, names = load_start_observations(FILES_DIR)
    assert firsts.shape == (10, 44) and names == tuple(p.stem for p in files)
    seen = set()
    for seed in range(6):
        obs, info = demos_env.reset(seed=seed)
        i = info["start"]
        assert info["start_source"] == names[i]
        np.testing.assert_allclose(obs, read(files[i])[0][0], rtol=0, atol=STATE_TOL)
        again, info2 = demos_env.reset(seed=seed)
        assert info2 == info and np.array_equal(again, obs)  # the same seed, the same start
        seen.add(i)
    assert len(seen) > 1  # seeds 0-5 do not all start from one demonstration
    # and the episode runs from there
    obs, reward, *_ = demos_env.step(np.zeros(7))
    assert obs.shape == (44,) and 0.0 <= reward <= 1.0


def test_start_file_may_be_an_imported_uidil_file(files, tmp_path):
    out = tmp_path / "nut.h5"
    save(import_uid_h5(files), out)
    firsts, names = load_start_observations(out)
    raw, raw_names = load_start_observations(FILES_DIR)
    assert names == raw_names
    np.testing.assert_allclose(firsts, raw, rtol=0, atol=1e-6)  # float32 in the imported file


def test_default_start_is_unchanged(env):
    _, info = env.reset(seed=0)
    assert info == {} and env.start == "default"


# ----------------------------------------------------------------------------- errors


def test_bad_start_values_are_one_clear_error(tmp_path):
    with pytest.raises(UidError, match=r"start must be one of default, demos, got 'foo'"):
        NutAssemblyRoundEnv(start="foo")
    with pytest.raises(UidError, match=r"start=demos needs the demonstrations' first states: --env-kwarg start_file="):
        NutAssemblyRoundEnv(start="demos")
    with pytest.raises(UidError, match=r"start_file must be a path, got 5"):
        NutAssemblyRoundEnv(start="demos", start_file=5)
    with pytest.raises(UidError, match=r"read only with start=demos"):
        NutAssemblyRoundEnv(start_file=str(tmp_path))
    with pytest.raises(UidError, match=r"does not exist"):
        NutAssemblyRoundEnv(start="demos", start_file=str(tmp_path / "missing.h5"))
    with pytest.raises(UidError, match=r"folder without \.h5 files"):
        NutAssemblyRoundEnv(start="demos", start_file=str(tmp_path))
    (tmp_path / "notes.txt").write_text("not hdf5")
    with pytest.raises(UidError, match=r"not an HDF5 file"):
        NutAssemblyRoundEnv(start="demos", start_file=str(tmp_path / "notes.txt"))
    n = 4

    def zeros_file(name: str, obs_dim: int) -> str:  # a uidil file of n zero observations
        path = tmp_path / name
        save(
            Demonstrations(
                observations=np.zeros((n, obs_dim)),
                actions=np.zeros((n, 7)),
                next_observations=np.zeros((n, obs_dim)),
                next_known=np.ones(n, bool),
                terminated=np.zeros(n, bool),
                truncated=np.arange(n) == n - 1,
            ),
            path,
        )
        return str(path)

    with pytest.raises(UidError, match=r"observations of 10 values; robosuite/NutAssemblyRound's have 44"):
        NutAssemblyRoundEnv(start="demos", start_file=zeros_file("small.h5", 10))
    with pytest.raises(UidError, match=r"not the sines and cosines"):
        NutAssemblyRoundEnv(start="demos", start_file=zeros_file("wrong.h5", 44))


@pytest.mark.skipif(not HAVE_ROBOSUITE, reason=INSTALL)
def test_bad_start_through_the_registry_is_a_uid_error():
    """What --env-kwarg start=foo reaches: the same UidError, not gymnasium's TypeError."""
    with pytest.raises(UidError, match=r"start must be one of default, demos"):
        registry.make_env(TASK_ID, {"start": "foo"})
