"""Unknown names are refused with the closest valid names, whatever their case."""

import pytest
from typer.testing import CliRunner

from uidil.cli import app
from uidil.errors import unknown_name

runner = CliRunner()


def test_unknown_names_suggest_the_closest_valid_ones_case_insensitively():
    msg = str(unknown_name("method", "GAIL", ["uid-gail", "gail", "bc", "wail"]))
    assert "Did you mean 'gail'" in msg
    msg = str(unknown_name("task", "halfcheetah-v5", ["Walker2d-v5", "HalfCheetah-v5"]))
    assert "Did you mean 'HalfCheetah-v5'" in msg
    assert "Did you mean" not in str(unknown_name("method", "zzzzzz", ["gail"]))


def test_a_method_in_capitals_is_refused_with_its_lower_case_name(tmp_path):
    res = runner.invoke(app, ["train", "--method", "GAIL", "--preset", "fast", "--out", str(tmp_path / "r")])
    assert res.exit_code == 2 and "Did you mean 'gail'" in res.output
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"grad_penalty": float("nan")}, "--grad-penalty must be a finite number"),
        ({"gamma": 2.0}, r"--gamma must be in \[0, 1\]"),
        ({"max_kl": -1.0}, "--max-kl must be > 0"),
        ({"batch_size": 0}, "--batch-size must be >= 1"),
        ({"num_envs": 0}, "--num-envs must be >= 1"),
        ({"disc_lr": float("nan")}, "--disc-lr must be a finite number"),
        ({"seed": 99999999999999999999999}, "--seed must be in"),
        ({"torch_threads": 100000}, "--torch-threads must be in"),
        ({"alpha": "0.7"}, "--alpha must be a number"),
        ({"keep_share": 0.0}, r"--keep-share must be in \(0, 1\]"),
    ],
)
def test_every_number_is_checked_against_its_fields_range_before_anything_is_written(
    d2_demos, tmp_path, fields, message
):
    """Issue 26: these ran (or crashed inside torch, or wrote invalid JSON) before the ranges were declared."""
    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig
    from uidil.errors import UidError

    cfg = TrainConfig.from_preset("fast", method="gail", demos=str(d2_demos), out=str(tmp_path / "run"), **fields)
    with pytest.raises(UidError, match=message):
        train_run(cfg, progress=False)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--batch-size", "0"], "--batch-size must be >= 1"),
        (["--num-envs", "0"], "--num-envs must be >= 1"),
        (["--grad-penalty", "nan"], "--grad-penalty must be a finite number"),
    ],
)
def test_the_command_line_refuses_out_of_range_numbers_in_one_line(d2_demos, tmp_path, args, message):
    from tests.test_train import uid

    res = uid("train", "--demos", d2_demos, "--preset", "fast", "--out", tmp_path / "run", "--quiet", *args)
    assert res.exit_code == 2 and message in res.output and "Traceback" not in res.output
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("value", ["nan", "NaN", "inf", "-Infinity", "[1, NaN]"])
def test_a_non_finite_env_kwarg_is_refused_before_anything_is_written(tmp_path, value):
    from uidil.config import TrainConfig
    from uidil.envs.registry import parse_env_kwargs
    from uidil.errors import UidError

    with pytest.raises(UidError, match="not a finite number"):
        parse_env_kwargs([f"ctrl_cost_weight={value}"])
    import uidil

    with pytest.raises(UidError, match="finite numbers"):
        uidil.train(
            TrainConfig.from_preset(
                "fast", method="bc", env_kwargs={"ctrl_cost_weight": float("nan")}, out=str(tmp_path / "r")
            )
        )
    assert not (tmp_path / "r").exists()


def test_a_start_that_fails_after_writing_its_configuration_leaves_nothing_that_blocks_the_next_try(tmp_path):
    import numpy as np

    import uidil
    from uidil.config import TrainConfig
    from uidil.data import Demonstrations, save
    from uidil.errors import UidError

    rng = np.random.default_rng(0)

    def demos(n: int):
        path = tmp_path / f"d{n}.h5"
        save(
            Demonstrations.from_arrays(
                rng.normal(size=(n, 17)), rng.uniform(-1, 1, (n, 6)), task="HalfCheetah-v5", episode_ends=[n - 1]
            ),
            path,
        )
        return str(path)

    out = tmp_path / "run"
    with pytest.raises(UidError, match="at least 5 transitions"):  # BCND's ensemble fails inside training
        uidil.train(TrainConfig.from_preset("fast", method="bcnd", demos=demos(1), out=str(out)))
    assert not out.exists()
    keep = tmp_path / "mine"
    keep.mkdir()
    (keep / "notes.txt").write_text("mine")
    with pytest.raises(UidError):
        uidil.train(TrainConfig.from_preset("fast", method="bcnd", demos=demos(1), out=str(keep)))
    assert [p.name for p in keep.iterdir()] == ["notes.txt"]  # only what the start wrote is removed
    summary = uidil.train(TrainConfig.from_preset("fast", method="bcnd", demos=demos(8), out=str(out)))
    assert summary["steps"] > 0  # the next try, without --overwrite


def test_out_on_a_read_only_file_system_is_one_error_line(tmp_path):
    """Issue 26: `--out` on a read-only file system gave a traceback (needs root to mount one; skipped
    otherwise)."""
    import subprocess

    from uidil.data import Demonstrations, save
    from uidil.envs.toy import TASK_ID, scripted_demos

    save(Demonstrations.concatenate([scripted_demos(2, 0.0, seed=1, name="e")]), tmp_path / "toy.h5")
    ro = tmp_path / "ro"
    ro.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(ro)], capture_output=True).returncode:
        pytest.skip("cannot mount a read-only tmpfs here (needs root)")
    try:
        res = runner.invoke(
            app,
            [
                "train",
                "--task",
                TASK_ID,
                "--demos",
                str(tmp_path / "toy.h5"),
                "--preset",
                "fast",
                "--quiet",
                "--out",
                str(ro / "run"),
            ],
        )
    finally:
        subprocess.run(["umount", "-l", str(ro)], capture_output=True)
    assert res.exit_code == 2 and res.output.startswith("error:") and "Read-only file system" in res.output, res.output
    assert "Traceback" not in res.output
