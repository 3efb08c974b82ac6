"""Inputs that used to crash with a Python traceback (issue 37 item 5): each gets one ``error:`` line (exit code 2,
or a UidError from Python) saying what is wrong, or, for one corrupt run among good ones in ``uid report`` or
``--reuse``, a warning naming it while the rest goes on; and nothing is written."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner

from test_reports import make_run
from uidil.cli import app
from uidil.config import TrainConfig
from uidil.envs.toy import TASK_ID, scripted_demos
from uidil.errors import UidError

runner = CliRunner()


def _cli(*args: object) -> tuple[int, str]:
    res = runner.invoke(app, [str(a) for a in args])
    return res.exit_code, res.output


def _files(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _one_error_line(code: int, out: str, *words: str) -> None:
    assert code == 2, out
    assert "Traceback" not in out, out
    assert out.startswith("error: ") and out.count("error: ") == 1, out
    flat = " ".join(out.split())
    for w in words:
        assert w in flat, out


@pytest.fixture
def toy_file(tmp_path: Path) -> Path:
    from uidil.data import Demonstrations, save

    demos = Demonstrations.concatenate(
        [scripted_demos(2, 0.0, seed=1, name="expert"), scripted_demos(2, 1.0, seed=2, name="noisy")]
    )
    return save(demos, tmp_path / "toy.h5")


# ----------------------------------------------------------------------------- 1. uid demos mix --ratio


@pytest.mark.parametrize("ratio", ["1e-9", "1e-300", "5e-324"])
def test_a_ratio_too_small_for_any_transition_is_one_error_line(toy_file: Path, tmp_path: Path, ratio: str) -> None:
    from uidil.data import load
    from uidil.data.mixing import ratio_mix

    before = sorted(p.name for p in tmp_path.iterdir())
    code, out = _cli("demos", "mix", toy_file, "--out", tmp_path / "mixed.h5", "--optimal", "expert", "--ratio", ratio)
    _one_error_line(code, out, "smallest ratio", "0.001")
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no mixed.h5
    with pytest.raises(UidError, match="smallest ratio"):
        ratio_mix(load(toy_file), "expert", float(ratio))


# ----------------------------------------------------------------------------- 2. uid report


def _set(name: str, value: object) -> Callable[[Path], None]:
    def corrupt(run: Path) -> None:
        summary = json.loads((run / "summary.json").read_text())
        (run / "summary.json").write_text(json.dumps({**summary, name: value}))

    return corrupt


def _write(name: str, data: bytes) -> Callable[[Path], None]:
    return lambda run: (run / name).write_bytes(data)


ROW = json.dumps({"step": 5000, "eval/return_mean": 1.0}) + "\n"
CORRUPT_RUNS = {
    "metrics not UTF-8": (_write("metrics.jsonl", b'{"step": 5000, "eval/return_mean": \xff\xfe}\n'), "UTF-8"),
    "summary not UTF-8": (_write("summary.json", b'{"final_return": "\xff"}'), "UTF-8"),
    "final_return a string": (_set("final_return", "abc"), "final_return is 'abc', not a number"),
    "summary a list": (_write("summary.json", b"[1, 2]"), "summary.json is corrupt: it holds a list"),
    "demo_sources not objects": (_set("demo_sources", [1, 2]), "demo_sources is not a list of objects"),
    "a metrics row a list": (_write("metrics.jsonl", (ROW + "[1, 2]\n").encode()), "line 2 is not a metrics row"),
    "a step a string": (
        _write("metrics.jsonl", (ROW + json.dumps({"step": "x", "eval/return_mean": 2.0}) + "\n").encode()),
        "its step is 'x', not a number",
    ),
    "a return a string": (
        _write("metrics.jsonl", (ROW + json.dumps({"step": 6000, "eval/return_mean": "abc"}) + "\n").encode()),
        "row 2's eval/return_mean is 'abc', not a number",
    ),
    "config a list": (_write("config.json", b"[1, 2]"), "config.json is corrupt: it holds a list"),
}


@pytest.mark.parametrize("case", list(CORRUPT_RUNS))
def test_a_corrupt_run_among_good_ones_is_left_out_of_the_report_with_a_warning(tmp_path: Path, case: str) -> None:
    corrupt, why = CORRUPT_RUNS[case]
    root = tmp_path / "runs"
    for seed in (0, 1):
        make_run(root, f"seed{seed}", seed=seed)
    bad = make_run(root, "seed2", seed=2)
    corrupt(bad)
    before = _files(root)
    code, out = _cli("report", root, "--out", tmp_path / "report")
    assert code == 0 and "Traceback" not in out, out
    squashed = "".join(out.split())  # the console wraps lines, even inside a path
    assert f"warning:{bad}isleftout:" in squashed and "".join(why.split()) in squashed, out
    rows = (tmp_path / "report" / "summary.csv").read_text().splitlines()[1:]
    assert len(rows) == 2 and not any(str(bad) in r for r in rows)  # the good runs, and only them
    assert why in (tmp_path / "report" / "report.md").read_text()
    assert _files(root) == before  # the runs are only read


@pytest.mark.parametrize("case", ["a file", "under a file", "cannot be made (/proc)"])
def test_a_report_out_that_is_no_folder_is_one_error_line(tmp_path: Path, case: str) -> None:
    make_run(tmp_path / "runs", "seed0")
    (tmp_path / "report.md").write_text("mine")
    out = {
        "a file": tmp_path / "report.md",
        "under a file": tmp_path / "report.md" / "report",
        "cannot be made (/proc)": Path("/proc/uidil-x/report"),
    }[case]
    before = _files(tmp_path)
    code, text = _cli("report", tmp_path / "runs", "--out", out)
    _one_error_line(code, text, str(out), "--out")
    assert _files(tmp_path) == before and not Path("/proc/uidil-x").exists()


# ----------------------------------------------------------------------------- 3. uid sweep --reuse


REUSE_CORRUPTIONS = {
    "not JSON": b"{not json",
    "not UTF-8": b'{"steps": 10, "x": "\xff"}',
    "a list": b"[1, 2]",
    "steps a string": json.dumps({"steps": "lots", "final_return": 1.0}).encode(),
    "final_return a string": json.dumps({"steps": 10**9, "final_return": "abc"}).encode(),
    "demo_sources not a list": json.dumps({"steps": 10**9, "final_return": 1.0, "demo_sources": "x"}).encode(),
}


@pytest.mark.parametrize("case", list(REUSE_CORRUPTIONS))
def test_a_kept_run_with_a_corrupt_summary_is_not_reused(tmp_path: Path, case: str) -> None:
    from uidil.experiments.sweep import reuse_runs

    name = "bc/seed0"
    root, kept = tmp_path / "sweep", tmp_path / "kept"
    root.mkdir()
    cfg = TrainConfig(method="bc", task=TASK_ID, out=str(root / name))
    (kept / name).mkdir(parents=True)
    (kept / name / "config.json").write_text(cfg.to_json())
    (kept / name / "metrics.jsonl").write_text(ROW)
    (kept / name / "summary.json").write_bytes(REUSE_CORRUPTIONS[case])
    before = _files(kept)
    found = reuse_runs(root, {name: cfg}, [kept])
    taken, how = found[name]
    assert not taken and how.startswith(f"not taken from {kept}: ") and "summary.json is corrupt" in how, how
    assert list(root.iterdir()) == [] and _files(kept) == before  # nothing copied, nothing left half-made


# ----------------------------------------------------------------------------- 4. uid eval / --resume, corrupt config


@pytest.fixture(scope="module")
def bc_run(d2_demos: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from uidil.algorithms.run import train_run

    out = tmp_path_factory.mktemp("crashes") / "bc"
    train_run(TrainConfig.from_preset("fast", method="bc", demos=str(d2_demos), out=str(out)), progress=False)
    return out


def _edited(cfg: dict, **changes: object) -> bytes:
    return json.dumps({**cfg, **changes}).encode()


CONFIG_CORRUPTIONS: dict[str, tuple[Callable[[dict], bytes], str]] = {
    "an unknown key": (lambda c: _edited(c, abc=1), "'abc' is no setting of uidil"),
    "task a number": (lambda c: _edited(c, task=5), "task must be a string, got 5"),
    "a list": (lambda c: b"[1, 2]", "it holds a list, not an object of settings"),
    "not UTF-8": (lambda c: b'{"method": "bc\xff"}', "it is not UTF-8 text"),
    "steps a string": (lambda c: _edited(c, steps="lots"), "steps must be an integer, got 'lots'"),
}
COMMANDS = {
    "eval": lambda run: ("eval", run, "--episodes", "1"),
    "train --resume": lambda run: ("train", "--out", run, "--resume"),
}


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("case", list(CONFIG_CORRUPTIONS))
def test_a_corrupt_config_is_one_error_line_from_eval_resume_and_python(
    bc_run: Path, tmp_path: Path, case: str, command: str
) -> None:
    import uidil
    from uidil.runs import RunDir

    run = tmp_path / "run"
    shutil.copytree(bc_run, run)
    corrupt, why = CONFIG_CORRUPTIONS[case]
    (run / "config.json").write_bytes(corrupt(json.loads((bc_run / "config.json").read_text())))
    before = _files(run)
    code, out = _cli(*COMMANDS[command](run))
    _one_error_line(code, out, f"{run / 'config.json'} is not a uidil run configuration: {why}")
    for call in (lambda: RunDir(run).read_config(), lambda: uidil.load_policy(run)):
        with pytest.raises(UidError, match="is not a uidil run configuration"):
            call()
    assert _files(run) == before


# ----------------------------------------------------------------------------- 5. uid train --out, a name too long


@pytest.mark.parametrize(
    "out",
    ["x" * 300, "x" * 256 + "/run", "new/" + "é" * 128],  # the last: 256 bytes, under a folder not there yet
)
def test_an_out_name_longer_than_the_file_system_allows_is_one_error_line(
    toy_file: Path, tmp_path: Path, out: str
) -> None:
    before = _files(tmp_path)
    code, text = _cli("train", "--method", "bc", "--demos", toy_file, "--preset", "fast", "--out", tmp_path / out)
    _one_error_line(code, text, "bytes long, more than the 255 a file name may have", "choose a shorter --out")
    assert _files(tmp_path) == before and sorted(p.name for p in tmp_path.iterdir()) == ["toy.h5"]


def test_keep_runs_skips_a_run_whose_metrics_are_not_utf8(tmp_path, monkeypatch):
    from uidil.reports.cli import copy_run_files

    monkeypatch.setenv("UIDIL_CACHE", str(tmp_path / "cache"))
    for name, metrics in (("good", b'{"step": 1, "eval/return_mean": 1.0}\n'), ("bad", b"\xff\xfe\x00bad")):
        d = tmp_path / "runs" / name / "seed0"
        d.mkdir(parents=True)
        (d / "config.json").write_text('{"method": "bc", "task": "HalfCheetah-v5"}')
        (d / "summary.json").write_text('{"final_return": 1.0}')
        (d / "metrics.jsonl").write_bytes(metrics)
    assert copy_run_files([tmp_path / "runs"], tmp_path / "out" / "runs") == (1, 1)


def test_eval_of_a_name_too_long_is_one_error_line(tmp_path):
    from typer.testing import CliRunner

    from uidil.cli import app

    res = CliRunner().invoke(app, ["eval", str(tmp_path / ("x" * 300))])
    assert res.exit_code == 2 and "Traceback" not in res.output and "cannot read" in res.output, res.output
