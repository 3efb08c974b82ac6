"""The Python API (the README's example runs here), any gymnasium task, best checkpoints, and the
help that the command line prints."""

import re
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import uidil
from uidil.cli import app
from uidil.errors import UidError

runner = CliRunner()
README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_readme_python_example_runs(tmp_path, monkeypatch):
    text = README.read_text()
    section = text[text.index("## Python") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {"__name__": "readme"})
    assert (tmp_path / "runs/api-uid/summary.json").exists() and (
        tmp_path / "runs/api-uid/checkpoints/best.pt"
    ).exists()
    assert (tmp_path / "runs/api-uid-policy.pt").exists()
    assert (tmp_path / "runs/api-gail/demos.h5").exists()  # a Demonstrations object is kept with its run


def test_public_names():
    for name in ("Demonstrations", "TrainConfig", "train", "load_policy", "load_demonstrations", "Policy"):
        assert name in dir(uidil) and getattr(uidil, name) is not None
    with pytest.raises(AttributeError):
        uidil.nothing_here  # noqa: B018


def test_from_arrays_episodes_next_observations_and_sources():
    obs = np.arange(12, dtype=np.float32).reshape(6, 2)
    d = uidil.Demonstrations.from_arrays(
        obs,
        np.zeros((6, 1)),
        task="t",
        sources=["b", "b", "a", "a", "a", 7],
        episode_ends=[1, 4, 5],
        terminated=[True, False, False],
    )
    assert d.source_names == ("b", "a", "7") and d.source.tolist() == [0, 0, 1, 1, 1, 2]
    assert d.next_known.tolist() == [True, False, True, True, False, False]
    assert d.next_observations[0].tolist() == obs[1].tolist() and d.next_observations[2].tolist() == obs[3].tolist()
    assert d.terminated.tolist() == [False, True, False, False, False, False]
    assert d.truncated.tolist() == [False, False, False, False, True, True]
    with pytest.raises(UidError, match="end with the last row"):
        uidil.Demonstrations.from_arrays(obs, np.zeros((6, 1)), task="t", episode_ends=[2])
    with pytest.raises(UidError, match="one label per row"):
        uidil.Demonstrations.from_arrays(obs, np.zeros((6, 1)), task="t", sources=["a"])
    with pytest.raises(UidError, match="non-finite"):
        uidil.Demonstrations.from_arrays(obs * np.nan, np.zeros((6, 1)), task="t")


@pytest.fixture(scope="module")
def fast_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("api") / "run"
    cfg = uidil.TrainConfig.from_preset("fast", method="gail", out=str(out))
    return uidil.train(cfg, uidil.load_demonstrations("halfcheetah-v5-d2"))


def test_predict_takes_one_observation_or_a_batch_and_clips_like_sb3(fast_run, tmp_path):
    policy = uidil.load_policy(fast_run["run_dir"])
    obs = uidil.load_demonstrations("halfcheetah-v5-d2").observations[:5]
    one, state = policy.predict(obs[0])
    batch, _ = policy.predict(obs)
    assert state is None and one.shape == (6,) and batch.shape == (5, 6)
    assert np.allclose(one, batch[0]) and np.all(np.abs(batch) <= 1.0)
    sampled = np.stack([policy.predict(obs[0], deterministic=False)[0] for _ in range(20)])
    assert sampled.std(0).min() > 0  # the sample is not the mean
    with pytest.raises(UidError, match="observation of size 17"):
        policy.predict(np.zeros(5))
    with pytest.raises(UidError, match="NaN"):
        policy.predict(np.full(17, np.nan))
    saved = policy.save(tmp_path / "p.pt")
    again = uidil.load_policy(saved)
    assert np.array_equal(again.predict(obs)[0], batch)
    assert again.task == "HalfCheetah-v5" and again.obs_dim == 17
    (tmp_path / "junk.pt").write_bytes(b"not a policy")
    with pytest.raises(UidError, match="cannot read"):
        uidil.load_policy(tmp_path / "junk.pt")


def test_best_checkpoint_holds_the_best_evaluation(fast_run):
    import json

    import torch

    run = Path(fast_run["run_dir"])
    rows = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
    best = torch.load(run / "checkpoints/best.pt", weights_only=False)
    returns = [r["eval/return_mean"] for r in rows]
    assert best["eval_return"] == pytest.approx(max(returns))
    assert best["step"] == rows[int(np.argmax(returns))]["step"]
    res = runner.invoke(app, ["eval", str(run), "--checkpoint", "best", "--episodes", "2"])
    assert res.exit_code == 0 and "(best, mean action)" in res.output
    res = runner.invoke(app, ["eval", str(run), "--checkpoint", "bestest"])
    assert res.exit_code == 2 and "Did you mean 'best'" in res.output


def test_train_refuses_bad_input_before_writing(tmp_path):
    demos = uidil.load_demonstrations("halfcheetah-v5-d2")
    out = tmp_path / "r"
    with pytest.raises(UidError, match="alpha"):
        uidil.train(uidil.TrainConfig.from_preset("fast", alpha=3.0, out=str(out)), demos)
    assert not out.exists()
    with pytest.raises(UidError, match="config.out is required"):
        uidil.train(uidil.TrainConfig(), demos)


def _demos_of_size(path: Path, obs_dim: int, act_dim: int, task: str | None) -> Path:
    from uidil.data import save

    rng = np.random.default_rng(0)
    d = uidil.Demonstrations.from_arrays(
        rng.normal(size=(400, obs_dim)), rng.uniform(-0.3, 0.3, (400, act_dim)), task=task, episode_ends=[199, 399]
    )
    return save(d, path)


def test_any_gymnasium_task_humanoid_with_the_size_check(tmp_path):
    good = _demos_of_size(tmp_path / "h.h5", 348, 17, "Humanoid-v5")
    res = runner.invoke(
        app,
        [
            "train",
            "--method",
            "gail",
            "--demos",
            str(good),
            "--preset",
            "fast",
            "--quiet",
            "--out",
            str(tmp_path / "run"),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "Humanoid-v5" in res.output
    small = _demos_of_size(tmp_path / "s.h5", 17, 6, None)
    res = runner.invoke(
        app,
        [
            "train",
            "--method",
            "gail",
            "--task",
            "Humanoid-v5",
            "--demos",
            str(small),
            "--preset",
            "fast",
            "--out",
            str(tmp_path / "run2"),
        ],
    )
    assert res.exit_code == 2 and "does not fit task Humanoid-v5" in res.output
    assert not (tmp_path / "run2").exists()
    res = runner.invoke(app, ["train", "--task", "Humanoidd-v5", "--demos", str(small), "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "Did you mean 'Humanoid-v5'" in res.output


def test_module_colon_env_id_imports_the_module_that_registers_it(tmp_path, monkeypatch):
    pkg = tmp_path / "mytasks.py"
    pkg.write_text(
        textwrap.dedent("""
        import gymnasium as gym
        gym.register("MyPendulum-v0", entry_point="gymnasium.envs.classic_control:PendulumEnv",
                     max_episode_steps=200)
    """)
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}:{':'.join(sys.path)}")  # the environment workers import it too
    demos = _demos_of_size(tmp_path / "p.h5", 3, 1, None)
    res = runner.invoke(
        app,
        [
            "train",
            "--method",
            "gail",
            "--task",
            "mytasks:MyPendulum-v0",
            "--demos",
            str(demos),
            "--preset",
            "fast",
            "--quiet",
            "--out",
            str(tmp_path / "run"),
        ],
    )
    assert res.exit_code == 0, res.output
    res = runner.invoke(
        app, ["train", "--task", "nosuch_module:X-v0", "--demos", str(demos), "--out", str(tmp_path / "r2")]
    )
    assert res.exit_code == 2 and "cannot import module 'nosuch_module'" in res.output


def test_help_reads_right():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and uidil.__version__ in res.output
    assert runner.invoke(app, ["-h"]).exit_code == 0
    res = runner.invoke(app, ["train", "-h"], env={"COLUMNS": "200"})
    assert res.exit_code == 0
    for panel in ("What is trained", "Objective", "Discriminator", "Generator (RL)", "Evaluation", "Run"):
        assert panel in res.output
    assert "<bool>" not in res.output and "--no-bootstrap-truncation" in res.output
    assert re.search(r"--out .*Required", res.output) and re.search(r"--demos .*Required", res.output)


def test_no_flag_turns_a_setting_off(tmp_path):
    import json

    res = runner.invoke(
        app,
        [
            "train",
            "--method",
            "gail",
            "--demos",
            "src/uidil/datasets/halfcheetah-v5-d2.h5",
            "--no-bootstrap-truncation",
            "--preset",
            "fast",
            "--quiet",
            "--out",
            str(tmp_path / "r"),
        ],
    )
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "r/config.json").read_text())["bootstrap_truncation"] is False


@pytest.mark.parametrize(
    "make, message",
    [
        (
            lambda d, o: uidil.train(uidil.TrainConfig(method="gail", divergence="kl", demos=str(d), out=o)),
            "--divergence was set in the TrainConfig but method 'gail' does not read it",
        ),
        (
            lambda d, o: uidil.train(uidil.TrainConfig.from_preset("fast", alpha="0.7", demos=str(d), out=o)),
            "--alpha must be a number",
        ),
        (
            lambda d, o: uidil.train(uidil.TrainConfig.from_preset("fast", hidden="32,32", demos=str(d), out=o)),
            "hidden must be layer sizes",
        ),
        (
            lambda d, o: uidil.train(uidil.TrainConfig.from_preset("fast", demos=str(d), out=o), 42),
            "demos must be a uidil.Demonstrations",
        ),
    ],
)
def test_the_api_refuses_what_the_command_line_refuses_before_writing(d2_demos, tmp_path, make, message):
    """Issue 26: these trained, or failed inside torch after writing a folder, or raised raw TypeErrors."""
    out = str(tmp_path / "run")
    with pytest.raises(uidil.UidError, match=message):
        make(d2_demos, out)
    assert not (tmp_path / "run").exists()


def test_predict_refuses_what_is_not_an_observation(d2_demos, tmp_path):
    summary = uidil.train(
        uidil.TrainConfig.from_preset("fast", method="bc", demos=str(d2_demos), out=str(tmp_path / "bc"))
    )
    policy = uidil.load_policy(summary["run_dir"])
    with pytest.raises(uidil.UidError, match="predict expects numbers"):
        policy.predict("abc")


def test_command_lists_show_each_summary_on_one_paragraph():
    """`uid --help` and `uid demos --help` list each command's first docstring paragraph joined, not broken
    where the source breaks its lines."""
    from uidil.cli import app

    def commands(group):
        yield from group.registered_commands
        for sub in group.registered_groups:
            yield from commands(sub.typer_instance)

    infos = list(commands(app))
    assert len(infos) > 15
    assert all(info.short_help and "\n" not in info.short_help for info in infos if info.callback.__doc__)
    res = CliRunner().invoke(app, ["demos", "--help"], env={"COLUMNS": "250"})
    line = next(x for x in res.output.splitlines() if " import " in x)
    assert "one source per file, robomimic one per mask" in line


def test_command_help_keeps_sentences_on_one_line():
    """Each command's own help (`uid train --help`, ...) breaks lines where the terminal does, not where the
    docstring's source does; list items keep their own lines."""
    from uidil.cli import app, reflow

    assert reflow("A b.\n\nSome text that\ngoes on.\n- one\n- two\n    uid x") == (
        "A b.\n\nSome text that goes on.\n- one\n- two\n    uid x"
    )
    res = CliRunner().invoke(app, ["quickstart", "--help"], env={"COLUMNS": "250"})
    assert "its share of the optimal demonstrator's and its wall time;" in res.output
    res = CliRunner().invoke(app, ["sweep", "--help"], env={"COLUMNS": "250"})
    assert "a failed run is retried up to --retries times" in res.output
