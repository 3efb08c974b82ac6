"""Best Bin Estimation of a mixture proportion (uidil.objectives.mpe) on mixtures whose answer is known."""

import numpy as np
import pytest

from uidil.errors import UidError
from uidil.objectives.mpe import bbe


@pytest.mark.parametrize("kappa", [0.1, 0.3, 0.5, 0.7, 0.9])
def test_bbe_recovers_the_share_of_a_separable_mixture(kappa):
    rng = np.random.default_rng(0)
    n = 4000
    # the labelled class scores in [0.5, 1], the other in [0, 0.6]: a top bin holds only labelled samples
    labelled = rng.uniform(0.5, 1.0, n)
    k = int(kappa * n)
    unlabeled = np.concatenate([rng.uniform(0.5, 1.0, k), rng.uniform(0.0, 0.6, n - k)])
    assert bbe(labelled, unlabeled) == pytest.approx(kappa, abs=0.04)


def test_bbe_never_goes_below_the_truth_by_much_when_the_classes_overlap():
    # with no pure top bin q_u / q_p only over-estimates (the other class has mass everywhere): an upper bound
    rng = np.random.default_rng(1)
    labelled = rng.normal(1.0, 1.0, 5000)
    unlabeled = np.concatenate([rng.normal(1.0, 1.0, 1500), rng.normal(-1.0, 1.0, 3500)])  # kappa = 0.3
    est = bbe(labelled, unlabeled)
    assert 0.28 <= est <= 0.45


def test_bbe_refuses_what_it_cannot_estimate():
    with pytest.raises(UidError, match="both sets"):
        bbe(np.array([]), np.array([0.1]))
    with pytest.raises(UidError, match="finite"):
        bbe(np.array([0.1, np.nan]), np.array([0.1]))
    assert bbe(np.array([0.9, 0.8]), np.array([0.9, 0.8])) == pytest.approx(1.0)  # the same set: all of it


def test_alpha_auto_estimates_the_prior_every_iteration(d2_demos, tmp_path):
    import json

    from typer.testing import CliRunner

    from uidil.cli import app

    out = tmp_path / "auto"
    res = CliRunner().invoke(
        app,
        [
            "train",
            "--method",
            "uid-gail",
            "--alpha",
            "auto",
            "--demos",
            str(d2_demos),
            "--preset",
            "fast",
            "--out",
            str(out),
            "--quiet",
        ],
    )
    assert res.exit_code == 0, res.output
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["alpha_estimate"] == "bbe" and cfg["alpha"] == 0.7  # the estimate starts at the default
    rows = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    est = [r["uid/alpha"] for r in rows if "uid/alpha" in r]
    assert est and all(0.0 <= a <= 1.0 for a in est) and any(a != 0.7 for a in est)
    res = CliRunner().invoke(
        app,
        [
            "train",
            "--method",
            "gail",
            "--alpha",
            "auto",
            "--demos",
            str(d2_demos),
            "--preset",
            "fast",
            "--out",
            str(tmp_path / "g"),
        ],
    )
    assert res.exit_code == 2 and "alpha" in res.output  # GAIL has no class prior
    res = CliRunner().invoke(
        app,
        [
            "train",
            "--method",
            "uid-gail",
            "--alpha",
            "sometimes",
            "--demos",
            str(d2_demos),
            "--preset",
            "fast",
            "--out",
            str(tmp_path / "s"),
        ],
    )
    assert res.exit_code == 2 and "'auto'" in res.output
