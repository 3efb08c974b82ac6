"""Issue 39 item 3: one trainer protocol. Online and offline learners sit behind one interface
(:class:`uidil.algorithms.protocol.Learner`), found by name (:data:`uidil.algorithms.trainers.TRAINERS`), and
write their runs through one recorder (:class:`uidil.algorithms.protocol.RunRecorder`); the generator learners are
a registry too, each declaring the run settings it takes; bc-select's candidates are the rows of the cloning
methods it chooses among."""

import json

import numpy as np
import pytest
import torch

from test_methods import toy_run  # the toy task's fast-preset config
from uidil.algorithms.method_types import FAMILIES, FAMILY_TRAINERS
from uidil.algorithms.methods import METHODS
from uidil.algorithms.offline import OfflineLearner
from uidil.algorithms.online import OnlineLearner
from uidil.algorithms.protocol import EVAL_SEED, Learner, RunRecorder, evaluation_seed
from uidil.algorithms.trainers import TRAINERS, learner_of
from uidil.config import LEARNER_NAMES, TrainConfig
from uidil.rl import GENERATORS, PPO, TRPO
from uidil.runs import RunDir


def test_every_method_is_trained_by_a_registered_learner():
    assert set(FAMILY_TRAINERS) == set(FAMILIES) and set(FAMILY_TRAINERS.values()) == set(TRAINERS)
    for m in METHODS.values():
        kind = learner_of(m)
        assert issubclass(kind, Learner)
        assert kind is (OfflineLearner if m.offline else OnlineLearner), m.name
    assert OnlineLearner.resumable and not OfflineLearner.resumable


def test_the_recorder_writes_every_evaluation_the_same_way(tmp_path):
    run = RunDir(tmp_path / "run")
    run.create(TrainConfig(seed=3, eval_episodes=4).to_json(), False)
    cfg = TrainConfig(seed=3, eval_episodes=4)
    rec = RunRecorder(run, cfg, budget=100)
    assert rec.next_seed == 3 + EVAL_SEED == evaluation_seed(cfg, 0)
    lengths = np.full(4, 10)
    for step, mean in ((10, 1.0), (20, 3.0), (30, 2.0)):
        got = rec.evaluation(
            step, np.full(4, mean), lengths, {}, {"policy": {"w": torch.tensor(mean)}}, {"h": 1}, {"t": 2}
        )
        assert got == mean
    rec.close()
    assert rec.next_seed == 3 + EVAL_SEED + 3 * 4  # evaluation k's episodes start at k * eval_episodes
    rows = run.read_metrics()
    assert [r["step"] for r in rows] == [10, 20, 30] and rec.returns == [1.0, 3.0, 2.0]
    assert list(rows[0])[:3] == ["step", "h", "eval/return_mean"] and list(rows[0])[-2:] == ["t", "time"]
    best = torch.load(run.best_path, weights_only=True)
    assert best["step"] == 20 and best["eval_return"] == 3.0  # the best, not the last
    beat = json.loads(run.progress_path.read_text())
    assert beat["step"] == 30 and beat["steps"] == 100 and beat["last_return"] == 2.0


def test_train_run_drives_any_registered_learner(tmp_path, monkeypatch):
    """A new kind of training is one Learner class and one TRAINERS row: train_run builds it before the folder
    is written, trains it, and makes the summary from what it says the numbers average."""
    import uidil
    from uidil.algorithms import method_types

    built = []

    class ConstantLearner(Learner):
        """Evaluates a fixed sequence of 'returns' through the recorder: no environment needed."""

        unit = "pretend step"
        final_measure = "mean of the last two evaluations"

        def prepare(self):
            built.append(run_dir.exists())

        @property
        def budget(self) -> int:
            return 30

        @classmethod
        def final_evaluations(cls, cfg):
            return 2, 3

        def train(self, run, reporter, resumed=False):
            rec = RunRecorder(run, self.cfg, self.budget)
            for step, r in ((10, 1.0), (20, 5.0), (30, 7.0)):
                rec.evaluation(step, np.array([r]), np.array([1]), {"reached": np.array([r > 2])}, {})
            rec.close()
            return {"steps": 30, "env_steps": 0, "eval_returns": list(rec.returns)}

    monkeypatch.setitem(TRAINERS, "pretend", ConstantLearner)
    monkeypatch.setitem(method_types.FAMILY_TRAINERS, "offline", "pretend")
    cfg = toy_run(tmp_path, "bc")
    run_dir = tmp_path / "bc"
    summary = uidil.train(cfg, progress=False)
    assert built == [False]  # built before the run folder existed
    assert summary["final_return"] == pytest.approx(6.0) and summary["final_window"] == 2
    assert summary["return_last100"] == pytest.approx(13 / 3) and summary["evaluations"] == 3
    assert summary["final_measure"] == "mean of the last two evaluations"
    assert summary["task_metrics"] == {"reached": 1.0}  # over the two evaluations final_return averages
    assert json.loads((run_dir / "summary.json").read_text())["final_return"] == pytest.approx(6.0)


def test_generators_are_found_by_name_and_take_their_declared_settings():
    assert tuple(GENERATORS) == LEARNER_NAMES
    cfg = TrainConfig(max_kl=0.03, trpo_kl_std="full", gamma=0.9, gae_lambda=0.8, entropy_coef=1e-3)
    from uidil.nets import GaussianPolicy, ValueNet

    policy = GaussianPolicy(3, 2, (8,))
    value = ValueNet(3, (8,))
    trpo = GENERATORS["trpo"].build(policy, value, cfg, seed=0)
    assert isinstance(trpo, TRPO)
    assert (trpo.cfg.max_kl, trpo.cfg.kl_std, trpo.cfg.gamma, trpo.cfg.gae_lambda) == (0.03, "full", 0.9, 0.8)
    assert trpo.cfg.entropy_coef == 1e-3 and trpo.cfg.cg_iters == 10  # undeclared fields keep their defaults
    ppo = GENERATORS["ppo"].build(policy, value, cfg, seed=0)
    assert isinstance(ppo, PPO) and ppo.cfg.gamma == 0.9 and ppo.cfg.lr == 3e-4


def test_bc_select_chooses_among_the_rows_of_the_cloning_fits(tmp_path, monkeypatch):
    """bc-select's candidates of each kind are fitted on exactly the rows that kind's own method fits."""
    import uidil
    from uidil.algorithms import offline

    seen: dict[str, list[int]] = {}
    for i, (kind, rows_of) in enumerate(offline.SELECT_KINDS):

        def spy(job, scores=None, rows_of=rows_of, kind=kind):
            rows = rows_of(job, scores)
            seen.setdefault(kind, []).append(len(rows.obs))
            return rows

        monkeypatch.setattr(
            offline, "SELECT_KINDS", (*offline.SELECT_KINDS[:i], (kind, spy), *offline.SELECT_KINDS[i + 1 :])
        )
    uidil.train(toy_run(tmp_path, "bc-select", select_clones=1), progress=False)
    assert set(seen) == {"bc", "bc-weight", "bc-filter"}
    assert seen["bc"] == seen["bc-weight"] and seen["bc-filter"][0] < seen["bc"][0]
