"""The replay check finds actions stored a row late, and the re-pairing fixes them."""

import numpy as np
import pytest

from uidil.data import Demonstrations, import_uid_h5, load
from uidil.data.alignment import realign, replay_check, shift_actions, verdict
from uidil.errors import UidError


def _rollout(task: str, steps: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random-action episode of ``task``: observations, actions and rewards, rows in step order."""
    import gymnasium as gym

    env = gym.make(task)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    o, a, r = [], [], []
    for _ in range(steps):
        act = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        o.append(obs)
        a.append(act)
        obs, rew, *_ = env.step(act)
        r.append(rew)
    env.close()
    return np.array(o), np.array(a), np.array(r)


@pytest.fixture(scope="module")
def two_sources() -> tuple[Demonstrations, np.ndarray, np.ndarray]:
    """Source 'good' is consistent; source 'late' stores each action and reward one row late, as the
    UID authors' D2 optimal files do (its first row holds a stale action)."""
    o1, a1, r1 = _rollout("HalfCheetah-v5", 60, 0)
    o2, a2, r2 = _rollout("HalfCheetah-v5", 60, 1)
    late_a = np.concatenate([a2[:1] * 0 + 0.5, a2[:-1]])
    late_r = np.concatenate([[0.0], r2[:-1]])
    demos = Demonstrations.from_arrays(
        np.concatenate([o1, o2]),
        np.concatenate([a1, late_a]),
        task="HalfCheetah-v5",
        sources=["good"] * 60 + ["late"] * 60,
        episode_ends=[59, 119],
        rewards=np.concatenate([r1, late_r]),
    )
    return demos, a2, r2


def test_replay_check_finds_the_late_source(two_sources):
    demos, _, _ = two_sources
    rows = {r["source"]: r for r in replay_check(demos, rows_per_source=40)}
    assert rows["good"]["best"] == 0 and verdict(rows["good"]) == "consistent"
    assert rows["late"]["best"] == 1 and verdict(rows["late"]) == "actions 1 row late"
    # the stored pairing of the late source is far off, the next row's action replays it exactly
    assert rows["late"]["errors"][1] < 1e-3 < 0.1 < rows["late"]["errors"][0]


def test_shift_actions_restores_the_true_pairs(two_sources):
    demos, true_a, true_r = two_sources
    fixed = shift_actions(demos, "late", 1)
    late = fixed.source == fixed.source_names.index("late")
    assert late.sum() == 59 and (~late).sum() == 60  # one transition lost, the other source untouched
    np.testing.assert_allclose(fixed.actions[late], true_a[:59], rtol=0, atol=1e-6)
    np.testing.assert_allclose(fixed.rewards[late], true_r[:59], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(fixed.actions[~late], demos.actions[:60])
    # the cut episode ends where it was cut, marked truncated, its last next observation kept
    last = np.flatnonzero(late)[-1]
    assert fixed.truncated[last] and not fixed.terminated[last] and fixed.next_known[last]
    assert fixed.metadata["realigned"] == {"late": 1}
    assert all(verdict(r) == "consistent" for r in replay_check(fixed, rows_per_source=40))


def test_realign_leaves_a_consistent_set_alone(two_sources):
    demos, _, _ = two_sources
    good = demos.select(np.flatnonzero(demos.source == 0))
    out, rows = realign(good, rows_per_source=20)
    assert out is good and rows[0]["best"] == 0


def test_shift_actions_refuses_bad_input(two_sources):
    demos, _, _ = two_sources
    with pytest.raises(UidError, match="no source 'nope'"):
        shift_actions(demos, "nope", 1)
    with pytest.raises(UidError, match="non-zero"):
        shift_actions(demos, "late", 0)


def test_replay_check_needs_a_mujoco_state():
    o, a, r = _rollout("Pendulum-v1", 20, 0)
    demos = Demonstrations.from_arrays(o, a, task="Pendulum-v1", rewards=r)
    with pytest.raises(UidError, match="MuJoCo"):
        replay_check(demos)


def test_the_authors_d2_optimal_file_is_one_row_late(d2_files):
    """The UID authors' HalfCheetah D2 optimal file pairs each observation with the previous step's
    action; their noisy files do not. Behavioural cloning on it learns a lagged policy."""
    demos = import_uid_h5([str(f) for f in d2_files], task="HalfCheetah-v5")
    rows = {r["source"].rsplit("_", 1)[-1]: r for r in replay_check(demos, rows_per_source=100)}
    assert rows["normal0.00"]["best"] == 1
    assert [rows[k]["best"] for k in ("normal0.25", "normal0.40", "normal0.60")] == [0, 0, 0]
    fixed, _ = realign(demos)
    assert fixed.n == demos.n - 10  # one transition from each of the optimal file's 10 episodes
    assert all(r["best"] == 0 for r in replay_check(fixed, rows_per_source=100))


def test_cli_check_and_realign(d2_demos, tmp_path):
    from typer.testing import CliRunner

    from uidil.cli import app

    runner = CliRunner()
    res = runner.invoke(app, ["demos", "check", str(d2_demos), "--rows", "50"])
    assert res.exit_code == 0, res.output
    assert "actions 1 row late" in res.output and "uid demos realign" in res.output
    out = tmp_path / "fixed.h5"
    res = runner.invoke(app, ["demos", "realign", str(d2_demos), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "10 fewer" in res.output and load(out).metadata["realigned"] == {"HalfCheetah-v2_TRAJ-N1000_normal0.00": 1}
    res = runner.invoke(app, ["demos", "realign", str(out), "--out", str(tmp_path / "again.h5")])
    assert res.exit_code == 0 and "nothing to re-pair" in res.output and not (tmp_path / "again.h5").exists()
    res = runner.invoke(app, ["demos", "realign", str(d2_demos), "--out", str(out)])
    assert res.exit_code != 0 and "already exists" in res.output


def test_import_warns_about_a_late_source_and_realign_fixes_it(d2_files, tmp_path):
    from typer.testing import CliRunner

    from uidil.cli import app

    runner = CliRunner()
    args = ["demos", "import", *map(str, d2_files), "--task", "HalfCheetah-v5"]
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "as-stored.h5")])
    assert res.exit_code == 0, res.output
    assert "warning: HalfCheetah-v2_TRAJ-N1000_normal0.00: actions 1 row late" in res.output
    assert "realigned" not in load(tmp_path / "as-stored.h5").metadata  # kept as stored by default
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "fixed.h5"), "--realign"])
    assert res.exit_code == 0, res.output
    assert "re-paired HalfCheetah-v2_TRAJ-N1000_normal0.00" in res.output and "warning" not in res.output
    assert load(tmp_path / "fixed.h5").n == load(tmp_path / "as-stored.h5").n - 10


@pytest.mark.parametrize("name", ["halfcheetah-v5-d1.h5", "halfcheetah-v5-d2.h5"])
def test_the_sets_this_project_collects_replay_exactly(name):
    """`uid demos collect` pairs each observation with the action taken there (the shipped sets)."""
    from uidil.quickstart import shipped_dataset

    path = shipped_dataset(name)
    if path is None:
        pytest.skip(f"{name} is not shipped in this install")
    for row in replay_check(load(path), rows_per_source=50):
        assert row["best"] == 0 and row["errors"][0] < 1e-6, row
