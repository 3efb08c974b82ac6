"""``uid demos import`` and ``uid demos info`` through typer's test runner."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from uidil.cli_demos import app
from uidil.data import load

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "uid-official"
runner = CliRunner()


@pytest.fixture
def d2() -> list[str]:
    files = sorted(DATA.glob("TRAJ_h5_D2/HalfCheetah-v2/*.h5"))
    if not files:
        pytest.skip(
            f"real demonstration files not found under {DATA} (get them: uid demos fetch uid-official --out ../shared/data/uid-official)"
        )
    return [str(f) for f in files]


def small_uid(path: Path, nan: bool = False, keys: bool = True) -> str:
    states = np.zeros((4, 3))
    if nan:
        states[1, 2] = np.nan
    with h5py.File(path, "w") as f:
        if keys:
            f["expert_states"], f["expert_actions"] = states, np.zeros((4, 1))
            f["expert_masks"], f["expert_rewards"] = np.array([1, 1, 1, 0]), np.ones(4)
            f["expert_source_path"] = b"policy.pt"
        else:
            f["something"] = np.zeros(3)
    return str(path)


def test_import_and_info_real_files(tmp_path, d2):
    out = tmp_path / "hc.h5"
    res = runner.invoke(app, ["import", *d2, "--format", "uid-h5", "--task", "HalfCheetah-v5", "--out", str(out)])
    assert res.exit_code == 0, res.output
    first = res.stdout.splitlines()[0]
    assert "13000 transitions" in first and "13 episodes" in first and "4 sources" in first
    assert "HalfCheetah-v2_TRAJ-N1000_normal0.60" in res.stdout
    demos = load(out)
    assert len(demos.source_names) == 4 and len(demos.episode_bounds()) == 13 and demos.task == "HalfCheetah-v5"

    res = runner.invoke(app, ["info", str(out)])
    assert res.exit_code == 0, res.output
    total = next(line for line in res.stdout.splitlines() if "total" in line).split()
    assert "13000" in total and "13" in total
    for name in ("normal0.00", "normal0.25", "normal0.40", "normal0.60"):
        assert f"HalfCheetah-v2_TRAJ-N1000_{name}" in res.stdout
    assert "4129.0" in res.stdout and "567.9" in res.stdout
    assert "task: HalfCheetah-v5" in res.stdout

    res = runner.invoke(app, ["import", *d2, "--task", "HalfCheetah-v5", "--out", str(out)])
    assert res.exit_code == 2 and "already exists" in res.stderr
    res = runner.invoke(app, ["import", d2[1], "--task", "HalfCheetah-v5", "--out", str(out), "--overwrite"])
    assert res.exit_code == 0, res.output
    assert load(out).n == 1000


def test_env_kwargs_are_stored(tmp_path):
    out = tmp_path / "p.h5"
    src = small_uid(tmp_path / "pend.h5")
    res = runner.invoke(app, ["import", src, "--task", "Pendulum-v1", "--out", str(out), "--env-kwarg", "g=9.81"])
    assert res.exit_code == 0, res.output
    assert load(out).metadata["env_kwargs"] == {"g": 9.81}
    assert "env kwargs" in res.stdout


@pytest.mark.parametrize(
    "make_input, extra, message",
    [
        (lambda p: str(p / "missing.h5"), [], "does not exist"),
        (lambda p: small_uid(p / "nokeys.h5", keys=False), [], "missing key(s) expert_states"),
        (lambda p: small_uid(p / "nan.h5", nan=True), [], "row 1"),
        (lambda p: small_uid(p / "ok.h5"), ["--task", "HalfCheetah-v9"], "Did you mean 'HalfCheetah-v5'"),
        (lambda p: small_uid(p / "ok.h5"), ["--format", "uid-h6"], "Did you mean 'uid-h5'"),
        (lambda p: small_uid(p / "ok.h5"), ["--task", "HalfCheetah-v5"], "observation size 3"),
        (lambda p: small_uid(p / "ok.h5"), ["--env-kwarg", "novalue"], "KEY=VALUE"),
    ],
)
def test_import_errors_write_nothing(tmp_path, make_input, extra, message):
    out = tmp_path / "out.h5"
    args = ["import", make_input(tmp_path), "--out", str(out), *extra]
    if "--task" not in extra:
        args += ["--task", "Pendulum-v1"]
    res = runner.invoke(app, args)
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith("error: ") and message in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.h5")]


def test_info_errors(tmp_path):
    res = runner.invoke(app, ["info", str(tmp_path / "missing.h5")])
    assert res.exit_code == 2 and "does not exist" in res.stderr
    res = runner.invoke(app, ["info", small_uid(tmp_path / "authors.h5")])
    assert res.exit_code == 2 and "--format uid-h5" in res.stderr


def test_no_args_shows_help():
    res = runner.invoke(app, [])
    assert res.exit_code != 0 and "import" in res.output and "info" in res.output


def test_import_refuses_files_of_another_task_with_the_same_sizes(tmp_path, d2):
    """HalfCheetah and Walker2d both have 17-dim observations and 6-dim actions: only the replay tells them apart."""
    from uidil.data.alignment import fits, replay_check
    from uidil.data.uid_h5 import import_uid_h5

    out = tmp_path / "w.h5"
    res = runner.invoke(app, ["import", d2[2], "--task", "Walker2d-v5", "--out", str(out)])
    assert (
        res.exit_code == 2 and "not demonstrations of Walker2d-v5" in res.output and "--skip-replay-check" in res.output
    )
    assert not out.exists()
    res = runner.invoke(app, ["import", d2[2], "--task", "Walker2d-v5", "--out", str(out), "--skip-replay-check"])
    assert res.exit_code == 0 and out.exists()  # asked for: written as given
    # the genuine file fits its own task, by a wide margin
    rows = replay_check(import_uid_h5([d2[2]], task="HalfCheetah-v5"), rows_per_source=50)
    assert all(fits(r) for r in rows) and rows[0]["errors"][rows[0]["best"]] < 0.05 * rows[0]["scale"]


def test_observations_stored_as_bytes_get_one_error_line(tmp_path):
    from uidil.data import Demonstrations, save

    path = tmp_path / "ok.h5"
    save(Demonstrations.from_arrays(np.zeros((4, 3)), np.zeros((4, 1)), task=None, episode_ends=[3]), path)
    with h5py.File(path, "a") as f:
        del f["observations"]
        f["observations"] = np.array([b"x" * 8] * 4)
    res = runner.invoke(app, ["info", str(path)])
    assert res.exit_code == 2 and "observations must be numbers" in res.output and "Traceback" not in res.output


def test_fetch_downloads_and_checks_every_file_by_checksum(tmp_path):
    import shutil

    from uidil.data.fetch import UID_OFFICIAL

    if not (DATA / "TRAJ_h5_D2").is_dir():
        pytest.skip(f"the UID authors' files are not under {DATA} (uid demos fetch uid-official --out DIR)")
    out = tmp_path / "got"
    res = runner.invoke(app, ["fetch", "uid-official", "--out", str(out), "--base-url", DATA.as_uri() + "/"])
    assert res.exit_code == 0, res.output
    assert res.output.count("[fetched]") == len(UID_OFFICIAL) == 16
    for rel in UID_OFFICIAL:
        assert (out / rel).read_bytes() == (DATA / rel).read_bytes()
    res = runner.invoke(app, ["fetch", "uid-official", "--out", str(out), "--base-url", DATA.as_uri() + "/"])
    assert res.exit_code == 0 and res.output.count("[present]") == 16  # kept, not downloaded again
    # a mirror with one altered file: refused, and nothing of it kept
    mirror = tmp_path / "mirror"
    shutil.copytree(DATA, mirror)
    first = next(iter(UID_OFFICIAL))
    (mirror / first).write_bytes((mirror / first).read_bytes()[:-1] + b"\0")
    res = runner.invoke(
        app, ["fetch", "uid-official", "--out", str(tmp_path / "bad"), "--base-url", mirror.as_uri() + "/"]
    )
    assert res.exit_code == 2 and "not the published file" in res.output
    assert not (tmp_path / "bad" / first).exists() and not list((tmp_path / "bad").rglob("*.part"))


def test_fetch_without_a_network_says_what_to_do_in_one_line(tmp_path):
    res = runner.invoke(
        app, ["fetch", "uid-official", "--out", str(tmp_path / "x"), "--base-url", "http://127.0.0.1:9/imitation_data/"]
    )
    assert res.exit_code == 2 and "cannot download" in res.output and "by hand" in res.output
    assert "Traceback" not in res.output
    assert not (tmp_path / "x").exists()  # the folders it made for the files are gone again
