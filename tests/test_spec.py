"""Sweep specs: expansion into runs, and every bad key refused before anything runs."""

import textwrap
from pathlib import Path

import pytest
from typer.testing import CliRunner

from uidil.cli import app
from uidil.errors import UidError
from uidil.experiments.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def spec(tmp_path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(textwrap.dedent(text))
    return p


BASE = """
tasks = ["HalfCheetah-v5"]
methods = ["gail", "uid-gail"]
seeds = [0, 1]
steps = 10000
[demo_sets.D2]
path = "demos.h5"
"""


def test_table2_spec_lists_its_80_runs():
    s = load_spec(ROOT / "experiments" / "table2.toml")
    assert len(s.runs) == 80
    cells = {(r.config.task, r.demo_set, r.config.method) for r in s.runs}
    assert len(cells) == 16 and all(r.config.steps == 5_000_000 for r in s.runs)
    assert {r.config.seed for r in s.runs} == {0, 1, 2, 3, 4}
    assert all(r.config.eval_schedule == "tail" for r in s.runs)
    assert len({r.name for r in s.runs}) == 80
    if not (ROOT.parent / "shared" / "data" / "uid-official" / "TRAJ_h5_D1").is_dir():
        pytest.skip(
            "the dry run reads the UID authors' files, not in ../shared/data "
            "(get them: uid demos fetch uid-official --out ../shared/data/uid-official)"
        )
    res = runner.invoke(app, ["sweep", str(ROOT / "experiments" / "table2.toml"), "--dry-run"])
    assert res.exit_code == 0, res.output
    assert "80 runs" in res.output and "hours" in res.output


SHIPPED_SPECS = sorted(p.stem for p in (ROOT / "experiments").glob("*.toml"))


def test_the_shipped_specs_are_all_found():
    assert {"table2", "ablation-discriminator", "ratios", "baselines", "stability"} <= set(SHIPPED_SPECS)


@pytest.mark.parametrize("name", SHIPPED_SPECS)
def test_shipped_specs_parse(name):
    s = load_spec(ROOT / "experiments" / f"{name}.toml")
    assert s.runs


def test_grid_applies_to_the_methods_that_read_it(tmp_path):
    s = load_spec(spec(tmp_path, BASE + '[grid]\ncorrection = ["none", "nnpu"]\ngrad_penalty = [0.0, 10.0]\n'))
    by = {}
    for r in s.runs:
        by.setdefault(r.config.method, set()).add((r.config.correction, r.config.grad_penalty))
    # GAIL does not read correction: 2 penalties x 2 seeds, not 4 x 2
    assert len([r for r in s.runs if r.config.method == "gail"]) == 4
    assert len(by["gail"]) == 2 and len(by["uid-gail"]) == 4
    assert len([r for r in s.runs if r.config.method == "uid-gail"]) == 8
    assert all(r.config.demos_name == "D2" for r in s.runs)


def test_settings_apply_only_where_read(tmp_path):
    s = load_spec(spec(tmp_path, BASE + "[settings]\nalpha = 0.3\n"))
    alphas = {r.config.method: r.config.alpha for r in s.runs}
    assert alphas["uid-gail"] == 0.3 and alphas["gail"] == 0.7  # untouched default, not read by GAIL


@pytest.mark.parametrize(
    "extra, message",
    [
        ("[[arms]]\nmethds = ['gail']\n", "methods"),  # unknown key, closest name suggested
        ("[settings]\nalpah = 0.3\n", "alpha"),  # unknown setting
        ("[settings]\ndivergence = 'kl'\n", "uid-f"),  # read by no method of the spec: names who reads it
        ("[settings]\nseed = 3\n", "seeds"),  # an axis is not a setting
        ("[settings]\nalpha = 'high'\n", "float"),  # wrong type
        ("[[arms]]\nmethods = ['gial']\n", "gail"),  # typo in a method name
        ("[[arms]]\nmethods = ['gail']\ngrd = {}\n", "grid"),  # unknown arm key
    ],
)
def test_bad_specs_are_refused(tmp_path, extra, message):
    with pytest.raises(UidError, match=message):
        load_spec(spec(tmp_path, BASE + extra))


def test_unknown_top_level_key_is_refused(tmp_path):
    with pytest.raises(UidError, match="'seeds'"):
        load_spec(spec(tmp_path, "sedes = [0]\n" + BASE))


def test_bad_spec_is_refused_by_the_command_before_anything_runs(tmp_path):
    p = spec(tmp_path, BASE + "[settings]\nalpah = 0.3\n")
    res = runner.invoke(app, ["sweep", str(p), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2 and "alpha" in res.output
    assert not (tmp_path / "out").exists()


def test_preset_fast_overrides_the_budget(tmp_path):
    s = load_spec(spec(tmp_path, BASE), preset="fast")
    assert all(r.config.steps == 2000 and r.config.preset == "fast" for r in s.runs)


def test_mixture_sets_need_their_source(tmp_path):
    with pytest.raises(UidError, match="optimal"):
        load_spec(spec(tmp_path, BASE + '[demo_sets.m]\nfrom = "D2"\nratio = 3\n'))
    with pytest.raises(UidError, match="D2"):
        load_spec(spec(tmp_path, BASE + '[demo_sets.m]\nfrom = "D3"\noptimal = "x"\nratio = 3\n'))


def test_sweeps_default_to_the_tail_schedule(tmp_path):
    s = load_spec(spec(tmp_path, BASE))
    assert {r.config.eval_schedule for r in s.runs} == {"tail"}
    s = load_spec(spec(tmp_path, BASE + '[settings]\neval_schedule = "paper"\n'))
    assert {r.config.eval_schedule for r in s.runs} == {"paper"}


def test_realign_sets_are_replay_checked_and_re_paired(tmp_path, d2_files):
    from uidil.data import load
    from uidil.experiments.sweep import prepare_demos

    text = (
        BASE.replace('path = "demos.h5"', f'path = "{d2_files[0].parent}"')
        + f'[demo_sets.fixed]\npath = "{d2_files[0].parent}"\nrealign = true\n'
        + '[demo_sets."1:3"]\nfrom = "fixed"\noptimal = "HalfCheetah-v2_TRAJ-N1000_normal0.00"\nratio = 3\n'
    )
    s = load_spec(spec(tmp_path, text.replace('methods = ["gail", "uid-gail"]', 'methods = ["bc"]')))
    said: list[str] = []
    files = prepare_demos(s, tmp_path / "sweep", s.runs, say=said.append)
    as_stored, fixed = load(files[("D2", "HalfCheetah-v5")]), load(files[("fixed", "HalfCheetah-v5")])
    assert fixed.n == as_stored.n - 10 and "realigned" not in as_stored.metadata
    assert fixed.metadata["realigned"] == {"HalfCheetah-v2_TRAJ-N1000_normal0.00": 1}
    assert load(files[("1:3", "HalfCheetah-v5")]).metadata["realigned"] == fixed.metadata["realigned"]
    assert len(said) == 4 and sum("actions 1 row late" in line for line in said) == 1


def test_realign_is_refused_on_a_mixture_and_must_be_a_boolean(tmp_path):
    with pytest.raises(UidError, match="inherits"):
        load_spec(spec(tmp_path, BASE + '[demo_sets.m]\nfrom = "D2"\noptimal = "x"\nratio = 3\nrealign = true\n'))
    with pytest.raises(UidError, match="true or false"):
        load_spec(spec(tmp_path, BASE + '[demo_sets.m]\npath = "x.h5"\nrealign = "yes"\n'))
