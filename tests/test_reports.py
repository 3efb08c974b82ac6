"""``uid report``: fake run folders (written by hand, no training) -> groups, statistics, tables, figures."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import scipy.stats
import typer
from typer.testing import CliRunner

from uidil.reports import collect_summaries, make_report, paper, plot_learning_curves, stats, write_summary_csv
from uidil.reports.cli import report_command
from uidil.reports.groups import collect
from uidil.reports.plots import cell_curves, figure1_data, figure3_data, figure3_markdown, plot_source_verdicts
from uidil.reports.reference import RANDOM_RETURNS
from uidil.reports.tables import method_means, table2, ttests, versus_tests

SOURCES = [
    {"name": "optimal", "transitions": 1000, "mean_return": 5000.0, "file_mean_return": 5000.0},
    {"name": "xi0.25", "transitions": 1000, "mean_return": 2000.0, "file_mean_return": 2000.0},
    {"name": "xi0.4", "transitions": 1000, "mean_return": 800.0, "file_mean_return": 800.0},
    {"name": "xi0.6", "transitions": 1000, "mean_return": 100.0, "file_mean_return": 100.0},
]


def make_run(
    root: Path,
    name: str,
    *,
    method: str = "uid-gail",
    task: str = "HalfCheetah-v5",
    demos_name: str = "D2",
    seed: int = 0,
    steps: int = 1_000_000,
    alpha: float = 0.7,
    returns: list[float] | None = None,
    eval_steps: list[int] | None = None,
    finished: bool = True,
    with_settings: bool = True,
    sources: list[dict] | None = None,
    p_demo: dict[str, float] | None = None,
    **extra,
) -> Path:
    """A run folder as ``uid train`` writes it: config.json, metrics.jsonl, summary.json."""
    d = root / name
    d.mkdir(parents=True)
    returns = list(returns if returns is not None else [100.0 * (i + 1) for i in range(20)])
    eval_steps = eval_steps or [5000 * (i + 1) for i in range(len(returns))]
    config = {
        "method": method,
        "task": task,
        "demos": f"/nowhere/{demos_name or 'set'}.h5",
        "demos_name": demos_name,
        "steps": steps,
        "seed": seed,
        "out": str(d),
        "alpha": alpha,
        "correction": "nnpu",
        "grad_penalty": None,
        "num_workers": 2,
        "torch_threads": 1,
        "checkpoint_every": 250000,
        "preset": "paper",
        "eval_schedule": "paper",
        "batch_size": 5000,
        **extra,
    }
    (d / "config.json").write_text(json.dumps(config))
    with open(d / "metrics.jsonl", "w") as f:
        for s, r in zip(eval_steps, returns):
            row = {"step": s, "eval/return_mean": r}
            for src, p in (p_demo or {}).items():
                row[f"disc/p_demo/{src}"] = p
            f.write(json.dumps(row) + "\n")
    if finished:
        settings = dict(config)  # as uidil.config.settings_read: seed, out, num_workers, ... included
        if not method.startswith("uid"):
            settings.pop("alpha")
            settings.pop("correction")
        summary = {
            "method": method,
            "task": task,
            "seed": seed,
            "steps": eval_steps[-1],
            "final_return": float(np.mean(returns[-10:])),
            "steps_per_second": 1000.0,
            "wall_seconds": 10.0,
            "demo_sources": sources if sources is not None else SOURCES,
        }
        if with_settings:
            summary["settings"] = settings
        (d / "summary.json").write_text(json.dumps(summary))
    return d


def flat(value: float, n: int = 20) -> list[float]:
    return [value] * n


# ----------------------------------------------------------------------------- grouping


def test_grouping_never_mixes_settings_other_than_the_seed(tmp_path: Path) -> None:
    variants = (
        [{"task": t} for t in ("HalfCheetah-v5", "Walker2d-v5", "Ant-v5", "Hopper-v5")]
        + [{"alpha": a} for a in (0.3, 0.5, 0.6, 0.8, 0.9)]
        + [{"steps": s} for s in (500, 2000, 3_000_000, 5_000_000)]
        + [{"demos_name": n} for n in ("D1", "1:3", "1:5")]
        + [{"correction": c} for c in ("clip", "none")]
        + [{"grad_penalty": 10.0}]
    )
    for i, v in enumerate(variants):
        make_run(tmp_path, f"run{i}", seed=0, **v)
    assert len(variants) == 19
    g = collect(tmp_path)
    assert len(g.groups) == 19 and all(grp.n_seeds == 1 for grp in g.groups)
    by_cell: dict = {}
    for grp in g.groups:
        by_cell.setdefault(grp.cell, []).append(grp.label)
    for labels in by_cell.values():  # labels tell the groups of a cell apart
        assert len(set(labels)) == len(labels)
    assert any("alpha=0.3" in lb for lb in by_cell[("HalfCheetah-v5", "D2")])
    # one variant, one label (one Table 2 row) in every cell: Walker2d's only group is the base run's row
    (walker,) = by_cell[("Walker2d-v5", "D2")]
    assert walker in by_cell[("HalfCheetah-v5", "D2")] and "alpha=0.7" in walker and "steps=1000000" in walker


def test_seeds_are_counted_and_settings_that_do_not_change_results_are_ignored(tmp_path: Path) -> None:
    for seed in (0, 2, 10):
        make_run(tmp_path / "a", f"s{seed}", seed=seed, checkpoint_every=1000 * (seed + 1), torch_threads=seed + 1)
    make_run(tmp_path / "b", "s0", seed=0, batch_size=1000)  # a result-changing setting: another group
    g = collect([tmp_path / "a", tmp_path / "b"])
    assert sorted(grp.n_seeds for grp in g.groups) == [1, 3]
    assert [0, 2, 10] in [grp.seeds for grp in g.groups]


def test_a_run_from_before_a_setting_existed_groups_with_its_default(tmp_path: Path) -> None:
    """``device`` was added after runs that trained on the CPU and do not record it: they group with
    runs that record the default (cpu), not with runs on another device."""
    make_run(tmp_path, "old0", seed=0)
    make_run(tmp_path, "new1", seed=1, device="cpu")
    make_run(tmp_path, "gpu2", seed=2, device="cuda")
    g = collect(tmp_path)
    assert sorted(grp.seeds for grp in g.groups) == [[0, 1], [2]]


def test_one_training_set_at_two_paths_is_one_set_and_another_set_is_not(tmp_path: Path) -> None:
    # a sweep's copy of the file and a report's kept runs name other paths for the same training set
    make_run(tmp_path / "table2", "s0", seed=0, demos="/a/table2/demos/D2.h5")
    make_run(tmp_path / "table2", "s1", seed=1, demos="/a/table2/demos/D2.h5")
    make_run(tmp_path / "stability", "s2", seed=2, demos="/b/stability/demos/D2.h5")
    make_run(tmp_path / "stability", "e0", seed=0, demos="/b/stability/demos/D2.h5", entropy_coef=1e-4)
    g = collect(tmp_path)
    assert sorted(grp.n_seeds for grp in g.groups) == [1, 3]
    assert [grp.seeds for grp in g.groups if grp.n_seeds == 3] == [[0, 1, 2]]
    assert not any("demos=" in grp.label for grp in g.groups)  # one set: no path in the labels
    # another training set (one source's return differs) at a third path stays a set of its own
    other = [dict(d, mean_return=d["mean_return"] + 1.0) if d["name"] == "xi0.6" else d for d in SOURCES]
    make_run(tmp_path / "other", "s0", seed=0, demos="/c/D2.h5", sources=other)
    g = collect(tmp_path)
    assert sorted(grp.n_seeds for grp in g.groups) == [1, 1, 3]
    (odd,) = [grp for grp in g.groups if grp.settings["demos"] == "/c/D2.h5"]
    assert odd.n_seeds == 1 and "demos=" in odd.label


def test_same_group_and_seed_twice_is_a_warning_naming_both_not_two_seeds(tmp_path: Path) -> None:
    a = make_run(tmp_path, "first", seed=4)
    b = make_run(tmp_path, "second", seed=4)
    g = collect(tmp_path)
    assert len(g.groups) == 1 and g.groups[0].n_seeds == 1 and len(g.groups[0].runs) == 1
    assert len(g.warnings) == 1 and str(a) in g.warnings[0] and str(b) in g.warnings[0]
    from uidil.errors import UidError

    with pytest.raises(UidError, match="same seed"):
        collect(tmp_path, strict=True)


def test_runs_without_settings_group_by_config(tmp_path: Path) -> None:
    for seed in range(2):
        make_run(tmp_path, f"old{seed}", seed=seed, with_settings=False)
    make_run(tmp_path, "old-alpha", seed=0, alpha=0.3, with_settings=False)
    g = collect(tmp_path)
    assert sorted(grp.n_seeds for grp in g.groups) == [1, 2]


# ----------------------------------------------------------------------------- curves


def test_a_short_run_in_one_group_does_not_cut_another_groups_curve(tmp_path: Path) -> None:
    # group A: two seeds, one on the paper schedule (to 95,000), one on a tail-like schedule (other steps,
    # to 100,000)
    make_run(tmp_path, "a0", seed=0, returns=[float(i) for i in range(19)])  # evaluations to step 95,000
    tail_steps = [50_000, 100_000] + [100_000 - 5000 * 10 + 5000 * i for i in range(11, 21)]
    tail_steps = sorted(set(s for s in tail_steps if s <= 100_000))
    make_run(tmp_path, "a1", seed=1, returns=[float(i) for i in range(len(tail_steps))], eval_steps=tail_steps)
    # group B: one 500-step run (another budget)
    make_run(tmp_path, "b0", seed=0, steps=500, returns=[1.0], eval_steps=[500])
    g = collect(tmp_path)
    curves = cell_curves(g.groups)
    (la,) = [g_.label for g_ in g.groups if "1000000" in g_.label]
    (lb,) = [g_.label for g_ in g.groups if "=500" in g_.label]
    assert curves[la]["steps"][-1] == 95_000 and curves[la]["n"] == 2  # the steps both runs reached
    assert curves[la]["steps"][0] == 50_000  # from where both runs have evaluations
    assert curves[lb]["steps"][-1] == 500
    # union grid, values interpolated: run a0 is linear in steps, run a1 too
    assert len(curves[la]["steps"]) == len(set(curves[la]["steps"]))


def test_an_offline_method_is_drawn_as_its_final_level_across_the_online_curves(tmp_path: Path) -> None:
    from uidil.reports.plots import offline_levels, plot_curves

    make_run(tmp_path, "gail0", method="gail", returns=flat(1000.0), eval_steps=[50_000 * (i + 1) for i in range(20)])
    for seed, level in ((0, 3000.0), (1, 4000.0)):  # BC: 10 evaluations over 10,000 gradient steps
        make_run(
            tmp_path,
            f"bc{seed}",
            method="bc",
            seed=seed,
            steps=10_000,
            returns=[0.0] * 5 + flat(level, 10),
            eval_steps=[1000 * (i + 1) for i in range(15)],
        )
    curves = cell_curves(collect(tmp_path).groups)
    (bc,) = [c for label, c in curves.items() if label.startswith("bc")]
    (gail,) = [c for label, c in curves.items() if label.startswith("gail")]
    assert bc["offline"] and not gail["offline"]
    assert list(bc["per_seed_final"]) == [3000.0, 4000.0]  # the final policy's evaluation of each seed
    # drawn as a level at the mean of the seeds' final returns, across the online curve's steps
    spread = float(np.std([3000.0, 4000.0], ddof=1))
    assert offline_levels(curves) == {
        next(k for k in curves if k.startswith("bc")): (50_000, 1_000_000, 3500.0, spread)
    }
    assert offline_levels({k: c for k, c in curves.items() if c["offline"]}) == {}  # alone: its own steps
    assert plot_curves(curves, tmp_path / "c.png").stat().st_size > 0


# ----------------------------------------------------------------------------- statistics


def test_mean_std_is_the_sample_std() -> None:
    m, s, n = stats.mean_std([1.0, 2.0, 3.0, 4.0])
    # sum of squared deviations 1.5^2 + 0.5^2 + 0.5^2 + 1.5^2 = 5, over n - 1 = 3
    assert (m, n) == (2.5, 4) and s == pytest.approx(np.sqrt(5 / 3))
    assert stats.mean_std([1.0, 2.0, 3.0, 4.0], ddof=0)[1] == pytest.approx(np.sqrt(5 / 4))
    assert np.isnan(stats.mean_std([7.0])[1]) and stats.mean_std([7.0])[0] == 7.0  # one seed: no spread


def test_the_papers_one_sided_test_and_welchs_by_hand() -> None:
    a, b = [5.0, 7.0, 9.0], [1.0, 2.0, 3.0, 4.0, 5.0]
    # Student: pooled variance ((3-1) 4 + (5-1) 2.5) / 6 = 3, t = (7 - 3) / sqrt(3 (1/3 + 1/5)) = 3.162
    t, p = stats.one_sided_student(a, b)
    assert t == pytest.approx(4 / np.sqrt(3 * (1 / 3 + 1 / 5)))
    assert p == pytest.approx(scipy.stats.t.sf(t, 6))  # one-sided: the upper tail only
    assert stats.one_sided_student(b, a)[1] == pytest.approx(1 - p)  # the other way round: not significant
    # Welch: t = 4 / sqrt(4/3 + 2.5/5), Welch-Satterthwaite degrees of freedom
    va, vb = 4 / 3, 2.5 / 5
    tw, pw = stats.welch(a, b)
    dof = (va + vb) ** 2 / (va**2 / 2 + vb**2 / 4)
    assert tw == pytest.approx(4 / np.sqrt(va + vb)) and pw == pytest.approx(2 * scipy.stats.t.sf(tw, dof))
    assert stats.welch(a, b, alternative="greater")[1] == pytest.approx(pw / 2)
    assert np.isnan(stats.welch([1.0], b)[1]) and np.isnan(stats.one_sided_student([2.0, 2.0], [2.0, 2.0])[1])


def test_holm_by_hand() -> None:
    # sorted 0.01, 0.02, 0.04 of m = 3: 3 x 0.01 = 0.03, 2 x 0.02 = 0.04, 1 x 0.04 = 0.04 (monotone)
    assert stats.holm([0.04, 0.01, float("nan"), 0.02]) == pytest.approx([0.04, 0.03, float("nan"), 0.04], nan_ok=True)
    assert stats.holm([0.5, 0.6]) == [1.0, 1.0]


def test_iqm_of_eight_values_is_the_mean_of_the_middle_four() -> None:
    x = [10.0, -5.0, 3.0, 7.0, 100.0, 1.0, 4.0, 6.0]  # sorted: -5 1 3 4 6 7 10 100
    assert stats.iqm(x) == pytest.approx((3 + 4 + 6 + 7) / 4)


def test_stratified_bootstrap_ci_contains_the_estimate_and_is_deterministic() -> None:
    rng = np.random.default_rng(1)
    strata = {"a": rng.normal(0.5, 0.2, 10), "b": rng.normal(0.8, 0.1, 10)}
    p1, lo1, hi1 = stats.stratified_bootstrap_ci(strata, reps=500, seed=3)
    p2, lo2, hi2 = stats.stratified_bootstrap_ci(strata, reps=500, seed=3)
    assert (p1, lo1, hi1) == (p2, lo2, hi2)
    assert lo1 < p1 < hi1 and p1 == pytest.approx(stats.iqm(np.concatenate(list(strata.values()))))
    assert stats.stratified_bootstrap_ci(strata, reps=500, seed=4)[1:] != (lo1, hi1)


def test_normalise() -> None:
    assert stats.normalise(50.0, random_return=-50.0, best_return=150.0) == pytest.approx(0.5)
    assert set(RANDOM_RETURNS) >= {f"{t}-v{v}" for t in ("HalfCheetah", "Walker2d", "Hopper", "Ant") for v in (4, 5)}


def test_paper_data() -> None:
    assert paper.task_family("HalfCheetah-v5") == "HalfCheetah"
    assert paper.paper_result("HalfCheetah-v5", "D2", "uid-gail") == (3983.0, 179.0)
    assert paper.paper_result("Ant-v4", "D1", "d-rex") == (-1751.0, 194.0)
    assert paper.paper_pvalue("Walker2d-v5", "D2", "uid-gail", "gail") == 0.1556
    assert paper.paper_pvalue("Walker2d-v5", "D2", "uid-wail", "wail") is None


# ----------------------------------------------------------------------------- tables


def _pairs_fixture(root: Path) -> dict[str, list[float]]:
    vals = {
        "uid-gail": [3000.0, 3400.0, 3900.0],
        "gail": [2500.0, 2600.0, 3100.0],
        "uid-wail": [1000.0, 1200.0],
        "wail": [1500.0, 1700.0],
    }
    for method, vs in vals.items():
        for seed, v in enumerate(vs):
            make_run(root, f"{method}-{seed}", method=method, seed=seed, returns=flat(v))
    return vals


def test_ttest_matches_scipy_and_bold_marks_the_better_of_each_pair(tmp_path: Path) -> None:
    vals = _pairs_fixture(tmp_path)
    g = collect(tmp_path)
    rows = {r["uid"]: r for r in ttests(g)}
    want = scipy.stats.ttest_ind(vals["uid-gail"], vals["gail"], equal_var=True, alternative="greater").pvalue
    assert rows["uid-gail"]["p"] == pytest.approx(want, rel=1e-12)
    assert rows["uid-gail"]["paper_p"] == 0.0038
    assert rows["uid-wail"]["p"] == pytest.approx(
        scipy.stats.ttest_ind(vals["uid-wail"], vals["wail"], alternative="greater").pvalue
    )
    welch = {k: scipy.stats.ttest_ind(vals[k], vals[k[4:]], equal_var=False).pvalue for k in ("uid-gail", "uid-wail")}
    assert rows["uid-gail"]["p_welch"] == pytest.approx(welch["uid-gail"])
    assert [rows[k]["p_welch_holm"] for k in ("uid-gail", "uid-wail")] == pytest.approx(
        stats.holm([welch["uid-gail"], welch["uid-wail"]])
    )
    t = table2(g)
    cell = ("HalfCheetah-v5", "D2")
    assert t.entries[("uid-gail", cell)].bold and not t.entries[("gail", cell)].bold
    assert t.entries[("wail", cell)].bold and not t.entries[("uid-wail", cell)].bold
    res = make_report([tmp_path], tmp_path / "report")
    md = (tmp_path / "report" / "table2.md").read_text()
    line = {ln.split("|")[1].strip(): ln for ln in md.splitlines() if ln.startswith("| ")}
    assert "**3433 ± 451**" in line["uid-gail"] and "**" not in line["gail"]  # sample std (ddof=1)
    assert "**1600 ± 141**" in line["wail"] and "**" not in line["uid-wail"]
    assert "[paper 3983 ± 179]" in line["uid-gail"] and "[paper 2758 ± 205]" in line["gail"]  # the paper's numbers
    assert r"\textbf{3433 $\pm$ 451}" in (tmp_path / "report" / "table2.tex").read_text()
    tt = (tmp_path / "report" / "ttests.md").read_text()
    assert f"{want:.4f}" in tt and "0.0038" in tt and (tmp_path / "report" / "ttests.tex").exists()
    assert res["ttests"][0]["p"] == pytest.approx(want) or res["ttests"][1]["p"] == pytest.approx(want)


def test_versus_tests_every_group_against_a_baseline_and_refuses_an_absent_method(tmp_path: Path) -> None:
    """uid report --versus gail: each other group of the cell against GAIL's, the p-values scipy's, Holm over the
    rows; a method with no runs is an error before anything is written."""
    vals = _pairs_fixture(tmp_path)
    rows = {r["group"]: r for r in versus_tests(collect(tmp_path), ["gail"])}
    assert set(rows) == {"uid-gail", "uid-wail", "wail"} and all(r["versus"] == "gail" for r in rows.values())
    for k, r in rows.items():
        assert r["p"] == pytest.approx(scipy.stats.ttest_ind(vals[k], vals["gail"], alternative="greater").pvalue)
        assert r["p_welch"] == pytest.approx(scipy.stats.ttest_ind(vals[k], vals["gail"], equal_var=False).pvalue)
        assert r["group_mean"] == pytest.approx(np.mean(vals[k])) and r["versus_n"] == 3
    order = list(rows)
    assert [rows[k]["p_welch_holm"] for k in order] == pytest.approx(stats.holm([rows[k]["p_welch"] for k in order]))
    runs, runner = str(tmp_path), CliRunner()
    res = runner.invoke(cli_app(), ["report", runs, "--out", str(tmp_path / "r"), "--versus", "gail"])
    assert res.exit_code == 0, res.output
    md = (tmp_path / "r" / "versus.md").read_text()
    assert f"{rows['uid-gail']['p_welch']:.4f}" in md and "versus.md" not in md
    assert "against a baseline" in (tmp_path / "r" / "report.md").read_text()
    res = runner.invoke(cli_app(), ["report", runs, "--out", str(tmp_path / "bad"), "--versus", "bcc"])
    assert res.exit_code == 2 and "bcc" in res.stderr and not (tmp_path / "bad").exists()


def test_an_offline_runs_number_is_its_final_policys_evaluation(tmp_path: Path) -> None:
    """BC evaluates 10 times over its gradient steps; its number is the last (the final policy), not the
    mean of all ten: results/ratios' BC seed 0 at 1:3 fell from 2835 to 1545 and reported 2324."""
    rets = [2835.0, 2700.0, 2600.0, 2500.0, 2400.0, 2300.0, 2000.0, 1800.0, 1700.0, 1545.0]
    make_run(tmp_path, "bc", method="bc", steps=10_000, returns=rets, eval_steps=[1000 * (i + 1) for i in range(10)])
    make_run(tmp_path, "gail", method="gail", returns=rets)
    runs = {r.method: r for r in collect(tmp_path).runs}
    assert runs["bc"].final_return == 1545.0  # the summary says the mean of all ten (today's old summaries)
    assert runs["gail"].final_return == pytest.approx(np.mean(rets))  # online: the last 10 evaluations
    make_report([tmp_path], tmp_path / "report")
    with open(tmp_path / "report" / "summary.csv") as f:
        rows = {r["method"]: r for r in csv.DictReader(f)}
    assert float(rows["bc"]["final_return"]) == 1545.0


def test_return_last100_only_with_100_evaluations(tmp_path: Path) -> None:
    make_run(tmp_path, "long", seed=0, returns=[0.0] * 20 + [10.0] * 100)
    make_run(tmp_path, "short", seed=1, returns=[10.0] * 99)
    make_run(tmp_path, "gail-long", method="gail", seed=0, returns=[0.0] * 20 + [7.0] * 100)
    make_report([tmp_path], tmp_path / "out")
    with open(tmp_path / "out" / "summary.csv") as f:
        rows = {Path(r["run"]).name: r for r in csv.DictReader(f)}
    assert float(rows["long"]["return_last100"]) == 10.0 and rows["short"]["return_last100"] == ""
    assert rows["long"]["demos"] == "D2" and rows["long"]["group"] == "uid-gail" and rows["long"]["alpha"] == "0.7"
    assert rows["gail-long"]["alpha"] == ""  # GAIL does not read alpha
    for col in (
        "task",
        "method",
        "seed",
        "steps",
        "env_steps",
        "final_return",
        "best_return",
        "steps_per_second",
        "wall_seconds",
        "run",
    ):
        assert col in rows["long"]
    g = collect(tmp_path)
    by = {grp.method: grp for grp in g.groups}
    assert by["gail"].has_last100 and not by["uid-gail"].has_last100  # one uid-gail seed has 99
    md = (tmp_path / "out" / "table2.md").read_text()
    assert "†" in md and "the mean of the last 10" in md and "final policy" in md


# ----------------------------------------------------------------------------- figures


def test_figure1_with_two_shares_and_skipped_with_one(tmp_path: Path) -> None:
    one_to_three = [dict(SOURCES[0], transitions=1000)] + [dict(s, transitions=1000) for s in SOURCES[1:]]
    one_to_one = [dict(SOURCES[0], transitions=3000)] + [dict(s, transitions=1000) for s in SOURCES[1:]]
    for seed in range(2):
        make_run(
            tmp_path / "a", f"u{seed}", seed=seed, demos_name="1:3", sources=one_to_three, returns=flat(1000.0 + seed)
        )
        make_run(tmp_path / "a", f"g{seed}", method="gail", seed=seed, demos_name="1:3", sources=one_to_three)
    res = make_report([tmp_path / "a"], tmp_path / "r1")
    assert res["figure1"] is None and not (tmp_path / "r1" / "figure1.png").exists()
    assert any("figure 1 skipped" in n for n in res["notes"])
    for seed in range(2):
        make_run(tmp_path / "b", f"u{seed}", seed=seed, demos_name="1:1", sources=one_to_one, returns=flat(3000.0))
    data = figure1_data(collect([tmp_path / "a", tmp_path / "b"]))
    lines = data["HalfCheetah-v5"]
    assert [p["share"] for p in lines["uid-gail (alpha=0.7)"]] == [0.25, 0.5]
    assert lines["uid-gail (alpha=0.7)"][0]["mean"] == pytest.approx(1000.5)
    res = make_report([tmp_path / "a", tmp_path / "b"], tmp_path / "r2")
    assert res["figure1"] and (tmp_path / "r2" / "figure1.png").stat().st_size > 0
    assert "50.0%" in (tmp_path / "r2" / "figure1.md").read_text()


def test_figure3_accuracy_on_optimal_and_non_optimal_sources(tmp_path: Path) -> None:
    p = {"optimal": 0.9, "xi0.25": 0.3, "xi0.4": 0.2, "xi0.6": 0.1}
    for seed in range(2):
        make_run(tmp_path, f"u{seed}", seed=seed, p_demo=p)
    make_run(tmp_path, "bc", method="bc", seed=0)  # no verdicts: not in the figure
    data, _ = figure3_data(collect(tmp_path))
    entry = data[("HalfCheetah-v5", "D2")]["uid-gail"]
    assert np.allclose(entry["optimal"]["mean"], 0.9) and np.allclose(entry["non_optimal"]["mean"], 0.8)
    assert list(data[("HalfCheetah-v5", "D2")]) == ["uid-gail"]
    md = figure3_markdown(data)
    assert "| HalfCheetah-v5 | D2 | uid-gail | 2 | 0.90 +- 0.00 | 0.80 +- 0.00 |" in md
    res = make_report([tmp_path], tmp_path / "rep")
    assert res["figure3"] and "0.90 +- 0.00 | 0.80 +- 0.00" in (tmp_path / "rep" / "report.md").read_text()
    assert "0.90 +- 0.00" in (tmp_path / "rep" / "figure3.md").read_text()


def test_best_demonstrator_is_named_by_the_whole_files_returns(tmp_path: Path) -> None:
    """The authors' training set holds each file's first 1,000 transitions: on Walker2d D1 the best
    policy (4154 over its file) fell in its first episode (2076), so the training set's returns alone
    would name the wrong source optimal (Figure 3, normalised returns)."""
    sources = [
        {"name": "t3", "transitions": 1000, "mean_return": 3250.0, "file_mean_return": 3250.0},
        {"name": "t4", "transitions": 1000, "mean_return": 2076.0, "file_mean_return": 4154.0},
    ]
    make_run(tmp_path, "new", sources=sources, p_demo={"t3": 0.2, "t4": 0.7})
    old = [{k: v for k, v in d.items() if k != "file_mean_return"} for d in sources]
    make_run(tmp_path, "old", seed=1, sources=old, p_demo={"t3": 0.2, "t4": 0.7})
    new_run, old_run = sorted(collect(tmp_path).runs, key=lambda r: r.seed)
    assert new_run.optimal_source == "t4" and new_run.best_demo_return == 4154.0
    # a summary from before file_mean_return, whose file is gone: unknown, not the training set's numbers
    # (they would name t3, whose first 1,000 transitions are its best, the optimal source)
    assert old_run.optimal_source is None and old_run.best_demo_return is None and old_run.optimal_share is None
    data, _ = figure3_data(collect(tmp_path / "new"))
    entry = data[("HalfCheetah-v5", "D2")]["uid-gail"]
    assert np.allclose(entry["optimal"]["mean"], 0.7) and np.allclose(entry["non_optimal"]["mean"], 0.8)


def test_old_summary_gets_the_files_returns_when_the_file_makes_the_same_training_set(tmp_path: Path) -> None:
    from uidil.algorithms.run import demo_sources
    from uidil.data import Demonstrations, build_training_set, save

    rng = np.random.default_rng(0)
    n = 60  # per source: three 20-step episodes; the training set keeps the first 20 rows of each
    rewards = np.concatenate([np.full(n, 1.0), np.full(n, 5.0)])
    rewards[n : n + 20] = -5.0  # source b's first episode is bad (-100), its other two better than a's (100 vs 20)
    ends = np.zeros(2 * n, bool)
    ends[19::20] = True
    demos = Demonstrations(
        observations=rng.normal(size=(2 * n, 3)).astype(np.float32),
        actions=rng.normal(size=(2 * n, 2)).astype(np.float32),
        next_observations=rng.normal(size=(2 * n, 3)).astype(np.float32),
        next_known=np.ones(2 * n, bool),
        terminated=np.zeros(2 * n, bool),
        truncated=ends,
        rewards=rewards.astype(np.float32),
        source=np.repeat([0, 1], n),
        source_names=("a", "b"),
    )
    path = tmp_path / "set.h5"
    save(demos, path)
    full = demo_sources(build_training_set(demos, "authors", 20), demos)
    assert [s["mean_return"] for s in full] == [20.0, -100.0]
    old = [{k: v for k, v in d.items() if k != "file_mean_return"} for d in full]
    d = make_run(tmp_path / "runs", "old", sources=old)
    cfg = json.loads((d / "config.json").read_text())
    (d / "config.json").write_text(json.dumps({**cfg, "demos": str(path), "mixing": "authors", "per_source": 20}))
    run = collect(tmp_path / "runs").runs[0]
    assert [s["file_mean_return"] for s in run.demo_sources] == pytest.approx([20.0, 100.0 / 3])
    assert run.optimal_source == "b"
    # a file that no longer makes the recorded training set lends nothing
    (d / "summary.json").write_text(
        json.dumps(
            {**json.loads((d / "summary.json").read_text()), "demo_sources": [{**s, "transitions": 7} for s in old]}
        )
    )
    assert all("file_mean_return" not in s for s in collect(tmp_path / "runs").runs[0].demo_sources)


# ----------------------------------------------------------------------------- the whole report and the CLI


def test_report_files_unfinished_runs_and_iqm(tmp_path: Path) -> None:
    _pairs_fixture(tmp_path / "runs")
    running = make_run(tmp_path / "runs", "running", seed=9, finished=False)
    (running / "progress.json").write_text(json.dumps({"step": 40000, "steps": 1000000, "time": 0.0}))
    make_run(tmp_path / "runs", "odd-task", task="Pendulum-v1", seed=0)
    res = make_report([tmp_path / "runs"], tmp_path / "rep", title="test")
    out = tmp_path / "rep"
    for name in (
        "summary.csv",
        "table2.md",
        "table2.tex",
        "ttests.md",
        "ttests.tex",
        "iqm.md",
        "iqm.png",
        "report.md",
        "curves/HalfCheetah-v5-D2.png",
        "curves/Pendulum-v1-D2.png",
    ):
        assert (out / name).is_file(), name
    assert not list(out.rglob("*.tmp*"))  # atomic writes leave nothing behind
    readme = (out / "report.md").read_text()
    assert (
        "unfinished: `" in readme
        and "running` " in readme
        and "step 40,000 of 1,000,000" in readme
        and "](curves/HalfCheetah-v5-D2.png)" in readme
    )
    assert "| uid-gail | HalfCheetah-v5 | D2 | 3 (0, 1, 2) | 3 |" in readme
    assert res["unfinished"] == [str((tmp_path / "runs" / "running").resolve())] and res["runs"] == 11
    assert all("running" not in r for g in res["groups"] for r in g["runs"])
    iqm = {r["group"]: r for r in res["iqm"]}
    # normalised: (3000 - (-246)) / (5000 - (-246)) etc.; the IQM of 3 values cuts none
    want = np.mean([(v + 246.0) / 5246.0 for v in (3000.0, 3400.0, 3900.0)])
    assert iqm["uid-gail"]["iqm"] == pytest.approx(want)
    assert iqm["uid-gail"]["ci_low"] <= want <= iqm["uid-gail"]["ci_high"]
    assert any("Pendulum-v1" in n for n in res["notes"])  # no random-policy return: skipped with a note


def cli_app() -> typer.Typer:
    app = typer.Typer()
    app.command("report")(report_command)

    @app.command("other")
    def other() -> None:  # a second command, so that "report" is a subcommand as in uid
        pass

    return app


def test_cli_writes_the_report_and_fails_cleanly(tmp_path: Path) -> None:
    _pairs_fixture(tmp_path / "runs")
    runner = CliRunner()
    res = runner.invoke(cli_app(), ["report", str(tmp_path / "runs"), "--out", str(tmp_path / "rep"), "--title", "t"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "rep" / "table2.md").is_file() and (tmp_path / "rep" / "report.md").is_file()
    assert "uid-gail" in res.stdout and "3 " in res.stdout and "wrote" in res.stdout
    (tmp_path / "empty").mkdir()
    res = runner.invoke(cli_app(), ["report", str(tmp_path / "empty"), "--out", str(tmp_path / "rep2")])
    assert res.exit_code == 2 and res.stderr.startswith("error: no run folders")
    assert len(res.stderr.strip().splitlines()) == 1
    res = runner.invoke(cli_app(), ["report", str(tmp_path / "missing")])
    assert res.exit_code == 2 and "does not exist" in res.stderr


def test_legacy_functions(tmp_path: Path) -> None:
    _pairs_fixture(tmp_path)
    rows = collect_summaries(tmp_path)
    assert len(rows) == 10 and {"method", "final_return", "return_last100", "run"} <= set(rows[0])
    write_summary_csv(rows, tmp_path / "s.csv")
    assert (tmp_path / "s.csv").read_text().startswith("task,demos,method,seed")
    means = method_means(rows)
    assert means["wail"][0] == pytest.approx(1600.0) and means["wail"][2] == 2
    dirs = [Path(r["run"]) for r in rows]
    assert plot_learning_curves(dirs, tmp_path / "lc.png", title="x").is_file()
    assert plot_source_verdicts(dirs, tmp_path / "v.png") is None  # no verdicts logged


def test_a_pair_equal_as_printed_bolds_neither(tmp_path: Path) -> None:
    for method, v in (("uid-gail", -0.2), ("gail", -0.4)):  # both print as -0
        for seed in range(2):
            make_run(tmp_path, f"{method}-{seed}", method=method, seed=seed, returns=flat(v))
    t = table2(collect(tmp_path))
    cell = ("HalfCheetah-v5", "D2")
    assert not t.entries[("uid-gail", cell)].bold and not t.entries[("gail", cell)].bold


def test_fast_preset_runs_get_no_paper_numbers_beside_them(tmp_path: Path) -> None:
    for seed in range(2):
        make_run(tmp_path, f"gail-{seed}", method="gail", seed=seed, returns=flat(100.0))
        cfg = json.loads((tmp_path / f"gail-{seed}" / "config.json").read_text())
        (tmp_path / f"gail-{seed}" / "config.json").write_text(json.dumps({**cfg, "preset": "fast"}))
    t = table2(collect(tmp_path))
    assert t.entries[("gail", ("HalfCheetah-v5", "D2"))].paper is None


def test_fair_play_reads_vilds_reference_numbers_from_its_readme():
    """results/fair-play/compare.py takes VILD's numbers from ../shared/data/vild/README.md, never from its own
    text: the parsed table has every cell and column of the file."""
    import importlib.util

    here = Path(__file__).resolve().parents[1]
    readme = here.parent / "shared" / "data" / "vild" / "README.md"
    if not readme.is_file():
        pytest.skip("../shared/data/vild is not here")
    spec = importlib.util.spec_from_file_location("fair_play_compare", here / "results" / "fair-play" / "compare.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    refs = mod.vild_references(readme)
    assert set(refs) == {(t, f"VILD-{n}") for t in ("HalfCheetah-v5", "Walker2d-v5") for n in ("normal", "SDNTN")}
    text = readme.read_text()
    part = text[text.index("## Reference numbers") :].splitlines()
    row = next(ln for ln in part if ln.startswith("| Walker2d SDNTN |"))
    assert [f"{v:g}" for v in refs[("Walker2d-v5", "VILD-SDNTN")].values()] == [c.strip() for c in row.split("|")[2:-1]]
    assert mod.vild_references(here / "README.md") == {}  # a file without the table gives nothing, not a guess


def test_report_console_says_how_many_evaluations_its_final_return_averages(tmp_path: Path) -> None:
    from uidil.cli import app

    make_run(tmp_path / "runs", "a", seed=0, returns=[1.0, 2.0])  # two evaluations: final_return averages both
    res = CliRunner().invoke(
        app, ["report", str(tmp_path / "runs"), "--out", str(tmp_path / "out")], env={"COLUMNS": "250"}
    )
    assert res.exit_code == 0, res.output
    assert "last 2 evaluations" in res.output and "last 10 evaluations" not in res.output
