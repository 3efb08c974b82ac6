"""The demonstration sets shipped inside the package (issue 25): each non-optimal demonstrator's return,
measured from the file's own episodes, within 15 points of its target share of the optimal one's (the UID
authors' HalfCheetah profile, results/shipped-demos/calibrate.py), and every source replaying consistently."""

import numpy as np
import pytest

from uidil.data.shipped import shipped_dataset

SETS = ("halfcheetah-v5-d1.h5", "halfcheetah-v5-d2.h5")
TOLERANCE = 0.15  # of the optimal demonstrator's return


def _load(name):
    from uidil.data import load

    path = shipped_dataset(name)
    if path is None:
        pytest.skip(f"{name} is not shipped with this installation")
    return load(path)


def _mean_returns(demos) -> dict[str, float]:
    returns = demos.episode_returns()
    sources = demos.episode_sources()
    return {name: float(returns[sources == k].mean()) for k, name in enumerate(demos.source_names)}


@pytest.mark.parametrize("name", SETS)
def test_a_shipped_set_has_the_authors_quality_profile(name):
    demos = _load(name)
    table = demos.metadata.get("targets")
    assert table is not None, f"{name} has no quality targets: remake it with results/shipped-demos/run.sh"
    means = _mean_returns(demos)
    best = means["optimal"]
    assert best == max(means.values())
    for row in table["demonstrators"]:
        share = means[row["source"]] / best
        assert abs(share - row["target_share"]) <= TOLERANCE, (row, share)
    expected = {"d2": (0.40, 0.24, 0.12), "d1": (0.56, 0.32, -0.05)}[table["kind"]]
    assert sorted(r["target_share"] for r in table["demonstrators"]) == sorted(expected)


@pytest.mark.parametrize("name", SETS)
def test_every_source_of_a_shipped_set_replays_consistently(name):
    pytest.importorskip("mujoco")
    from uidil.data.alignment import replay_check, verdict

    demos = _load(name)
    rows = replay_check(demos, rows_per_source=100)
    assert {r["source"] for r in rows} == set(demos.source_names)
    for row in rows:
        assert verdict(row) == "consistent", row
        assert np.isfinite(row["errors"][0])
