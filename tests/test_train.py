"""End to end: the command line, run folders, determinism, bad input, resume, a learning test."""

import json
import time

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from uidil.algorithms.run import train_run
from uidil.cli import app
from uidil.config import TrainConfig
from uidil.data import Demonstrations, save
from uidil.envs.toy import TASK_ID, scripted_demos

runner = CliRunner()


def uid(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def fast(d2_demos, out, *extra):
    return uid("train", "--demos", d2_demos, "--preset", "fast", "--out", out, "--quiet", *extra)


def returns(run):
    return [json.loads(line)["eval/return_mean"] for line in (run / "metrics.jsonl").read_text().splitlines()]


@pytest.mark.parametrize("method, learner", [("uid-gail", "trpo"), ("gail", "trpo"), ("uid-gail", "ppo")])
def test_fast_preset_end_to_end(d2_demos, tmp_path, method, learner):
    out = tmp_path / method
    res = fast(d2_demos, out, "--method", method, "--learner", learner)
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    for key in ("method", "task", "seed", "steps", "final_return", "steps_per_second"):
        assert summary[key] is not None
    assert summary["method"] == method and summary["steps"] >= 2000
    assert summary["env_steps"] == summary["steps"]  # no setup rollouts: the training loop's steps only
    config = json.loads((out / "config.json").read_text())
    assert config["preset"] == "fast" and config["method"] == method
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert len(rows) == 2
    # the discriminator's verdict on each of the four hidden sources is logged for analyses
    assert sum(k.startswith("disc/p_demo/") for k in rows[-1]) == 4
    assert (out / "checkpoints" / "latest.pt").exists()
    res = uid("eval", out, "--episodes", "2")
    assert res.exit_code == 0 and "return" in res.output


def test_same_seed_same_evaluations(d2_demos, tmp_path):
    for name, seed in (("a", 0), ("b", 0), ("c", 1)):
        assert fast(d2_demos, tmp_path / name, "--seed", seed).exit_code == 0
    assert returns(tmp_path / "a") == returns(tmp_path / "b")
    assert returns(tmp_path / "a") != returns(tmp_path / "c")


from uidil.algorithms.methods import METHODS  # noqa: E402

BLIND = sorted(name for name, m in METHODS.items() if not m.reads_quality)


@pytest.mark.parametrize("method", BLIND)
def test_learners_never_see_hidden_labels(d2_demos, tmp_path, method):
    """Shuffling the sources and rewards of the demonstrations changes nothing in training: only the
    methods that declare ``reads_quality`` (2IWIL, IC-GAIL, T-REX) may use them."""
    from uidil.data import load

    demos = load(d2_demos)
    rng = np.random.default_rng(0)
    shuffled = Demonstrations(
        observations=demos.observations,
        actions=demos.actions,
        next_observations=demos.next_observations,
        next_known=demos.next_known,
        terminated=demos.terminated,
        truncated=demos.truncated,
        rewards=rng.permutation(demos.rewards),
        source=rng.permutation(demos.source),
        source_names=demos.source_names,
        task=demos.task,
        metadata=demos.metadata,
    )
    save(shuffled, tmp_path / "shuffled.h5")
    # 'episodes' mixing would read the sources to balance them; 'authors' with one source per file too,
    # so compare under a mixing that takes everything: the same rows, labels shuffled.
    for name, path in (("orig", d2_demos), ("shuf", tmp_path / "shuffled.h5")):
        cfg = TrainConfig(method=method, demos=str(path), out=str(tmp_path / name), mixing="all")
        from uidil.config import apply_preset

        summary = train_run(apply_preset(cfg, "fast", explicit={"mixing", "demos", "out"}), progress=False)
        assert summary["steps"] > 0
    assert returns(tmp_path / "orig") == returns(tmp_path / "shuf")


def _policy_tensors(run) -> dict:
    import torch

    state = torch.load(run / "checkpoints" / "latest.pt", map_location="cpu", weights_only=False)
    out = {f"policy.{k}": v for k, v in state["policy"].items()}
    for i, member in enumerate(state.get("ensemble", [])):
        out |= {f"ensemble{i}.{k}": v for k, v in member.items()}
    return out


#: methods that read the environment's reward by design: RL itself
READS_REWARD = {"rl"}


@pytest.mark.parametrize("method", [m for m in BLIND if m not in READS_REWARD] + ["rl"])
def test_the_environment_reward_never_reaches_a_label_free_method(d2_demos, tmp_path, method):
    """The reward-channel half of the label-shuffle test: the task's reward replaced by a constant in a wrapper
    (tests/reward_channel.py: termination and observations unchanged) leaves every method that claims to read no
    reward with the same policy, bit for bit, and the same episode lengths; RL, which does read it, is the check
    that the test can fail (a method choosing by rollout return fails it as RL does)."""
    import dataclasses

    import torch

    from uidil.config import apply_preset
    from uidil.data import load

    runs = {}
    for task in ("reward_channel:Same-v5", "reward_channel:Constant-v5"):
        out = tmp_path / task.split(":")[1]
        demos = tmp_path / f"{out.name}.h5"  # the same rows, recorded on the wrapped task
        save(dataclasses.replace(load(d2_demos), task=task), demos)
        cfg = TrainConfig(method=method, demos=str(demos), out=str(out), task=task, mixing="all")
        train_run(apply_preset(cfg, "fast", explicit={"mixing", "demos", "out", "task"}), progress=False)
        runs[task] = _policy_tensors(out)
    same, constant = runs.values()
    identical = same.keys() == constant.keys() and all(torch.equal(same[k], constant[k]) for k in same)
    assert identical == (method not in READS_REWARD), method
    lengths = {
        t: [
            json.loads(x)["eval/length_mean"]
            for x in (tmp_path / t.split(":")[1] / "metrics.jsonl").read_text().splitlines()
        ]
        for t in runs
    }
    if method not in READS_REWARD:
        assert lengths["reward_channel:Same-v5"] == lengths["reward_channel:Constant-v5"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--demos", "missing.h5"], "missing.h5"),
        (["--method", "uid-gial"], "uid-gail"),
        (["--task", "HalfCheetah-v9"], "HalfCheetah-v5"),
        (["--alpha", "1.5"], "alpha"),
        (["--correction", "nnpuu"], "nnpu"),
        (["--mixing", "author"], "authors"),
        (["--preset", "fats"], "fast"),
        (["--task", "Hopper-v5"], "observation size 17"),
    ],
)
def test_bad_input_fails_before_training(d2_demos, tmp_path, args, message):
    out = tmp_path / "run"
    base = {"--demos": str(d2_demos), "--out": str(out)}
    for i in range(0, len(args), 2):
        base[args[i]] = args[i + 1]
    flat = [x for kv in base.items() for x in kv]
    res = uid("train", "--preset", "fast", "--quiet", *flat)
    assert res.exit_code == 2
    lines = [line for line in res.output.strip().splitlines() if line.strip()]
    assert lines[0].startswith("error:") and message in res.output, res.output
    assert not out.exists()


def test_bad_demonstration_files(tmp_path):
    raw = tmp_path / "raw.h5"
    with h5py.File(raw, "w") as f:
        f["expert_states"] = np.zeros((3, 17))
    res = uid("train", "--demos", raw, "--out", tmp_path / "r1", "--preset", "fast")
    assert res.exit_code == 2 and res.output.startswith("error:")
    res = uid("demos", "import", raw, "--task", "HalfCheetah-v5", "--out", tmp_path / "x.h5")
    assert res.exit_code == 2 and "expert_actions" in res.output
    with h5py.File(tmp_path / "nan.h5", "w") as f:
        f["expert_states"] = np.full((3, 17), np.nan)
        f["expert_actions"] = np.zeros((3, 6))
        f["expert_masks"] = np.array([1, 1, 0])
        f["expert_rewards"] = np.zeros(3)
        f["expert_source_path"] = b"x"
    res = uid("demos", "import", tmp_path / "nan.h5", "--task", "HalfCheetah-v5", "--out", tmp_path / "y.h5")
    assert res.exit_code == 2 and "nan" in res.output.lower()
    assert not (tmp_path / "r1").exists() and not (tmp_path / "y.h5").exists()


def test_existing_run_is_kept_and_resume_continues(d2_demos, tmp_path):
    out = tmp_path / "run"
    assert fast(d2_demos, out, "--steps", "1000").exit_code == 0
    before = (out / "summary.json").read_text()
    res = fast(d2_demos, out)
    assert res.exit_code == 2 and "--overwrite" in res.output
    assert (out / "summary.json").read_text() == before
    res = uid("train", "--out", out, "--resume", "--steps", "2000", "--quiet")
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 2000
    steps = [json.loads(x)["step"] for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert steps == sorted(steps) and steps[-1] == 2000 and len(steps) == len(set(steps))


def test_methods_lists_every_method():
    from uidil.algorithms.methods import METHODS

    res = uid("methods")
    assert res.exit_code == 0
    for name, m in METHODS.items():
        assert name in res.output and m.paper.split(",")[0] in res.output


def test_quickstart_says_what_to_pass(tmp_path, monkeypatch):
    import uidil.quickstart

    monkeypatch.setattr(uidil.quickstart, "shipped_dataset", lambda name: None)
    res = uid("quickstart", "--out", tmp_path / "q")
    assert res.exit_code == 2 and "TRAJ_h5_D2" in res.output


def test_quickstart_fast(d2_files, tmp_path):
    """Methods side by side under the demonstrators' returns, with % of the optimal one; a second call reuses
    the finished runs; a typo in --methods fails before anything trains."""
    out = tmp_path / "q"
    res = uid(
        "quickstart", d2_files[0].parent, "--out", out, "--preset", "fast", "--methods", "bc,gail,uid-gail", "--quiet"
    )
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "normal0.00 │ 4129.0" in text and "normal0.60 │ 567.9" in text  # the demonstrators, best first
    for method in ("bc", "gail", "uid-gail"):
        assert f"{method} done" in res.output
    summary = json.loads((out / "HalfCheetah-v5/D2/bc/seed0/summary.json").read_text())
    assert summary["env_steps"] == 0  # cloning steps no environment outside its evaluations
    share = f"{100 * summary['final_return'] / 4129.034184807655:.0f}%"
    assert f"│ bc │ {summary['final_return']:.1f} │ {share} │" in text, text
    assert (out / "learning-curves.png").stat().st_size > 0
    stamp = (out / "HalfCheetah-v5/D2/gail/seed0/summary.json").stat().st_mtime_ns
    res = uid("quickstart", d2_files[0].parent, "--out", out, "--preset", "fast", "--methods", "bc,gail", "--quiet")
    assert res.exit_code == 0 and (out / "HalfCheetah-v5/D2/gail/seed0/summary.json").stat().st_mtime_ns == stamp
    res = uid("quickstart", d2_files[0].parent, "--out", tmp_path / "typo", "--preset", "fast", "--methods", "bc,gial")
    assert res.exit_code == 2 and "gail" in res.output and not (tmp_path / "typo" / "HalfCheetah-v5").exists()


def test_quickstart_progress_names_each_methods_steps(tmp_path, monkeypatch):
    """Off a terminal (a log, nohup) the quickstart prints a plain line every $UIDIL_LOG_SECONDS naming each
    method's steps and last evaluation, read from the runs' heartbeats."""
    import io

    from rich.console import Console

    from uidil.quickstart import _Progress

    monkeypatch.setenv("UIDIL_LOG_SECONDS", "0")
    for name, beat in {"a/gail": {"step": 250_000, "last_return": 1523.44}, "a/bc": {"step": 10}}.items():
        (tmp_path / name).mkdir(parents=True)
        (tmp_path / name / "progress.json").write_text(json.dumps(beat))
    buf = io.StringIO()
    console = Console(file=buf, force_terminal=False, width=300)
    names = ["a/bc", "a/gail", "a/uid-gail"]
    bar = _Progress(
        tmp_path,
        names,
        {"a/bc": 10, "a/gail": 1_000_000, "a/uid-gail": 1_000_000},
        console,
        {"a/bc": "bc", "a/gail": "gail", "a/uid-gail": "uid-gail"},
    )
    bar.done.add("a/bc")
    assert bar.fraction() == pytest.approx((1 + 0.25 + 0) / 3)
    with bar:
        time.sleep(2.5)
    text = buf.getvalue()
    assert "quickstart 42% (" in text, text
    assert "bc done; gail 250,000/1,000,000, last evaluation 1523.4; uid-gail waiting" in text, text


def test_uid_gail_learns_point_goal(tmp_path):
    """Expert + noisy demonstrations on a 2-D reaching task: the learner must beat an untrained
    policy (about -45) by far; the expert scores about -2.5, its noisy version about -8.

    Without the default gradient penalty: the toy's demonstrations lie within about 0.1 of the
    origin, where a discriminator held to unit gradients cannot tell states apart (with any penalty,
    GAIL's and UID-GAIL's returns fall to about -60 .. -98 on this toy; docs/methods/uid-gail.md)."""
    demos = Demonstrations.concatenate(
        [scripted_demos(10, 0.0, seed=1, name="expert"), scripted_demos(10, 1.0, seed=2, name="noisy")]
    )
    save(demos, tmp_path / "toy.h5")
    cfg = TrainConfig(
        method="uid-gail",
        task=TASK_ID,
        demos=str(tmp_path / "toy.h5"),
        steps=40_000,
        out=str(tmp_path / "run"),
        batch_size=1000,
        num_envs=10,
        num_workers=0,
        eval_every=5000,
        hidden=(32, 32),
        mixing="episodes",
        max_kl=0.02,
        grad_penalty=0.0,
        correction="nnpu",
    )
    summary = train_run(cfg, progress=False)
    first, last = returns(tmp_path / "run")[0], summary["last_return"]
    assert first < -30
    assert last > -20, returns(tmp_path / "run")


@pytest.mark.parametrize("method", sorted(name for name, m in METHODS.items() if m.reads_quality))
def test_methods_that_read_quality_run_fast(d2_demos, tmp_path, method):
    res = fast(d2_demos, tmp_path / method, "--method", method)
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / method / "summary.json").read_text())["final_return"] is not None


@pytest.mark.slow  # a learning test: python -m pytest -m slow
def test_drex_learns_point_goal(tmp_path):
    """Reward-learning family: D-REX (BC, noisy BC rollouts ranked by noise, Bradley-Terry reward,
    then TRPO on it) must beat an untrained policy (about -45) by a wide margin."""
    demos = Demonstrations.concatenate(
        [scripted_demos(4, n, seed=i + 1, name=f"noise{n}") for i, n in enumerate([0.0, 0.5, 1.0, 2.0])]
    )
    save(demos, tmp_path / "toy.h5")
    cfg = TrainConfig(
        method="d-rex",
        task=TASK_ID,
        demos=str(tmp_path / "toy.h5"),
        steps=30_000,
        out=str(tmp_path / "run"),
        batch_size=1000,
        num_envs=10,
        num_workers=0,
        eval_every=5000,
        hidden=(32, 32),
        mixing="all",
        max_kl=0.02,
        rex_pairs=1000,
        rex_snippet=20,
        rex_iterations=500,
        bc_steps=1000,
    )
    summary = train_run(cfg, progress=False)
    assert summary["final_return"] > -30, returns(tmp_path / "run")


def test_eval_of_an_ensemble_run(d2_demos, tmp_path):
    assert fast(d2_demos, tmp_path / "bcnd", "--method", "bcnd").exit_code == 0
    res = uid("eval", tmp_path / "bcnd", "--episodes", "2")
    assert res.exit_code == 0 and "return" in res.output
    res = uid("eval", tmp_path / "nothing")
    assert res.exit_code == 2 and "not a run folder" in res.output


def test_eval_stochastic_samples_the_policy(d2_demos, tmp_path):
    """--stochastic plays sampled actions: other returns than the mean action's, the same ones again
    with the same --seed, other ones with another."""
    from uidil.evaluate import evaluate_run

    assert fast(d2_demos, tmp_path / "run").exit_code == 0
    mean = evaluate_run(tmp_path / "run", episodes=2)
    sampled = evaluate_run(tmp_path / "run", episodes=2, stochastic=True)
    assert not np.allclose(mean, sampled)
    np.testing.assert_array_equal(sampled, evaluate_run(tmp_path / "run", episodes=2, stochastic=True))
    assert not np.allclose(sampled, evaluate_run(tmp_path / "run", episodes=2, seed=7, stochastic=True))
    res = uid("eval", tmp_path / "run", "--episodes", "2", "--stochastic")
    assert res.exit_code == 0 and "sampled actions" in res.output
    res = uid("eval", tmp_path / "run", "--stochastic", "--video", tmp_path / "v.mp4")
    assert res.exit_code == 2 and "--stochastic" in res.output and not (tmp_path / "v.mp4").exists()


def test_expert_train_keeps_checkpoints_and_resumes(tmp_path):
    out = tmp_path / "expert"
    args = [
        "expert",
        "train",
        "--task",
        TASK_ID,
        "--preset",
        "fast",
        "--batch-size",
        "500",
        "--eval-every",
        "500",
        "--checkpoint-every",
        "1000",
        "--out",
        out,
        "--quiet",
    ]
    res = uid(*args, "--steps", "2000")
    assert res.exit_code == 0, res.output
    info = json.loads((out / "expert.json").read_text())
    assert [c["step"] for c in info["checkpoints"]] == [1000, 2000]
    assert all(c["eval_return"] is not None for c in info["checkpoints"])
    assert info["final"] == "checkpoints/step_2000.pt"
    assert uid(*args, "--steps", "2000").exit_code == 2  # an existing expert is kept
    res = uid("expert", "train", "--out", out, "--resume", "--steps", "3000", "--quiet")
    assert res.exit_code == 0, res.output
    info = json.loads((out / "expert.json").read_text())
    assert [c["step"] for c in info["checkpoints"]] == [1000, 2000, 3000]
    from uidil.experts import load_expert

    expert = load_expert(out)
    assert expert.final.step == 3000


# --- evaluation schedule, summary, logs ------------------------------------------------------


def toy_config(tmp_path, name="run", **fields) -> TrainConfig:
    """A fast-preset run on the toy task with two labelled sources (expert and noisy)."""
    from uidil.config import apply_preset

    path = tmp_path / "toy.h5"
    if not path.exists():
        save(
            Demonstrations.concatenate(
                [scripted_demos(4, 0.0, seed=1, name="expert"), scripted_demos(4, 1.0, seed=2, name="noisy")]
            ),
            path,
        )
    fields.setdefault("method", "gail")
    cfg = TrainConfig(task=TASK_ID, demos=str(path), out=str(tmp_path / name), **fields)
    return apply_preset(cfg, "fast", explicit={"task", "demos", "out", *fields})


def rows_of(run):
    return [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]


def test_tail_schedule_evaluates_where_the_schedule_says(tmp_path):
    from uidil.config import evaluations

    cfg = toy_config(tmp_path, eval_schedule="tail", eval_every=500, eval_sparse_every=1000, eval_window=2, steps=4000)
    summary = train_run(cfg, progress=False)
    rows = rows_of(tmp_path / "run")
    # the final window (the last 2 evaluations, steps 3000 to 4000) every 500 steps; every 1000 before it
    assert [r["step"] for r in rows] == [1000, 2000, 3000, 3500, 4000]
    returns_ = [r["eval/return_mean"] for r in rows]
    assert summary["evaluations"] == 5 == evaluations(cfg)
    assert summary["eval_schedule"] == "tail"
    assert summary["return_last100"] == pytest.approx(np.mean(returns_[-2:]), rel=1e-12)
    assert summary["final_return"] == pytest.approx(np.mean(returns_), rel=1e-12)  # 5 < final_window 10


def test_run_folder_records_settings_sources_heartbeat_and_tensorboard(tmp_path):
    import os

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from uidil.algorithms.methods import resolve_defaults
    from uidil.algorithms.reads import settings_read

    cfg = toy_config(tmp_path, method="pu-gail")
    summary = train_run(cfg, progress=False)
    out = tmp_path / "run"
    saved = json.loads((out / "summary.json").read_text())
    assert saved == json.loads(json.dumps(summary))
    # exactly the fields the method read: pu-gail's correction is recorded, UID's alpha is not
    assert saved["settings"] == json.loads(json.dumps(settings_read(resolve_defaults(cfg))))
    # the method's defaults are recorded as values (pu-gail: nnpu; every adversarial method: penalty 10)
    assert summary["settings"]["correction"] == "nnpu" and summary["settings"]["pu_prior"] == 0.5
    stored = json.loads((out / "config.json").read_text())
    assert cfg.grad_penalty is None and stored["grad_penalty"] == 10.0 and stored["correction"] == "nnpu"
    assert "alpha" not in summary["settings"]
    assert not {"alpha", "divergence", "correction"} & set(summary)
    assert summary["demos_name"] == "toy" and summary["eval_schedule"] == "paper" and summary["evaluations"] == 2
    # the training set's sources (authors mixing: the first 1,000 transitions of each; 200 here)
    assert [(s["name"], s["transitions"]) for s in summary["demo_sources"]] == [("expert", 200), ("noisy", 200)]
    expert, noisy = (s["mean_return"] for s in summary["demo_sources"])
    assert expert > noisy
    # and each source's return over the whole file, which names the best demonstrator in reports
    from uidil.data import load

    whole = {r["name"]: r["mean_return"] for r in load(cfg.demos).source_table()}
    assert [s["file_mean_return"] for s in summary["demo_sources"]] == pytest.approx([whole["expert"], whole["noisy"]])
    # the heartbeat of the last evaluation
    beat = json.loads((out / "progress.json").read_text())
    assert set(beat) == {"step", "steps", "last_return", "time", "pid", "host"}
    assert beat["step"] == beat["steps"] == 2000 and beat["pid"] == os.getpid()
    assert beat["last_return"] == summary["last_return"]
    # every numeric value of every metrics row as a TensorBoard scalar at its step
    acc = EventAccumulator(str(out / "tb"))
    acc.Reload()
    rows = rows_of(out)
    assert {"eval/return_mean", "disc/loss", "disc/p_demo/expert"} <= set(acc.Tags()["scalars"])
    events = acc.Scalars("eval/return_mean")
    assert [e.step for e in events] == [r["step"] for r in rows] == [1000, 2000]
    assert [e.value for e in events] == pytest.approx([r["eval/return_mean"] for r in rows], rel=1e-6)


def test_progress_lines_without_a_terminal(tmp_path, monkeypatch, capsys):
    """Under nohup or a scheduler (stderr not a terminal): a plain line every UIDIL_LOG_SECONDS."""
    monkeypatch.setenv("UIDIL_LOG_SECONDS", "0")
    train_run(toy_config(tmp_path), progress=True)
    lines = capsys.readouterr().err.strip().splitlines()
    label = f"gail {TASK_ID} seed 0: "
    assert all(line.startswith(label) for line in lines), lines
    assert lines[0] == label + "start at step 0/2,000"
    assert "step 1,000/2,000, last evaluation -" in lines[2] and "steps/s" in lines[2]
    assert lines[-1].startswith(label + "done, step 2,000/2,000, last evaluation ")
    assert len(lines) == 2 + 4  # start, one per iteration of 500 steps, done


def test_bc_selects_progress_says_its_selection_rollouts(tmp_path, monkeypatch, capsys):
    """Between its last clone and its final evaluation bc-select rolls every candidate out: its progress line
    says which (a minute on a slow task, with no step to count)."""
    monkeypatch.setenv("UIDIL_LOG_SECONDS", "0")
    train_run(toy_config(tmp_path, method="bc-select"), progress=True)
    err = capsys.readouterr().err
    assert "selection rollouts 0/" in err and "selection rollouts 11/12" in err, err


def test_an_ensembles_progress_says_which_clone_trains(tmp_path, monkeypatch, capsys):
    """The clones before an ensemble's last are not evaluated along the way: the progress line says which clone
    trains and how far it is (a recurrent clone takes minutes), and the run's numbers are those without the notes."""
    from uidil.algorithms import offline

    monkeypatch.setenv("UIDIL_LOG_SECONDS", "0")
    cfg = toy_config(tmp_path / "a", method="bc", bc_ensemble=3)
    with_notes = train_run(cfg, progress=True)["final_return"]
    err = capsys.readouterr().err
    assert "clone 1/3, gradient step 0/" in err and "clone 2/3, gradient step" in err, err
    assert f"clone 2/3, gradient step {cfg.bc_steps:,}/{cfg.bc_steps:,}" in err, err
    original = offline._clone

    def silent(job, data, k, on_eval=None, reseed=True):  # the clones before the last fitted without a callback
        return original(job, data, k, on_eval if k == int(job.cfg.bc_ensemble) - 1 else None, reseed)

    monkeypatch.setattr(offline, "_clone", silent)
    assert train_run(toy_config(tmp_path / "b", method="bc", bc_ensemble=3))["final_return"] == with_notes


def test_progress_reporter_rate_limits_itself(monkeypatch):
    import io

    from uidil.algorithms.progress import ProgressReporter

    monkeypatch.delenv("UIDIL_LOG_SECONDS", raising=False)
    stream = io.StringIO()
    rep = ProgressReporter(True, "x", 100, stream=stream)
    assert not rep.tty and rep.every == 30.0
    rep.start()
    for step in range(10, 101, 10):
        rep.update(step, -1.5, 1000.0)
    rep.stop(100, -1.5, 1000.0)
    lines = stream.getvalue().splitlines()
    assert lines[0] == "x: start at step 0/100"
    assert lines[1].startswith("x: done, step 100/100, last evaluation -1.5, 1,000 steps/s") and len(lines) == 2
    # a note (what the run does between steps, e.g. bc-select's selection rollouts) rides on the line
    monkeypatch.setenv("UIDIL_LOG_SECONDS", "0")
    noted = io.StringIO()
    rep = ProgressReporter(True, "x", 100, stream=noted)
    rep.start()
    rep.update(75, 12.0, note="selection rollouts 4/13")
    assert noted.getvalue().splitlines()[1].startswith("x: step 75/100, last evaluation 12.0, selection rollouts 4/13")
    silent = io.StringIO()
    rep = ProgressReporter(False, "x", 100, stream=silent)
    rep.start()
    rep.stop(100, None)
    assert silent.getvalue() == ""


@pytest.mark.parametrize(
    "fields, env, message",
    [
        ({"eval_schedule": "tial"}, None, "Did you mean 'tail'"),
        ({"eval_window": 0}, None, "--eval-window must be >= 1"),
        ({"eval_schedule": "tail", "eval_every": 500, "eval_sparse_every": 100}, None, "eval-sparse-every"),
        ({"eval_every": 0}, None, "--eval-every must be >= 1"),
        ({"checkpoint_every": -1}, None, "checkpoint-every"),
        ({}, "soon", "UIDIL_LOG_SECONDS"),
    ],
)
def test_bad_schedule_fails_before_anything_is_written(tmp_path, monkeypatch, fields, env, message):
    from uidil.errors import UidError

    if env is not None:
        monkeypatch.setenv("UIDIL_LOG_SECONDS", env)
    cfg = toy_config(tmp_path, **fields)
    with pytest.raises(UidError, match=message):
        train_run(cfg, progress=False)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--seed", "-1"], "seed"),
        (["--torch-threads", "-3"], "torch-threads"),
        (["--env-kwarg", "forward_reward_weight=abc"], "fails to step"),
        (["--env-kwarg", "max_episode_steps=-1"], "max_episode_steps"),
        (["--disc-updates", "0"], "untrained"),
        (["--trpo-kl-std", "ful"], "Did you mean 'full'"),
    ],
)
def test_more_bad_input_fails_before_anything_is_written(d2_demos, tmp_path, args, message):
    res = fast(d2_demos, tmp_path / "r", *args)
    assert res.exit_code == 2 and message in res.output and res.output.startswith("error:"), res.output
    assert not (tmp_path / "r").exists()


def test_trpo_kl_std_full_trains_and_is_recorded(d2_demos, tmp_path):
    res = fast(d2_demos, tmp_path / "r", "--trpo-kl-std", "full")
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "r" / "config.json").read_text())["trpo_kl_std"] == "full"


def test_bc_obs_noise_trains_and_is_recorded(d2_demos, tmp_path):
    res = fast(d2_demos, tmp_path / "r", "--method", "bc", "--bc-obs-noise", "0.1")
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "r" / "config.json").read_text())["bc_obs_noise"] == 0.1
    res = fast(d2_demos, tmp_path / "bad", "--method", "bc", "--bc-obs-noise", "-1")
    assert res.exit_code == 2 and "bc-obs-noise" in res.output, res.output
    assert not (tmp_path / "bad").exists()


def test_an_out_that_cannot_be_made_is_a_clean_error(d2_demos, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = fast(d2_demos, blocker / "run")
    assert res.exit_code == 2 and "cannot make the run folder" in res.output


def test_resume_extends_the_budget_in_config_and_refuses_a_finished_run(d2_demos, tmp_path):
    out = tmp_path / "r"
    assert fast(d2_demos, out).exit_code == 0
    res = uid("train", "--out", out, "--resume", "--quiet")
    assert res.exit_code == 2 and "already finished" in res.output
    res = uid("train", "--out", out, "--resume", "--steps", "3000", "--quiet")
    assert res.exit_code == 0, res.output
    assert json.loads((out / "config.json").read_text())["steps"] == 3000


def test_a_copied_run_folder_resumes_itself_from_another_directory(d2_demos, tmp_path, monkeypatch):
    """Run folders are relocatable: --resume continues the folder --out names, wherever it was made."""
    import shutil

    out = tmp_path / "a" / "run"
    assert fast(d2_demos, out, "--steps", "1000").exit_code == 0
    copy = tmp_path / "b" / "copy"
    shutil.copytree(out, copy)
    monkeypatch.chdir(tmp_path / "b")
    res = uid("train", "--out", "copy", "--resume", "--steps", "2000", "--quiet")
    assert res.exit_code == 0, res.output
    assert json.loads((copy / "summary.json").read_text())["steps"] >= 2000
    assert json.loads((out / "summary.json").read_text())["steps"] == 1000  # the original is untouched


def test_ctrl_c_checkpoints_and_resumes_to_the_same_evaluations(d2_demos, tmp_path):
    """SIGINT to the whole process group: the run stops at the end of an iteration with a checkpoint
    (environments included) and says how to resume; resuming gives an uninterrupted run's numbers."""
    import os
    import signal
    import subprocess
    import sys
    import time

    args = [
        "--demos",
        str(d2_demos),
        "--steps",
        "60000",
        "--batch-size",
        "1000",
        "--num-envs",
        "4",
        "--num-workers",
        "2",
        "--torch-threads",
        "1",
        "--eval-every",
        "5000",
        "--eval-episodes",
        "1",
        "--hidden",
        "32,32",
        "--disc-updates",
        "2",
        "--checkpoint-every",
        "1000000",
    ]
    base = [sys.executable, "-m", "uidil.cli", "train", *args]
    subprocess.run([*base, "--out", str(tmp_path / "whole"), "--quiet"], check=True, capture_output=True)
    proc = subprocess.Popen(
        [*base, "--out", str(tmp_path / "cut")],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,
        text=True,
    )
    progress = tmp_path / "cut" / "progress.json"
    deadline = time.time() + 120
    while time.time() < deadline and not progress.exists():
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    output = proc.communicate(timeout=120)[0]
    assert proc.returncode == 130, output
    assert "checkpoint saved" in output and "--resume" in output
    assert not (tmp_path / "cut" / "summary.json").exists()
    subprocess.run(
        [sys.executable, "-m", "uidil.cli", "train", "--out", str(tmp_path / "cut"), "--resume", "--quiet"],
        check=True,
        capture_output=True,
    )
    assert returns(tmp_path / "cut") == returns(tmp_path / "whole")


def test_a_nan_stops_the_run_naming_step_and_quantity_and_keeps_the_checkpoint(d2_demos, tmp_path, monkeypatch):
    """Divergence guard: a NaN in a loss (here the discriminator's, injected at the 3rd iteration)
    stops the run with the step and the quantity; the checkpoint written before it is untouched."""
    import math

    from uidil.algorithms.online import OnlineTrainer
    from uidil.algorithms.run import train_run
    from uidil.config import apply_preset
    from uidil.errors import TrainingDiverged

    real = OnlineTrainer.iterate

    def iterate(self, collector):
        metrics = real(self, collector)
        if self.iteration == 3:
            metrics["disc/loss"] = math.nan
        return metrics

    monkeypatch.setattr(OnlineTrainer, "iterate", iterate)
    cfg = apply_preset(
        TrainConfig(demos=str(d2_demos), out=str(tmp_path / "r"), checkpoint_every=1000),
        "fast",
        explicit={"demos", "out", "checkpoint_every"},
    )
    with pytest.raises(TrainingDiverged, match=r"step 1,500.*disc/loss is nan"):
        train_run(cfg, progress=False)
    import torch

    ckpt = torch.load(tmp_path / "r" / "checkpoints" / "latest.pt", weights_only=False)
    assert ckpt["step"] == 1000
    assert not (tmp_path / "r" / "summary.json").exists()


def test_resume_refuses_steps_below_the_progress(d2_demos, tmp_path):
    """Issue 26: --resume --steps 10 on a run at step 2,000 marked it finished at once."""
    out = tmp_path / "r"
    assert fast(d2_demos, out).exit_code == 0
    (out / "summary.json").unlink()  # as a run stopped after its last checkpoint
    res = uid("train", "--out", out, "--resume", "--steps", "1000", "--quiet")
    assert res.exit_code == 2 and "below" in res.output and "2,000" in res.output
    assert json.loads((out / "config.json").read_text())["steps"] == 2000 and not (out / "summary.json").exists()


def test_resume_checks_the_demonstrations_by_content_not_by_path(d2_demos, tmp_path, monkeypatch):
    """Issue 26: a replaced demonstration file was trained on silently; the same file by another path was
    refused as a changed setting."""
    import shutil

    from uidil.data import load, save

    mine = tmp_path / "data" / "d2.h5"
    mine.parent.mkdir()
    shutil.copy(d2_demos, mine)
    out = tmp_path / "r"
    assert fast(mine, out, "--steps", "1000").exit_code == 0
    assert (out / "inputs.json").exists()
    monkeypatch.chdir(tmp_path)
    res = uid("train", "--out", out, "--resume", "--steps", "2000", "--demos", "data/../data/d2.h5", "--quiet")
    assert res.exit_code == 0, res.output  # the same file by a relative path: accepted
    demos = load(mine)
    save(demos.select(np.arange(demos.n // 2)), mine, overwrite=True)  # another file at the same path
    before = (out / "metrics.jsonl").read_text()
    res = uid("train", "--out", out, "--resume", "--steps", "3000", "--quiet")
    assert res.exit_code == 2 and "has changed" in res.output
    assert (out / "metrics.jsonl").read_text() == before
