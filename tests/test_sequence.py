"""Clones that see time (issue 38, item 1): the recurrent clone (robomimic's BC-RNN, ``bc-rnn``) and action chunking
with temporal ensembling (ACT, ``bc-chunk``): windows and losses by hand, the run-time actors against the whole-episode
computation, a task only a policy that sees the past can do, and the policy through predict, save / load, ensembles,
bc-select, evaluation, video, export and the command line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

import uidil
from uidil.algorithms.bc import bc_loss
from uidil.algorithms.sequence import (
    ChunkActor,
    ChunkGaussianPolicy,
    RecurrentActor,
    RecurrentGaussianPolicy,
    chunk_weights,
    masked_nll,
    played_means,
    positions,
    segment_ends,
    segment_starts,
    temporal_ensemble,
    window_rows,
)
from uidil.cli import app
from uidil.data import save
from uidil.envs.registry import make_env
from uidil.envs.toy import CUE_TASK_ID, cue_demos
from uidil.errors import UidError
from uidil.evaluate import evaluate_policy
from uidil.nets import GaussianPolicy

runner = CliRunner()
#: gradient steps of the learning runs: bc-rnn reaches about 0.95 in 300 (docs/methods/bc-rnn.md, 2026-12-25), 2 s on this machine
STEPS = 300


# ----------------------------------------------------------------------------- by hand


def test_windows_stop_at_each_episode_end_and_at_every_gap():
    # two episodes, rows 0-4 and 5-8; rows 2 and 7 held out: the kept rows are 0 1 | 3 4 | 5 6 | 8
    episode_start = np.zeros(9, bool)
    episode_start[[0, 5]] = True
    kept = np.array([0, 1, 3, 4, 5, 6, 8])
    starts = segment_starts(kept, episode_start)
    np.testing.assert_array_equal(starts, [1, 0, 1, 0, 1, 0, 1])  # a gap, an episode's start, a gap
    np.testing.assert_array_equal(segment_ends(starts), [2, 2, 4, 4, 6, 6, 7])
    np.testing.assert_array_equal(positions(starts), [0, 1, 0, 1, 0, 1, 0])
    rows, mask = window_rows(np.array([0, 1, 6]), segment_ends(starts), 3)
    # a window from row 1 holds row 1 alone: row 2 is another stretch (padded with the stretch's last row, masked)
    np.testing.assert_array_equal(rows, [[0, 1, 1], [1, 1, 1], [6, 6, 6]])
    np.testing.assert_array_equal(mask, [[1, 1, 0], [1, 0, 0], [1, 0, 0]])
    with pytest.raises(UidError, match="first row must begin"):
        segment_ends(np.array([False, True]))


def test_masked_nll_by_hand_and_its_limit_bc_loss():
    mean = torch.zeros(1, 3, 1)
    act = torch.tensor([[[1.0], [2.0], [3.0]]])
    log_std = torch.zeros(1)
    c = 0.5 * math.log(2 * math.pi)  # -log N(a; 0, 1) = a^2 / 2 + c
    mask = torch.tensor([[True, True, False]])  # the third step is padding
    assert float(masked_nll(mean, log_std, act, mask)) == pytest.approx(((0.5 + c) + (2.0 + c)) / 2)
    w = torch.tensor([[2.0, 0.0, 5.0]])  # the padded step's weight counts for nothing
    assert float(masked_nll(mean, log_std, act, mask, w)) == pytest.approx(2 * (0.5 + c) / 2)
    # a window of one step, no padding, no weights: the feed-forward clone's loss
    torch.manual_seed(0)
    net = GaussianPolicy(3, 2, (8,))
    obs, a = torch.randn(5, 3), torch.randn(5, 2)
    with torch.no_grad():
        m, s = net(obs)
        got = masked_nll(m[:, None], s, a[:, None], torch.ones(5, 1, dtype=torch.bool))
        assert float(got) == pytest.approx(float(bc_loss(net, obs, a)), rel=1e-6)


def test_act_temporal_ensembling_weights_by_hand():
    m = math.log(2)  # w_i = exp(-m i) = 2^-i, i = 0 the oldest chunk
    w = chunk_weights(np.array([0, 1, 5]), 3, m)
    # a chunk made at step 0 is the oldest of every step it covers; at step 1 it is second for steps 1, 2 and
    # the oldest for step 3; at step 5, newest of three for step 5, second for 6, oldest for 7
    np.testing.assert_allclose(w, [[1, 1, 1], [0.5, 0.5, 1], [0.25, 0.5, 1]])
    k = 3
    chunks = np.array([[[10.0 * s + j] for j in range(k)] for s in range(4)])  # chunk s's entry j: 10 s + j
    got = temporal_ensemble(chunks, np.array([1, 0, 0, 0], bool), m)[:, 0]
    # step 2: chunks 0, 1, 2 predict 2, 11, 20, oldest first, weights 1, 1/2, 1/4
    assert got[2] == pytest.approx((2 + 11 / 2 + 20 / 4) / 1.75)
    assert got[0] == 0.0 and got[1] == pytest.approx((1 + 10 / 2) / 1.5)
    # step 3: chunk 0 no longer covers it (k = 3); 1, 2, 3 predict 12, 21, 30
    assert got[3] == pytest.approx((12 + 21 / 2 + 30 / 4) / 1.75)
    # m = 0: the plain mean; a large m: the oldest chunk alone (open-loop execution of the first chunk)
    assert temporal_ensemble(chunks, np.array([1, 0, 0, 0], bool), 0.0)[2, 0] == pytest.approx(11.0)
    assert temporal_ensemble(chunks, np.array([1, 0, 0, 0], bool), 50.0)[2, 0] == pytest.approx(2.0)


def _episode(rng: np.random.Generator, t: int, d: int) -> np.ndarray:
    return rng.normal(size=(t, d)).astype(np.float32)


def test_the_chunk_actor_plays_the_whole_episode_ensemble_and_restarts_one_row():
    torch.manual_seed(0)
    net = ChunkGaussianPolicy(3, 2, (16,), chunk=4, decay=0.3)
    with torch.no_grad():
        net.mu[-1].weight.mul_(100)  # outputs of a few units
    rng = np.random.default_rng(0)
    a, b = _episode(rng, 9, 3), _episode(rng, 9, 3)
    actor = ChunkActor(net)
    played = np.stack([actor.mean_action(np.stack([a[t], b[t]])) for t in range(9)])  # [T, 2, A]
    first = np.zeros(9, bool)
    first[0] = True
    for row, obs in ((0, a), (1, b)):
        want = temporal_ensemble(net(torch.from_numpy(obs))[0].detach().numpy(), first, net.decay)
        np.testing.assert_allclose(played[:, row], want, rtol=1e-5, atol=1e-6)
    # row 1 starts a new episode at step 5: it plays as a fresh actor from there, row 0 goes on
    actor.start_episodes()
    fresh = ChunkActor(net)
    for t in range(9):
        if t == 5:
            actor.restart(np.array([False, True]))
        got = actor.mean_action(np.stack([a[t], b[t]]))
        np.testing.assert_allclose(got[0], played[t, 0], rtol=1e-5, atol=1e-6)
        if t >= 5:
            np.testing.assert_allclose(got[1], fresh.mean_action(b[t][None])[0], rtol=1e-5, atol=1e-6)
    assert not np.allclose(played[5, 1], fresh.mean_action(b[5][None])[0])  # the test could fail


def test_the_recurrent_actor_restarts_its_state_every_seq_len_steps_as_robomimic_does():
    torch.manual_seed(0)
    net = RecurrentGaussianPolicy(3, 2, (16, 8), seq_len=4)
    with torch.no_grad():
        net.mu[-1].weight.mul_(100)
    rng = np.random.default_rng(1)
    a, b = _episode(rng, 10, 3), _episode(rng, 10, 3)
    actor = RecurrentActor(net)
    played = np.stack([actor.mean_action(np.stack([a[t], b[t]])) for t in range(10)])
    first = np.zeros(10, bool)
    first[0] = True
    np.testing.assert_allclose(played[:, 0], played_means(net, a, first), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(played[:, 1], played_means(net, b, first), rtol=1e-5, atol=1e-6)

    def alone(obs: np.ndarray) -> np.ndarray:
        return RecurrentActor(net).mean_action(obs[None])[0]

    # step 4 (and 8) start from a zero state: what a fresh actor plays on that observation; step 3 carries it
    np.testing.assert_allclose(played[4, 0], alone(a[4]), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(played[8, 1], alone(b[8]), rtol=1e-5, atol=1e-6)
    assert not np.allclose(played[3, 0], alone(a[3]), atol=1e-3)
    # a row's episode start (step 2) restarts its state and its count of steps: step 2 + 4 restarts it again
    actor.start_episodes()
    for t in range(10):
        if t == 2:
            actor.restart(np.array([True, False]))
        got = actor.mean_action(np.stack([a[t], b[t]]))
        np.testing.assert_allclose(got[1], played[t, 1], rtol=1e-5, atol=1e-6)
        if t in (2, 6):
            np.testing.assert_allclose(got[0], alone(a[t]), rtol=1e-5, atol=1e-6)


# ----------------------------------------------------------------------------- a task that needs the past


@pytest.fixture(scope="module")
def cue_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cue") / "cue.h5"
    save(cue_demos(40, seed=1), path)
    return path


@pytest.fixture(scope="module")
def cue_runs(cue_file: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Fast-preset runs on uidil/CueRecall-v0 of plain BC, bc-rnn, and bc-chunk at ACT's m = 0.01 and at m = 5."""
    root = tmp_path_factory.mktemp("cue-runs")
    runs = {
        "bc": ("bc", {}),
        "rnn": ("bc-rnn", {}),
        "chunk": ("bc-chunk", {}),
        "chunk-old": ("bc-chunk", {"bc_chunk_decay": 5.0}),
        "rnn-ensemble": ("bc-rnn", {"bc_ensemble": 2, "bc_seq_len": 4}),  # restarts within an episode
        "chunk-ensemble": ("bc-chunk", {"bc_ensemble": 2, "bc_chunk": 3}),
    }
    out = {}
    for name, (method, extra) in runs.items():
        cfg = uidil.TrainConfig.from_preset(
            "fast", method=method, task=CUE_TASK_ID, demos=str(cue_file), out=str(root / name), bc_steps=STEPS, **extra
        )
        uidil.train(cfg)
        out[name] = root / name
    return out


def test_only_a_clone_that_sees_the_past_recalls_the_cue(cue_runs, one_thread):
    """The cue is shown at step 0 and must be answered at step 9. Plain BC sees (0, 1) there whatever the cue: about
    0. bc-rnn carries it in its state (window 10 covers the episode). A chunk made at step 0, when the cue was
    visible, commits to it for steps 0-9; ACT's m = 0.01 averages that commitment with the nine later chunks,
    which could not see the cue (about 1/10 of it); m = 5 trusts the oldest chunk and recalls it."""
    returns = {
        name: float(evaluate_policy(uidil.load_policy(run), episodes=20, seed=3).mean())
        for name, run in cue_runs.items()
    }
    assert returns["rnn"] > 0.8 and returns["chunk-old"] > 0.8, returns
    assert abs(returns["bc"]) < 0.4 and returns["chunk"] < 0.5, returns
    assert uidil.load_policy(cue_runs["rnn"]).kind == "rnn" and uidil.load_policy(cue_runs["bc"]).kind == "mlp"
    summary = json.loads((cue_runs["rnn"] / "summary.json").read_text())
    assert summary["settings"]["bc_seq_len"] == 10 and "bc_policy" not in summary["settings"]


def _play_by_hand(policy, seed: int, restart: bool = True) -> tuple[float, list[np.ndarray]]:
    env = make_env(policy.task, policy.env_kwargs)
    obs, _ = env.reset(seed=seed)
    ret, start, done, actions = 0.0, restart, False, []
    while not done:
        act, state = policy.predict(obs, episode_start=start)
        assert state is None and act.shape == (policy.act_dim,)
        actions.append(act)
        obs, r, term, trunc, _ = env.step(act)
        ret, start, done = ret + r, False, term or trunc
    env.close()
    return ret, actions


@pytest.mark.parametrize("name", ["rnn", "chunk-old"])
def test_predict_carries_the_state_and_episode_start_resets_it(cue_runs, name):
    policy = uidil.load_policy(cue_runs[name])
    # one episode by hand through predict(episode_start=...) equals the evaluation's episode of the same seed
    ret, _ = _play_by_hand(policy, seed=7)
    assert ret == pytest.approx(float(evaluate_policy(policy, episodes=1, seed=7)[0]), rel=1e-6)
    env = make_env(policy.task, policy.env_kwargs)
    cue, _ = env.reset(seed=0)
    later = env.step(np.zeros(1))[0]
    policy.start_episodes()
    policy.predict(cue)
    carried = policy.predict(later)[0]  # step 1: the state remembers the cue
    restarted = policy.predict(later, episode_start=True)[0]  # a new episode whose first observation this is
    assert not np.allclose(carried, restarted, atol=1e-3)
    policy.start_episodes()
    np.testing.assert_allclose(policy.predict(later)[0], restarted, rtol=1e-6)
    # a batch: each row its own state; row 1 restarts at step 1 while row 0 goes on
    policy.start_episodes()
    policy.predict(np.stack([cue, cue]), episode_start=True)
    both = policy.predict(np.stack([later, later]), episode_start=[False, True])[0]
    assert both.shape == (2, 1)
    np.testing.assert_allclose(both[0], carried, rtol=1e-6)
    np.testing.assert_allclose(both[1], restarted, rtol=1e-6)
    with pytest.raises(UidError, match="episode_start must be"):
        policy.predict(np.stack([cue, cue]), episode_start=[True, False, True])
    sampled = policy.predict(np.stack([cue, cue]), episode_start=True, deterministic=False)[0]
    assert sampled.shape == (2, 1) and np.all(np.abs(sampled) <= 1.0)


@pytest.mark.parametrize("name", ["rnn", "chunk"])
def test_a_saved_sequence_policy_reloads_with_its_state_handling(cue_runs, tmp_path, name):
    from uidil.fileio import load_torch_data

    policy = uidil.load_policy(cue_runs[name])
    path = policy.save(tmp_path / "p.pt")
    blob = load_torch_data(path)  # tensors, numbers and strings only: the safe loader reads it
    assert blob["policy"] == name and ("seq_len" in blob) == (name == "rnn") and ("decay" in blob) == (name == "chunk")
    again = uidil.load_policy(path)
    assert again.kind == name and repr(again) == repr(policy)
    for seed in (1, 2):
        np.testing.assert_array_equal(_play_by_hand(again, seed)[1], _play_by_hand(policy, seed)[1])
    blob["policy"] = "transformer"
    torch.save(blob, tmp_path / "bad.pt")
    with pytest.raises(UidError, match="unknown policy architecture 'transformer'"):
        uidil.load_policy(tmp_path / "bad.pt")


def test_an_ensemble_of_recurrent_clones_averages_members_that_keep_their_own_state(cue_file, tmp_path, one_thread):
    cfg = uidil.TrainConfig.from_preset(
        "fast",
        method="bc-rnn",
        task=CUE_TASK_ID,
        demos=str(cue_file),
        out=str(tmp_path / "e"),
        bc_ensemble=2,
        bc_steps=60,
    )
    uidil.train(cfg)
    policy = uidil.load_policy(tmp_path / "e")
    assert len(policy.networks) == 2 and policy.kind == "rnn"
    members = [RecurrentActor(net) for net in policy.networks]
    demos = cue_demos(2, seed=9)
    policy.start_episodes()
    for t in range(20):  # two episodes of 10 steps, the second started by episode_start
        obs = demos.observations[t]
        got = policy.predict(obs, episode_start=t % 10 == 0)[0]
        if t % 10 == 0:
            for m in members:
                m.start_episodes()
        want = np.mean([m.mean_action(obs[None])[0] for m in members], axis=0)
        np.testing.assert_allclose(got, np.clip(want, -1, 1), rtol=1e-5, atol=1e-6)
    assert not np.allclose(members[0].mean_action(obs[None]), members[1].mean_action(obs[None]))


@pytest.mark.parametrize("kind", ["rnn", "chunk"])
def test_bc_select_chooses_among_sequence_clones_under_the_fast_preset(tmp_path, kind, one_thread):
    """bc-select's candidates are clones of --bc-policy: its scorer's own clones, its selection rollouts and its
    choice run with them; the chosen policy is one."""
    from uidil.data import Demonstrations

    demos = Demonstrations.concatenate(
        [cue_demos(12, 0.0, seed=1, name="good"), cue_demos(12, 0.8, seed=2, name="noisy")]
    )
    save(demos, tmp_path / "mixed.h5")
    cfg = uidil.TrainConfig.from_preset(
        "fast",
        method="bc-select",
        task=CUE_TASK_ID,
        demos=str(tmp_path / "mixed.h5"),
        out=str(tmp_path / "s"),
        bc_policy=kind,
        select_clones=1,
        bc_steps=100,
    )
    summary = uidil.train(cfg)
    assert summary["final_return"] is not None and summary["settings"]["bc_policy"] == kind
    policy = uidil.load_policy(tmp_path / "s")
    assert policy.kind == kind
    rows = (tmp_path / "s" / "metrics.jsonl").read_text().splitlines()
    last = json.loads(rows[-1])
    assert {"select/bc/0/criterion", "select/bc-filter/0/criterion", "select/chosen"} <= set(last)


# ----------------------------------------------------------------------------- the rest of the library


def _final_evaluation_again(run: Path) -> tuple[float, float]:
    """(the run's reported return, the saved policy's evaluation on the same episodes): the training loop's
    evaluation (its own actors) and ``Policy`` must play the same actions."""
    cfg = json.loads((run / "config.json").read_text())
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    evals = [r for r in rows if "eval/return_mean" in r]
    assert evals[-1]["eval/final"] == 1.0
    seed = cfg["seed"] + 10_000 + (len(evals) - 1) * cfg["eval_episodes"]  # uidil.algorithms.offline's schedule
    again = evaluate_policy(uidil.load_policy(run), episodes=evals[-1]["eval/episodes"], seed=seed)
    return json.loads((run / "summary.json").read_text())["final_return"], float(again.mean())


@pytest.mark.parametrize("name", ["rnn", "chunk"])
def test_the_saved_policy_plays_what_training_evaluated(cue_runs, name):
    reported, again = _final_evaluation_again(cue_runs[name])
    assert again == pytest.approx(reported, rel=1e-6)


def test_a_recurrent_clone_with_an_observation_history(cue_file, tmp_path, one_thread):
    """--bc-history K with --bc-policy rnn: the LSTM reads the stacked rows; the training's evaluation (a history
    actor around the recurrent one, both restarted with every round of episodes) and the saved policy agree."""
    cfg = uidil.TrainConfig.from_preset(
        "fast",
        method="bc",
        task=CUE_TASK_ID,
        demos=str(cue_file),
        out=str(tmp_path / "h"),
        bc_policy="rnn",
        bc_history=1,
        bc_steps=60,
    )
    uidil.train(cfg)
    policy = uidil.load_policy(tmp_path / "h")
    assert policy.history == 1 and policy.kind == "rnn" and policy.networks[0].obs_dim == 4
    reported, again = _final_evaluation_again(tmp_path / "h")
    assert again == pytest.approx(reported, rel=1e-6)


def test_the_video_plays_the_episode_the_evaluation_plays(cue_runs, monkeypatch):
    """``uid video``'s episode loop (its frames replaced: the toy task draws none) restarts the policy's state."""
    import uidil.video as video

    monkeypatch.setattr(video, "_frame", lambda *args: np.zeros((2, 2, 3), np.uint8))
    policy = uidil.load_policy(cue_runs["rnn"])
    env = make_env(policy.task, policy.env_kwargs)
    frames = []
    for seed in (4, 5):  # the second episode needs the state of the first forgotten
        ret, steps = video._play(env, policy, seed, policy.task, 2, 2, frames.append)
        assert ret == pytest.approx(float(evaluate_policy(policy, episodes=1, seed=seed)[0]), rel=1e-6)
    assert steps == 10 and len(frames) == 22


def test_uid_export_writes_a_sequence_policy(cue_runs, tmp_path):
    from uidil.export import read_metadata

    for name in ("rnn", "chunk"):
        out = tmp_path / f"{name}.pt"
        res = runner.invoke(app, ["export", str(cue_runs[name]), "--format", "torchscript", "--out", str(out)])
        assert res.exit_code == 0 and out.is_file(), res.output
        assert read_metadata(out)["policy"] == name and int(read_metadata(out)["state_size"]) > 1


@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
@pytest.mark.parametrize("name", ["rnn", "rnn-ensemble", "chunk", "chunk-old", "chunk-ensemble"])
def test_an_exported_sequence_policy_steps_through_episodes_as_predict_does(cue_runs, tmp_path, fmt, name):
    """Three rows, 23 steps, next_state fed back, observations from the demonstrations and scaled by 30 (the
    clipping acts); row 1 restarts its episode at step 9 and row 2 at steps 6 and 17 (their state zeroed). A
    recurrent model restarts the LSTM state itself every seq_len steps of an episode (4 for the ensemble); a chunking
    one plays ACT's temporal ensemble of the pending predictions (m = 0.01 and 5, chunks of 10 and 3): the actions
    are predict's throughout."""
    from uidil.export import read_metadata

    if fmt == "onnx":
        pytest.importorskip("onnx", reason="ONNX export needs onnx: pip install 'uidil[export]'")
        ort = pytest.importorskip("onnxruntime", reason="the onnx tests need onnxruntime")
    policy = uidil.load_policy(cue_runs[name])
    path = uidil.export_policy(policy, tmp_path / f"policy.{fmt}", format=fmt)
    meta = read_metadata(path)
    size = int(meta["state_size"])
    net = policy.networks[0]
    per_member = 2 * sum(net.hidden) if policy.kind == "rnn" else net.chunk * net.act_dim + net.chunk
    assert meta["policy"] == policy.kind and size == 1 + len(policy.networks) * per_member
    if fmt == "onnx":
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])

        def run(obs, state):
            return session.run(None, {"obs": obs, "state": state})

    else:
        module = torch.jit.load(str(path))

        def run(obs, state):
            with torch.no_grad():
                a, s = module(torch.from_numpy(obs), torch.from_numpy(state))
            return a.numpy(), s.numpy()

    obs_all = cue_demos(3, seed=5).observations.astype(np.float32)
    state = np.zeros((3, size), np.float32)
    policy.start_episodes()
    for t in range(23):
        obs = np.stack([obs_all[t % len(obs_all)], obs_all[(3 * t) % len(obs_all)], 30 * obs_all[(t + 7) % 30]])
        starts = np.array([t == 0, t in (0, 9), t in (0, 6, 17)])
        state[starts] = 0.0  # an episode's start: a zero state
        action, state = run(obs, state)
        want = policy.predict(obs, episode_start=starts)[0]
        np.testing.assert_allclose(action, want, atol=1e-5, rtol=0, err_msg=f"step {t}")
        state = np.array(state)  # writable for the next step's restart
    if policy.kind == "rnn":  # steps since the last restart
        assert state[0, 0] == 23 % net.seq_len and state[2, 0] == (23 - 17) % net.seq_len
    else:  # the episode's step, held at k - 1
        assert state[0, 0] == min(23, net.chunk - 1) and state[2, 0] == min(23 - 17, net.chunk - 1)


def test_uid_train_bc_rnn_fast_then_eval(cue_file, tmp_path):
    out = tmp_path / "cli"
    args = ["train", "--method", "bc-rnn", "--task", CUE_TASK_ID, "--demos", str(cue_file), "--preset", "fast"]
    res = runner.invoke(app, [*args, "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    assert json.loads((out / "config.json").read_text())["bc_seq_len"] == 10
    res = runner.invoke(app, ["eval", str(out), "--episodes", "4"])
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize(
    "args, words",
    [
        (["--method", "gail", "--bc-policy", "rnn"], ["--bc-policy", "does not read it", "bc-select"]),
        (["--method", "bc-rnn", "--bc-chunk", "5"], ["--bc-chunk", "does not read it", "bc-chunk"]),
        (["--method", "bc", "--bc-policy", "lstm"], ["unknown --bc-policy value 'lstm'", "chunk, mlp, rnn"]),
        (["--method", "bc-chunk", "--bc-chunk", "0"], ["--bc-chunk must be in [1, 1,000]"]),
        (["--method", "bc-rnn", "--bc-seq-len", "11"], ["--bc-seq-len 11 is longer than every episode", "10 steps"]),
        (["--method", "bc", "--bc-policy", "chunk", "--bc-chunk", "12"], ["--bc-chunk 12 is longer than every"]),
    ],
)
def test_bad_sequence_settings_are_refused_in_one_line_leaving_nothing(cue_file, tmp_path, args, words):
    out = tmp_path / "r"
    res = runner.invoke(
        app, ["train", "--task", CUE_TASK_ID, "--demos", str(cue_file), "--preset", "fast", "--out", str(out), *args]
    )
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert text.startswith("error: ") and "Traceback" not in text, res.output
    for w in words:
        assert w in text, res.output
    assert not out.exists()


def test_a_too_long_window_leaves_an_existing_run_as_it_was(cue_file, tmp_path):
    """Refused before the folder is touched: `--overwrite` onto a finished run with a window longer than every
    episode keeps that run's files."""
    out = tmp_path / "r"
    base = ["train", "--task", CUE_TASK_ID, "--demos", str(cue_file), "--preset", "fast", "--out", str(out)]
    assert runner.invoke(app, [*base, "--method", "bc"]).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    res = runner.invoke(app, [*base, "--method", "bc-rnn", "--bc-seq-len", "11", "--overwrite"])
    assert res.exit_code == 2 and "longer than every episode" in res.output, res.output
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
