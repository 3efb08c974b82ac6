"""Curation as commands: `uid demos score` writes a per-episode table and compares its score with the "shorter is
better" baseline; `uid demos filter` writes the best-scoring episodes as a new set."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from uidil.cli import app
from uidil.data import load

runner = CliRunner()


def uid(*args: object):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def toy_file(tmp_path_factory):
    """The shipped Hopper D2 set: its noisy demonstrators' episodes end early (the hopper falls), so episode
    lengths differ, as in human data."""
    import shutil

    from uidil.data.shipped import shipped_dataset

    path = tmp_path_factory.mktemp("curation") / "hopper-d2.h5"
    shutil.copyfile(shipped_dataset("hopper-v5-d2.h5"), path)
    return path


def test_score_writes_a_per_episode_table_and_the_length_baseline(toy_file, tmp_path):
    res = uid("demos", "score", toy_file, "--out", tmp_path / "s.h5", "--steps", "200")
    assert res.exit_code == 0, res.output
    demos = load(toy_file)
    with open(tmp_path / "s.episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(demos.episode_bounds())
    assert sorted(int(r["rank"]) for r in rows) == list(range(1, len(rows) + 1))
    assert sum(int(r["length"]) for r in rows) == demos.n
    assert {r["source (hidden)"] for r in rows} == set(demos.source_names)
    best = min(rows, key=lambda r: int(r["rank"]))
    assert float(best["score"]) == max(float(r["score"]) for r in rows)
    assert json.loads((tmp_path / "s.episodes.json").read_text())[0]["episode"] == 0
    text = " ".join(res.output.split())
    lengths = {int(r["length"]) for r in rows}
    assert len(lengths) > 1  # the fixture's episodes differ in length
    assert 'the "shorter is better" baseline (minus each episode\'s length): ' in text
    assert "beat length alone" in text or "beats length alone" in text  # the verdict is printed


def test_score_says_its_progress_in_a_log(toy_file, tmp_path, monkeypatch):
    """Off a terminal (a log, a pipe) scoring prints a plain progress line every $UIDIL_LOG_SECONDS, no bar."""
    monkeypatch.setenv("UIDIL_LOG_SECONDS", "0")
    res = uid("demos", "score", toy_file, "--out", tmp_path / "s.h5", "--steps", "200")  # 5 clones x 200
    assert res.exit_code == 0, res.output
    n = load(toy_file).n
    assert f"scoring {n:,} transitions (bc-likelihood): start at clone step 0/1,000" in res.output, res.output
    assert re.search(r"bc-likelihood\): clone step [1-9]\d+/1,000, \d+ s", res.output), res.output
    assert f"scoring {n:,} transitions (bc-likelihood): done, clone step 1,000/1,000" in res.output
    assert "last evaluation" not in res.output


def test_filter_keeps_the_best_scoring_episodes(toy_file, tmp_path):
    assert uid("demos", "score", toy_file, "--out", tmp_path / "s.h5", "--steps", "200").exit_code == 0
    res = uid("demos", "filter", tmp_path / "s.h5", "--keep-share", "0.3", "--out", tmp_path / "c.h5")
    assert res.exit_code == 0, res.output
    whole, curated = load(tmp_path / "s.h5"), load(tmp_path / "c.h5")
    assert 0.3 * whole.n <= curated.n < whole.n
    with open(tmp_path / "s.episodes.csv") as f:
        rows = list(csv.DictReader(f))
    kept = len(curated.episode_bounds())
    best = sorted(rows, key=lambda r: int(r["rank"]))[:kept]
    assert sorted(int(r["length"]) for r in best) == sorted(b - a for a, b in curated.episode_bounds())
    cut = min(float(r["score"]) for r in best)
    res = uid("demos", "filter", tmp_path / "s.h5", "--min-score", cut, "--out", tmp_path / "m.npz")
    assert res.exit_code == 0, res.output
    assert np.load(tmp_path / "m.npz")["obs"].shape[0] == curated.n


@pytest.mark.parametrize(
    "args, message",
    [
        (["--keep-share", "0.3", "--min-score", "0"], "exactly one of"),
        ([], "exactly one of"),
        (["--keep-share", "0.3", "--by", "bc-likelyhood"], "bc-likelihood"),
    ],
)
def test_filter_refuses_bad_options_in_one_line(toy_file, tmp_path, args, message):
    assert uid("demos", "score", toy_file, "--out", tmp_path / "s.h5", "--steps", "200").exit_code == 0
    res = uid("demos", "filter", tmp_path / "s.h5", "--out", tmp_path / "c.h5", *args)
    assert res.exit_code == 2 and message in res.output and not (tmp_path / "c.h5").exists(), res.output


def test_filter_on_an_unscored_file_says_to_score_it_first(toy_file, tmp_path):
    res = uid("demos", "filter", toy_file, "--keep-share", "0.3", "--out", tmp_path / "c.h5")
    assert res.exit_code == 2 and "score it first" in res.output
