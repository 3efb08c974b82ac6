"""Choosing among clones without rewards (uidil.algorithms.selection) and the bc-select method."""

import json

import numpy as np
import pytest

from uidil.algorithms.selection import choose, nearest_distances, occupancy_distance, state_scale
from uidil.errors import UidError


def test_nearest_distances_by_hand():
    ref = np.array([[0.0, 0.0], [2.0, 0.0]])
    scale = np.array([1.0, 2.0])
    d = nearest_distances(np.array([[0.0, 0.0], [1.5, 0.0], [0.0, 4.0]]), ref, scale)
    np.testing.assert_allclose(d, [0.0, 0.5, 2.0])  # the last: (0, 4) / (1, 2) = (0, 2) from the origin
    np.testing.assert_allclose(state_scale(np.array([[0.0, 1.0], [2.0, 1.0]])), [1.0, 1e-6])
    with pytest.raises(UidError, match="reference"):
        nearest_distances(np.zeros((2, 3)), ref, scale)


def test_an_episode_that_ends_early_counts_its_missing_steps_at_the_largest_distance():
    # a clone that stays on the demonstrations for 3 of 10 steps and then ends (falls) is worse than one
    # that drifts a little for all 10: the fall's missing steps sit at d_max
    stays_short = [np.zeros(3)]
    drifts = [np.full(10, 0.5)]
    assert occupancy_distance(stays_short, 10, 2.0) == pytest.approx(7 * 2.0 / 10)
    assert occupancy_distance(drifts, 10, 2.0) == pytest.approx(0.5)
    assert occupancy_distance([np.full(10, 5.0)], 10, 2.0) == pytest.approx(2.0)  # capped at d_max
    assert choose([occupancy_distance(stays_short, 10, 2.0), occupancy_distance(drifts, 10, 2.0)]) == 1
    with pytest.raises(UidError, match="longer than the horizon"):
        occupancy_distance([np.zeros(11)], 10, 1.0)
    with pytest.raises(UidError, match="finite"):
        choose([0.1, float("nan")])


def test_bc_select_trains_under_the_fast_preset_and_chooses_the_smallest_criterion(d2_demos, tmp_path):
    import torch

    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig

    out = tmp_path / "s"
    summary = train_run(
        TrainConfig.from_preset("fast", method="bc-select", demos=str(d2_demos), out=str(out)), progress=False
    )
    last = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()][-1]
    names = [
        k[len("select/") : -len("/criterion")]
        for k in last
        if k.startswith("select/") and k.endswith("/criterion") and k != "select/criterion"
    ]
    assert len(names) == 3 * (3 + 1)  # 3 kinds x (3 clones + their ensemble)
    criteria = [last[f"select/{n}/criterion"] for n in names]
    assert last["select/chosen"] == int(np.argmin(criteria)) and last["select/criterion"] == min(criteria)
    assert last["eval/final"] == 1.0 and summary["final_return"] == last["eval/return_mean"]
    state = torch.load(out / "checkpoints" / "latest.pt", weights_only=False)
    assert state["selected"] == names[int(last["select/chosen"])]
    assert summary["settings"]["select_clones"] == 3 and summary["settings"]["bc_holdout"] == 0.2
    # the ensemble of all nine clones is analysis only: a return, never a candidate, not in the method's steps
    assert np.isfinite(last["select/all-ensemble/return"]) and "select/all-ensemble/criterion" not in last
    assert summary["env_steps"] == last["select/env_steps"] > 0


def test_nearest_distances_hold_a_bounded_block_and_give_the_same_distances(monkeypatch):
    """The search takes as few query rows at a time as keep rows x reference states under a fixed block, so a
    million-transition set needs no more memory than a small one; the distances do not depend on the block."""
    import uidil.algorithms.selection as sel

    rng = np.random.default_rng(0)
    states, ref = rng.normal(size=(300, 5)), rng.normal(size=(77, 5))
    scale = ref.std(0)
    exact = np.sqrt((((states[:, None] - ref[None]) / scale) ** 2).sum(-1)).min(1)
    widths = []
    real_cdist = sel.torch.cdist

    def spy(q, r):
        widths.append(q.shape[0])
        return real_cdist(q, r)

    monkeypatch.setattr(sel.torch, "cdist", spy)
    monkeypatch.setattr(sel, "_BLOCK", 77 * 7)
    assert np.allclose(sel.nearest_distances(states, ref, scale), exact, rtol=1e-12, atol=1e-12)
    assert max(widths) == 7 and sum(widths) == 300
