"""Collecting D1/D2 demonstrations from an expert folder, exact mixtures, and ``uid demos collect/mix``.

The expert is hand-made for the toy task (``uidil/PointGoal-v0``, obs = position in the plane):
a GaussianPolicy with one tanh layer whose mean action is ``-gain * tanh(x)``; gain 10 is close
to the scripted expert (about -10 return), gain 0 stands still (about -38).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from uidil.cli_demos import app
from uidil.data import load
from uidil.data.mixing import ratio_mix, share_mix
from uidil.envs.toy import TASK_ID
from uidil.envs.vector import SerialVecEnv, run_episodes
from uidil.errors import UidError
from uidil.experts import choose_checkpoints, collect_d1, collect_d2, collect_episodes, load_expert, write_expert_folder
from uidil.nets import GaussianPolicy, NumpyActor

runner = CliRunner()
SIGMA = 0.3  # the hand-made policy's own std


def toy_policy(gain: float, std: float = SIGMA) -> GaussianPolicy:
    """mean action = -gain * tanh(obs), per dimension."""
    p = GaussianPolicy(2, 2, hidden=(4,), log_std_init=math.log(std), obs_norm=False)
    with torch.no_grad():
        first, last = p.mu[0], p.mu[2]
        for lin in (first, last):
            lin.weight.zero_()
            lin.bias.zero_()
        first.weight[0, 0] = first.weight[1, 1] = 1.0
        last.weight[0, 0] = last.weight[1, 1] = -gain
    return p


def mean_return(policy: GaussianPolicy) -> float:
    venv = SerialVecEnv(TASK_ID, 10)
    returns, _ = run_episodes(venv, NumpyActor(policy), seed=123)
    venv.close()
    return float(returns.mean())


GAINS = (0.0, 0.3, 1.0, 2.0, 10.0)


@pytest.fixture(scope="module")
def expert_dir(tmp_path_factory):
    """Checkpoints of growing gain at steps 1000..5000 with their real mean-action returns."""
    path = tmp_path_factory.mktemp("expert")
    write_expert_folder(
        path, TASK_ID, [(toy_policy(g), 1000 * (k + 1), mean_return(toy_policy(g))) for k, g in enumerate(GAINS)]
    )
    return path


@pytest.fixture(scope="module")
def d2_paper(expert_dir):
    return collect_d2(expert_dir, transitions_per_demonstrator=1000, seed=0)


# ----------------------------------------------------------------------------- expert folders


def test_expert_folder_round_trip(expert_dir):
    ex = load_expert(expert_dir)
    assert ex.task == TASK_ID and ex.hidden == (4,) and not ex.obs_norm
    assert [c.step for c in ex.checkpoints] == [1000, 2000, 3000, 4000, 5000]
    assert ex.final.step == 5000 and ex.final.name == "checkpoints/step_5000.pt"
    returns = [c.eval_return for c in ex.checkpoints]
    assert returns == sorted(returns) and returns[-1] > -10 and returns[0] < -30
    assert ex.find(2000) == ex.find("step_2000") == ex.find("step_2000.pt") == ex.find("checkpoints/step_2000.pt")
    obs = np.array([[0.5, -0.2]], np.float32)
    np.testing.assert_allclose(ex.actor(2000).mean_action(obs), -0.3 * np.tanh(obs), rtol=1e-5)
    np.testing.assert_allclose(ex.policy().log_std.detach().numpy(), math.log(SIGMA), rtol=1e-6)
    with pytest.raises(UidError, match="Did you mean 'checkpoints/step_2000.pt'"):
        ex.find("checkpoints/step_2001.pt")
    with pytest.raises(UidError, match="already holds an expert"):
        write_expert_folder(expert_dir, TASK_ID, [(toy_policy(1.0), 1, 0.0)])


def test_expert_folder_errors(tmp_path):
    with pytest.raises(UidError, match="does not exist"):
        load_expert(tmp_path / "nope")
    with pytest.raises(UidError, match="no expert.json"):
        load_expert(tmp_path)
    ex = tmp_path / "ex"
    write_expert_folder(ex, TASK_ID, [(toy_policy(1.0), 10, -20.0), (toy_policy(2.0), 20, -15.0)])
    (ex / "checkpoints" / "step_20.pt").write_bytes(b"not a torch file")
    with pytest.raises(UidError, match="corrupt or not a torch file"):
        load_expert(ex).policy()
    (ex / "checkpoints" / "step_10.pt").unlink()
    with pytest.raises(UidError, match="do not exist: checkpoints/step_10.pt"):
        load_expert(ex)
    (ex / "expert.json").write_text("{not json")
    with pytest.raises(UidError, match="not valid JSON"):
        load_expert(ex)
    bad = tmp_path / "bad"
    write_expert_folder(bad, TASK_ID, [(toy_policy(1.0), 10, -20.0)])
    cfg = json.loads((bad / "config.json").read_text())
    (bad / "config.json").write_text(json.dumps({**cfg, "hidden": [8, 8]}))
    with pytest.raises(UidError, match="does not fit the policy"):
        load_expert(bad).policy()
    with pytest.raises(UidError, match="does not fit task"):
        write_expert_folder(tmp_path / "bad2", TASK_ID, [(toy_policy(1.0), 1, 0.0)], config={"hidden": [8]})


# ----------------------------------------------------------------------------- collection


def test_collect_episodes_whole_episodes_unclipped():
    # 5x the scripted expert: actions far outside [-1, 1], stored as produced
    demos = collect_episodes(lambda obs, rng: -50.0 * obs, TASK_ID, transitions=120, seed=3, source_name="fast")
    assert demos.n == 150 and len(demos.episode_bounds()) == 3  # the episode crossing 120 is finished
    assert list(np.flatnonzero(demos.truncated)) == [49, 99, 149] and not demos.terminated.any()
    assert demos.next_known.all() and demos.source_names == ("fast",)
    assert np.abs(demos.actions).max() > 5.0
    np.testing.assert_allclose(demos.actions, -50.0 * demos.observations, rtol=1e-5)
    inside = ~demos.dones
    np.testing.assert_array_equal(demos.next_observations[inside], demos.observations[1:][inside[:-1]])
    # the simulator received clipped actions: each step moves by 0.1 * clip(a)
    np.testing.assert_allclose(
        demos.next_observations - demos.observations, 0.1 * np.clip(demos.actions, -1, 1), atol=1e-5
    )
    np.testing.assert_allclose(demos.rewards, -np.linalg.norm(demos.next_observations, axis=1), rtol=1e-5)
    q = demos.metadata["quality"]["fast"]
    assert q["episodes"] == 3 and q["transitions"] == 150
    np.testing.assert_allclose(q["mean_return"], demos.episode_returns().mean(), rtol=1e-6)
    with pytest.raises(UidError, match="shape"):
        collect_episodes(lambda obs, rng: np.zeros(3), TASK_ID, transitions=5)


def test_collection_is_deterministic(expert_dir, d2_paper):
    again = collect_d2(expert_dir, transitions_per_demonstrator=1000, seed=0)
    for name in ("observations", "actions", "next_observations", "rewards", "source", "truncated"):
        np.testing.assert_array_equal(getattr(again, name), getattr(d2_paper, name))
    other = collect_d2(expert_dir, transitions_per_demonstrator=1000, seed=1)
    assert not np.allclose(other.observations[: d2_paper.n], d2_paper.observations[: other.n])
    assert not np.allclose(other.actions[: d2_paper.n], d2_paper.actions[: other.n])


def _deviation(demos, expert_dir, source: str) -> np.ndarray:
    """a - mean action of the expert, for the rows of one source."""
    rows = demos.source == demos.source_names.index(source)
    return demos.actions[rows] - load_expert(expert_dir).actor().mean_action(demos.observations[rows])


@pytest.mark.parametrize("noise_model", ["paper", "authors"])
def test_d2_action_noise_matches_xi(expert_dir, d2_paper, noise_model):
    demos = d2_paper if noise_model == "paper" else collect_d2(expert_dir, noise_model="authors", seed=0)
    assert demos.source_names == ("optimal", "xi0.25", "xi0.40", "xi0.60")
    np.testing.assert_allclose(_deviation(demos, expert_dir, "optimal"), 0.0, atol=1e-6)  # mean action
    for xi in (0.25, 0.4, 0.6):
        dev = _deviation(demos, expert_dir, f"xi{xi:.2f}")
        expected = xi if noise_model == "paper" else math.sqrt(SIGMA**2 + xi**2)
        # 2000 draws: the std is within about 1.6% (one sigma) of the truth
        np.testing.assert_allclose(dev.std(axis=0), expected, rtol=0.06)
        np.testing.assert_allclose(dev.mean(axis=0), 0.0, atol=4 * expected / math.sqrt(len(dev)))
    q = demos.metadata["quality"]["xi0.40"]
    assert q["noise"] == 0.4 and q["kind"] == "d2" and q["checkpoint_step"] == 5000
    assert demos.metadata["collection"]["noise_model"] == noise_model


def test_d2_returns_fall_with_xi_and_report(d2_paper):
    q = d2_paper.metadata["quality"]
    means = [q[s]["mean_return"] for s in ("optimal", "xi0.25", "xi0.40", "xi0.60")]
    assert means == sorted(means, reverse=True), means
    for s, row in zip(d2_paper.source_names, d2_paper.source_table()):
        assert q[s]["transitions"] == row["transitions"] == 1000  # 20 whole episodes of 50
        assert q[s]["episodes"] == row["episodes"] == 20
        np.testing.assert_allclose(q[s]["mean_return"], row["mean_return"], rtol=1e-6)
        assert q[s]["std_return"] > 0
    # the same start states for every demonstrator
    starts = [d2_paper.observations[d2_paper.source == i][0] for i in range(4)]
    assert all(np.array_equal(starts[0], s) for s in starts)


def test_choose_checkpoints_by_fraction(tmp_path):
    returns = [100.0, 400.0, 1000.0, 2000.0, 3000.0, 5000.0]
    ex = write_expert_folder(
        tmp_path / "pos", TASK_ID, [(toy_policy(1.0), 10 * (k + 1), r) for k, r in enumerate(returns)]
    )
    # targets 500, 1750, 3000 (fractions of the final 5000)
    picked = choose_checkpoints(ex, (0.6, 0.1, 0.35))
    assert [(c.eval_return, f, t) for c, f, t in picked] == [
        (400.0, 0.1, 500.0),
        (2000.0, 0.35, 1750.0),
        (3000.0, 0.6, 3000.0),
    ]
    # one checkpoint is not picked twice: both targets are nearest to 100, the second gets 400
    assert [c.eval_return for c, _, _ in choose_checkpoints(ex, (0.0, 0.01))] == [100.0, 400.0]
    neg = write_expert_folder(
        tmp_path / "neg",
        TASK_ID,
        [(toy_policy(1.0), k + 1, r) for k, r in enumerate([-40.0, -30.0, -25.0, -20.0, -15.0, -10.0])],
    )
    with pytest.raises(UidError, match="baseline 'lowest'"):
        choose_checkpoints(neg)
    # from the lowest (-40): targets -37, -29.5, -22
    assert [c.eval_return for c, _, _ in choose_checkpoints(neg, baseline="lowest")] == [-40.0, -30.0, -20.0]
    with pytest.raises(UidError, match="are needed"):
        choose_checkpoints(neg, fractions=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    with pytest.raises(UidError, match=r"in \[0, 1\]"):
        choose_checkpoints(neg, fractions=[1.5])


def test_collect_d1(expert_dir):
    ex = load_expert(expert_dir)
    demos = collect_d1(ex, baseline="lowest", transitions_per_demonstrator=100, seed=0)
    rets = {c.step: c.eval_return for c in ex.checkpoints}
    picked = {q["checkpoint_step"] for q in demos.metadata["quality"].values()} - {5000}
    assert picked == {c.step for c, _, _ in choose_checkpoints(ex, baseline="lowest")} and len(picked) == 3
    assert demos.source_names[0] == "optimal"
    steps = [demos.metadata["quality"][s]["checkpoint_step"] for s in demos.source_names[1:]]
    assert [rets[s] for s in steps] == sorted((rets[s] for s in steps), reverse=True)  # best first
    for s in demos.source_names:
        q = demos.metadata["quality"][s]
        rows = demos.source == demos.source_names.index(s)
        mean = ex.actor(q["checkpoint_step"]).mean_action(demos.observations[rows])
        np.testing.assert_allclose(demos.actions[rows], mean, atol=1e-6)  # mean actions by default
        assert s == "optimal" or (s == f"step{q['checkpoint_step']}" and "target_return" in q)
    explicit = collect_d1(ex, checkpoints=[1000, "step_3000"], transitions_per_demonstrator=50, action="sample")
    assert explicit.source_names == ("optimal", "step3000", "step1000")
    assert not np.allclose(_deviation(explicit, expert_dir, "optimal"), 0.0)
    with pytest.raises(UidError, match="already collected as 'optimal'"):
        collect_d1(ex, checkpoints=[5000])


# ----------------------------------------------------------------------------- exact mixtures


@pytest.mark.parametrize("ratio", [1, 2, 3, 4, 5])
def test_ratio_mix_is_exact(d2_paper, ratio):
    mixed = ratio_mix(d2_paper, "optimal", ratio, per_optimal=150, seed=ratio)
    counts = dict(zip(mixed.source_names, np.bincount(mixed.source)))
    assert counts["optimal"] == 150 and sum(counts.values()) - 150 == 150 * ratio
    others = [counts[s] for s in ("xi0.25", "xi0.40", "xi0.60")]
    assert max(others) - min(others) <= 1  # split equally, to one transition
    assert mixed.dones[-1] and not (mixed.terminated & mixed.truncated).any()
    # every row is a row of the input, with its recorded next observation
    key = lambda d: {
        tuple(np.round(np.r_[o, a, n], 5))
        for o, a, n in zip(d.observations, d.actions, d.next_observations)  # noqa: E731
    }
    assert key(mixed) <= key(d2_paper)
    by_total = ratio_mix(d2_paper, "optimal", ratio, total=100 * (1 + ratio))
    assert np.bincount(by_total.source)[0] == 100 and by_total.n == 100 * (1 + ratio)
    largest = ratio_mix(d2_paper, "optimal", ratio)
    n_opt = int((largest.source == 0).sum())
    assert largest.n - n_opt == ratio * n_opt and n_opt == min(1000, 3000 // ratio)


def test_ratio_mix_cuts_and_errors(d2_paper):
    mixed = ratio_mix(d2_paper, "optimal", 1.5, per_optimal=70, seed=None)  # file order: cut after row 69
    assert np.bincount(mixed.source).tolist() == [70, 35, 35, 35]
    assert mixed.truncated[69] and mixed.truncated[49] and mixed.truncated.sum() == 2 + 3
    assert mixed.metadata["mixing"]["counts"] == {"optimal": 70, "xi0.25": 35, "xi0.40": 35, "xi0.60": 35}
    two = ratio_mix(d2_paper, "optimal", 2, per_optimal=10, non_optimal=["xi0.60"])
    assert two.source_names == ("optimal", "xi0.60") and np.bincount(two.source).tolist() == [10, 20]
    with pytest.raises(UidError, match="Did you mean 'optimal'"):
        ratio_mix(d2_paper, "optimall", 3)
    with pytest.raises(UidError, match="positive"):
        ratio_mix(d2_paper, "optimal", 0)
    with pytest.raises(UidError, match="multiple of 4"):
        ratio_mix(d2_paper, "optimal", 3, total=1001)
    with pytest.raises(UidError, match="multiple of 2"):
        ratio_mix(d2_paper, "optimal", 1.5, per_optimal=7)
    with pytest.raises(UidError, match="has 1000 transitions"):
        ratio_mix(d2_paper, "optimal", 1, per_optimal=1001)
    with pytest.raises(UidError, match="3000 transitions, 5000 are needed"):
        ratio_mix(d2_paper, "optimal", 5, per_optimal=1000)


def test_share_mix_is_exact(d2_paper):
    shares = {"optimal": 0.5, "xi0.25": 0.25, "xi0.60": 0.25}
    mixed = share_mix(d2_paper, shares, total=400, seed=1)
    assert mixed.source_names == ("optimal", "xi0.25", "xi0.60")
    assert np.bincount(mixed.source).tolist() == [200, 100, 100]
    odd = share_mix(d2_paper, {"optimal": 1 / 3, "xi0.25": 1 / 3, "xi0.40": 1 / 3}, total=100)
    assert sorted(np.bincount(odd.source).tolist()) == [33, 33, 34] and odd.n == 100
    assert share_mix(d2_paper, shares).n == 2000  # the most the sources allow: 1000 optimal = 50%
    with pytest.raises(UidError, match="sum to 1"):
        share_mix(d2_paper, {"optimal": 0.5, "xi0.25": 0.4}, total=10)
    with pytest.raises(UidError, match="Did you mean 'xi0.25'"):
        share_mix(d2_paper, {"optimal": 0.5, "xi0.2": 0.5}, total=10)
    with pytest.raises(UidError, match="'optimal' needs 1500, has 1000"):
        share_mix(d2_paper, {"optimal": 0.5, "xi0.25": 0.5}, total=3000)


# ----------------------------------------------------------------------------- command line


def test_cli_collect_info_mix(tmp_path, expert_dir):
    d2 = tmp_path / "d2.h5"
    res = runner.invoke(
        app,
        [
            "collect",
            str(expert_dir),
            "--kind",
            "d2",
            "--out",
            str(d2),
            "--transitions",
            "200",
            "--noise",
            "0.25",
            "--noise",
            "0.6",
            "--noise-model",
            "authors",
            "--seed",
            "4",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "600 transitions" in res.stdout.splitlines()[0]
    # off a terminal, each source's progress as plain lines on stderr (a bar on a terminal)
    assert "D2 xi0.25: start at transition 0/200" in res.stderr, res.stderr
    assert "D2 xi0.60: done, transition 200/200" in res.stderr, res.stderr
    assert load(d2).source_names == ("optimal", "xi0.25", "xi0.60")
    res = runner.invoke(app, ["info", str(d2)])
    assert res.exit_code == 0, res.output
    assert "demonstrators as collected (D2, noise model authors)" in res.stdout
    assert "sample + N(0, 0.6^2)" in res.stdout and "total" in res.stdout

    d1 = tmp_path / "d1.h5"
    res = runner.invoke(
        app,
        [
            "collect",
            str(expert_dir),
            "--kind",
            "d1",
            "--out",
            str(d1),
            "--transitions",
            "50",
            "--checkpoint",
            "1000",
            "--checkpoint",
            "checkpoints/step_3000.pt",
            "--quiet",
        ],
    )
    assert res.exit_code == 0, res.output
    assert load(d1).source_names == ("optimal", "step3000", "step1000") and "ckpt step" in res.stdout

    mixed = tmp_path / "mixed.h5"
    res = runner.invoke(
        app, ["mix", str(d2), "--optimal", "optimal", "--ratio", "2", "--per-optimal", "100", "--out", str(mixed)]
    )
    assert res.exit_code == 0, res.output
    assert "optimal 100, xi0.25 100, xi0.60 100" in res.stdout.splitlines()[0]
    m = load(mixed)
    assert np.bincount(m.source).tolist() == [100, 100, 100] and "quality" in m.metadata
    res = runner.invoke(
        app,
        [
            "mix",
            str(d2),
            "--share",
            "optimal=1/4",
            "--share",
            "xi0.60=0.75",
            "--total",
            "200",
            "--out",
            str(mixed),
            "--overwrite",
        ],
    )
    assert res.exit_code == 0, res.output
    assert np.bincount(load(mixed).source).tolist() == [50, 150]


@pytest.mark.parametrize(
    "args, message",
    [
        (["mix", "{d2}", "--optimal", "optimall", "--ratio", "3"], "Did you mean 'optimal'"),
        (["mix", "{d2}", "--optimal", "optimal", "--ratio", "0"], "must be positive"),
        (["mix", "{d2}", "--optimal", "optimal", "--ratio", "-1"], "must be positive"),
        (["mix", "{d2}", "--share", "optimal=0.5", "--share", "xi0.25=0.2"], "sum to 1"),
        (["mix", "{d2}", "--share", "optimal"], "SOURCE=FRACTION"),
        (["mix", "{d2}", "--ratio", "3"], "needs --optimal"),
        (["mix", "{d2}", "{d2}", "--optimal", "optimal", "--ratio", "3"], "is in both"),
        (["mix", "{d2}"], "either --ratio"),
        (["collect", "{expert}", "--kind", "d3"], "Did you mean"),
        (["collect", "{expert}", "--kind", "d2", "--noise-model", "author"], "Did you mean 'authors'"),
        (["collect", "{expert}", "--kind", "d1", "--noise", "0.3"], "for --kind d2"),
        (["collect", "{expert}", "--kind", "d2", "--noise", "-0.3"], "non-negative"),
        (["collect", "{expert}", "--kind", "d1"], "baseline 'lowest'"),  # negative returns on the toy task
        (["collect", "{missing}", "--kind", "d2"], "does not exist"),
    ],
)
def test_cli_errors_write_nothing(tmp_path, expert_dir, args, message):
    d2 = tmp_path / "d2.h5"
    if "{d2}" in args:
        collect_args = ["collect", str(expert_dir), "--kind", "d2", "--out", str(d2), "--transitions", "50", "--quiet"]
        assert runner.invoke(app, collect_args).exit_code == 0
    out = tmp_path / "out.h5"
    subs = {"{d2}": str(d2), "{expert}": str(expert_dir), "{missing}": str(tmp_path / "missing")}
    res = runner.invoke(app, [subs.get(a, a) for a in args] + ["--out", str(out)])
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith("error: ") and message in res.stderr, res.stderr
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".out.h5")]


def test_cli_collect_refuses_existing_out(tmp_path, expert_dir):
    out = tmp_path / "d2.h5"
    out.write_text("keep me")
    res = runner.invoke(app, ["collect", str(expert_dir), "--kind", "d2", "--out", str(out)])
    assert res.exit_code == 2 and "already exists" in res.stderr and out.read_text() == "keep me"


def test_without_labels_drops_the_quality_report():
    from uidil.data import Demonstrations
    from uidil.envs.toy import scripted_demos

    d = Demonstrations.concatenate([scripted_demos(1, 0.0, name="a"), scripted_demos(1, 1.0, name="b")])
    d = Demonstrations(
        **{
            **d.__dict__,
            "metadata": {**d.metadata, "quality": {"a": {"mean_return": 1.0}}, "collection": {"noise": [0.0, 1.0]}},
        }
    )
    stripped = d.without_labels()
    assert not set(stripped.metadata) & {"sources", "quality", "collection", "mixing"}
