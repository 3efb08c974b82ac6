"""What the library promises a user who loads files from someone else (docs/reliability.md): no file it loads runs
code. Each entry point that loads a policy, checkpoint or expert gets a real file of its kind with one extra pickled
object whose unpickling would run a shell command; the command must never run and the refusal is one line."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
import torch
from typer.testing import CliRunner

from uidil.cli import app
from uidil.errors import UidError

runner = CliRunner()


class Payload:
    """Unpickling this calls ``os.system("touch MARKER")``: what a malicious checkpoint would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def poison(file: Path, marker: Path) -> None:
    """Add the payload to a (trusted, test-made) torch file of uidil's."""
    state = torch.load(file, weights_only=False)  # the test's own file
    state["note"] = Payload(marker)
    torch.save(state, file)


@pytest.fixture(scope="module")
def gail_run(d2_demos, tmp_path_factory) -> Path:
    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig

    out = tmp_path_factory.mktemp("hostile") / "gail"
    train_run(TrainConfig.from_preset("fast", method="gail", demos=str(d2_demos), out=str(out)), progress=False)
    assert (out / "checkpoints" / "latest.pt").exists() and (out / "checkpoints" / "best.pt").exists()
    return out


def _run_copy(gail_run: Path, tmp_path: Path) -> Path:
    run = tmp_path / "run"
    shutil.copytree(gail_run, run)
    return run


def _cli(*args: object) -> tuple[int, str]:
    res = runner.invoke(app, [str(a) for a in args])
    return res.exit_code, res.output


def _eval_latest(run: Path, tmp: Path, marker: Path):
    poison(run / "checkpoints" / "latest.pt", marker)
    return _cli("eval", run, "--episodes", "1")


def _eval_best(run: Path, tmp: Path, marker: Path):
    poison(run / "checkpoints" / "best.pt", marker)
    return _cli("eval", run, "--checkpoint", "best", "--episodes", "1")


def _api_run(run: Path, tmp: Path, marker: Path):
    import uidil

    poison(run / "checkpoints" / "latest.pt", marker)
    uidil.load_policy(run)


def _api_policy_file(run: Path, tmp: Path, marker: Path):
    import uidil

    file = uidil.load_policy(run).save(tmp / "policy.pt")
    poison(file, marker)
    uidil.load_policy(file)


def _resume(run: Path, tmp: Path, marker: Path):
    poison(run / "checkpoints" / "latest.pt", marker)
    return _cli("train", "--out", run, "--resume", "--steps", "4000", "--quiet")


def _score_by_discriminator(run: Path, tmp: Path, marker: Path):
    poison(run / "checkpoints" / "latest.pt", marker)
    demos = json.loads((run / "config.json").read_text())["demos"]
    return _cli("demos", "score", demos, "--by", "discriminator", "--run", run, "--out", tmp / "scored.h5")


def _collect(run: Path, tmp: Path, marker: Path):
    from uidil.api import load_policy
    from uidil.experts import write_expert_folder

    policy = load_policy(run).networks[0]
    expert = tmp / "expert"
    write_expert_folder(expert, "HalfCheetah-v5", [(policy, 1000, 0.0), (policy, 2000, 1.0)])
    final = json.loads((expert / "expert.json").read_text())["final"]
    poison(expert / final, marker)
    return _cli("demos", "collect", expert, "--kind", "d2", "--out", tmp / "d2.h5", "--transitions", "100")


ENTRY_POINTS = {
    "uid eval RUN": _eval_latest,
    "uid eval RUN --checkpoint best": _eval_best,
    "uidil.load_policy(RUN)": _api_run,
    "uidil.load_policy(POLICY.pt)": _api_policy_file,
    "uid train --resume": _resume,
    "uid demos score --by discriminator --run RUN": _score_by_discriminator,
    "uid demos collect EXPERT": _collect,
}


@pytest.mark.parametrize("entry", list(ENTRY_POINTS))
def test_a_loaded_file_never_runs_code(gail_run, tmp_path, entry):
    marker = tmp_path / "MARKER"
    run = _run_copy(gail_run, tmp_path)
    try:
        result = ENTRY_POINTS[entry](run, tmp_path, marker)
    except UidError as exc:  # the Python API
        message = str(exc)
    else:
        code, message = result
        assert code == 2, message
    assert not marker.exists(), f"{entry} ran the file's code"
    text = " ".join(message.split())
    assert "refused to load" in text and "system" in text and "nothing in it was executed" in text, message
    assert "Traceback" not in message


def test_a_checkpoint_whose_policy_is_not_weights_is_refused_in_one_line(gail_run, tmp_path):
    import uidil

    run = _run_copy(gail_run, tmp_path)
    file = run / "checkpoints" / "latest.pt"
    state = torch.load(file, weights_only=False)
    state["policy"] = [1, 2, 3]
    torch.save(state, file)
    with pytest.raises(UidError, match="policy entry is a list"):
        uidil.load_policy(run)


def test_the_files_uidil_writes_load_without_any_pickled_object(gail_run, tmp_path):
    """Checkpoints (an online run's holds NumPy RNG and environment state) and saved policies load under the
    restricted loader, so refusing pickled objects costs a user nothing."""
    import uidil
    from uidil.fileio import load_torch_data

    for f in (gail_run / "checkpoints").glob("*.pt"):
        assert isinstance(load_torch_data(f), dict)
    file = uidil.load_policy(gail_run).save(tmp_path / "p.pt")
    assert load_torch_data(file)["format"]
    assert uidil.load_policy(file).act_dim == 6


# ----------------------------------------------------------------------------- a folder is a run folder only when uidil made it


def _user_folder(tmp_path: Path) -> Path:
    """A folder of someone's own files that look like a run's."""
    d = tmp_path / "mine"
    (d / "tb").mkdir(parents=True)
    (d / "tb" / "events").write_text("user's")
    (d / "summary.json").write_text('{"mine": 1}')
    (d / "metrics.jsonl").write_text('{"step": 1}\n')
    return d


def _snapshot(d: Path) -> dict[str, str]:
    return {str(p.relative_to(d)): p.read_text() for p in sorted(d.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("extra", [[], ["--overwrite"]])
def test_train_never_writes_into_a_folder_uidil_did_not_make(d2_demos, tmp_path, extra):
    d = _user_folder(tmp_path)
    (d / "config.json").write_text('{"name": "my project"}')  # a config.json that is not uidil's
    before = _snapshot(d)
    code, out = _cli("train", "--demos", d2_demos, "--preset", "fast", "--out", d, "--quiet", *extra)
    assert code == 2 and "did not write" in out, out
    assert _snapshot(d) == before


def test_the_root_folder_is_never_a_run_folder():
    from uidil.runs import RunDir

    with pytest.raises(UidError, match="did not write"):
        RunDir(Path("/")).check_new(overwrite=True)


def test_a_sweep_never_takes_over_a_folder_uidil_did_not_make(tmp_path, d2_demos):
    d = tmp_path / "s"
    d.mkdir()
    (d / "sweep.json").write_text('{"my": "plan"}')
    spec = tmp_path / "spec.toml"
    spec.write_text(f'tasks = ["HalfCheetah-v5"]\nmethods = ["bc"]\nseeds = [0]\n[demo_sets.D]\npath = "{d2_demos}"\n')
    code, out = _cli("sweep", spec, "--out", d, "--preset", "fast")
    assert code == 2 and "did not write" in out, out
    assert (d / "sweep.json").read_text() == '{"my": "plan"}' and sorted(p.name for p in d.iterdir()) == ["sweep.json"]


def test_runs_of_earlier_versions_without_a_marker_still_resume_and_overwrite(gail_run, tmp_path, d2_demos):
    from uidil.runs import RUN_MARKER

    run = _run_copy(gail_run, tmp_path)
    (run / RUN_MARKER).unlink()  # as written before the marker existed: its config.json is uidil's
    code, out = _cli("train", "--out", run, "--resume", "--steps", "4000", "--quiet")
    assert code == 0, out
    code, out = _cli("train", "--demos", d2_demos, "--preset", "fast", "--out", run, "--quiet", "--overwrite")
    assert code == 0, out
    assert (run / RUN_MARKER).is_file()


def test_a_failed_start_in_an_empty_folder_leaves_it_empty(tmp_path, d2_demos):
    d = tmp_path / "empty"
    d.mkdir()
    code, out = _cli("train", "--demos", d2_demos, "--preset", "fast", "--out", d, "--alpha", "7", "--quiet")
    assert code == 2
    assert list(d.iterdir()) == []


# ----------------------------------------------------------------------------- uid report --keep-runs never removes what it reports


def _fake_run(d: Path, ret: float) -> None:
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"method": "bc", "task": "HalfCheetah-v5"}))
    (d / "summary.json").write_text(json.dumps({"final_return": ret}))
    (d / "metrics.jsonl").write_text(json.dumps({"step": 1, "eval/return_mean": ret}) + "\n")


def _archived(archive: Path) -> list[str]:
    import tarfile

    with tarfile.open(archive) as t:
        return sorted(m.name for m in t.getmembers() if m.isfile())


def test_keep_runs_from_the_folder_holding_runs_keeps_every_file(gail_run, tmp_path, monkeypatch):
    from uidil.reports.cli import copy_run_files

    monkeypatch.setenv("UIDIL_CACHE", str(tmp_path / "cache"))
    runs = tmp_path / "runs"
    shutil.copytree(gail_run, runs / "gail" / "seed0")  # checkpoints, tb/, metrics: a real run
    (runs / "notes.txt").write_text("mine")
    before = {str(p.relative_to(runs)): p.read_bytes() for p in runs.rglob("*") if p.is_file()}
    kept, _ = copy_run_files([runs], tmp_path / "runs")  # `uid report runs --out . --keep-runs`
    assert kept == 1
    assert {str(p.relative_to(runs)): p.read_bytes() for p in runs.rglob("*") if p.is_file()} == before
    assert "runs/gail/seed0/summary.json" in _archived(tmp_path / "runs.tar.xz")


def test_keep_runs_follows_no_link(tmp_path, monkeypatch):
    from uidil.reports.cli import copy_run_files

    monkeypatch.setenv("UIDIL_CACHE", str(tmp_path / "cache"))
    root = tmp_path / "sweep"
    _fake_run(root / "a" / "seed0", 1.0)
    _fake_run(tmp_path / "elsewhere" / "seed0", 2.0)
    (root / "linked").symlink_to(tmp_path / "elsewhere")  # a linked run folder
    _fake_run(root / "b" / "seed0", 3.0)
    (root / "b" / "seed0" / "summary.json").unlink()
    (root / "b" / "seed0" / "summary.json").symlink_to("/etc/hostname")  # a linked file
    copy_run_files([root], tmp_path / "out" / "runs")
    names = _archived(tmp_path / "out" / "runs.tar.xz")
    assert "runs/a/seed0/summary.json" in names
    assert not any("linked" in n or n.startswith("runs/b/") for n in names), names


def test_keep_runs_gives_every_run_of_several_roots_its_own_path(tmp_path, monkeypatch):
    """Issue 37: a root named D2-realigned holding bc-select/seed0 and one named D2-realigned/bc-select holding
    seed0 (taken one level deeper because a third root is also named bc-select) used to share an archive path."""
    from uidil.reports.cli import copy_run_files

    monkeypatch.setenv("UIDIL_CACHE", str(tmp_path / "cache"))
    r1 = tmp_path / "x" / "HalfCheetah-v5" / "D2-realigned"
    r2 = tmp_path / "y" / "Walker2d-v5" / "D2-realigned" / "bc-select"
    r3 = tmp_path / "z" / "bc-select"
    _fake_run(r1 / "bc-select" / "seed0", 1.0)
    _fake_run(r2 / "seed0", 2.0)
    _fake_run(r3 / "seed0", 3.0)
    assert copy_run_files([r1, r2, r3], tmp_path / "out" / "runs") == (3, 0)
    summaries = [n for n in _archived(tmp_path / "out" / "runs.tar.xz") if n.endswith("summary.json")]
    assert len(summaries) == 3, summaries


def test_keep_runs_reading_its_own_archive_keeps_each_run_once(tmp_path, monkeypatch):
    """`uid report SWEEP OUT/runs --out OUT --keep-runs` (this session's sweep and the earlier sessions' kept runs, as
    results/fair-play/report.sh does) used to stage the archive's own runs again under a root name, nesting a copy
    of the whole archive one folder deeper at every report (results/fair-play held 8 copies)."""
    from uidil.reports.cli import copy_run_files
    from uidil.runs import open_runs

    monkeypatch.setenv("UIDIL_CACHE", str(tmp_path / "cache"))
    sweep, out = tmp_path / "sweep", tmp_path / "out"
    _fake_run(sweep / "a" / "seed0", 1.0)
    copy_run_files([sweep], out / "runs")
    _fake_run(sweep / "b" / "seed0", 2.0)
    want = [f"runs/{r}/seed0/{f}" for r in "ab" for f in ("config.json", "metrics.jsonl", "summary.json")]
    for _ in range(2):  # the same report twice: the archive is the same
        copy_run_files([sweep, open_runs(out / "runs")], out / "runs")
        assert _archived(out / "runs.tar.xz") == want
    shutil.rmtree(sweep)  # a new session: the sweep folder is gone, its runs stay kept
    _fake_run(sweep / "c" / "seed0", 3.0)
    copy_run_files([sweep, open_runs(out / "runs")], out / "runs")
    assert [n for n in _archived(out / "runs.tar.xz") if n.endswith("summary.json")] == [
        f"runs/{r}/seed0/summary.json" for r in "abc"
    ]


# ----------------------------------------------------------------------------- silently wrong results, the API's own errors


def test_an_edited_config_task_is_refused_by_eval(gail_run, tmp_path):
    run = _run_copy(gail_run, tmp_path)
    cfg = json.loads((run / "config.json").read_text())
    cfg["task"] = "Walker2d-v5"  # the same sizes as HalfCheetah-v5
    (run / "config.json").write_text(json.dumps(cfg))
    code, out = _cli("eval", run, "--episodes", "1")
    assert code == 2 and "made on 'HalfCheetah-v5'" in " ".join(out.split()), out


def test_a_preset_in_a_python_config_is_applied_and_an_unknown_one_refused(d2_demos, tmp_path):
    import uidil
    from uidil.config import TrainConfig

    summary = uidil.train(TrainConfig(preset="fast", method="bc", demos=str(d2_demos), out=str(tmp_path / "r")))
    assert summary["settings"]["bc_steps"] == TrainConfig.from_preset("fast").bc_steps != TrainConfig().bc_steps
    with pytest.raises(UidError, match="unknown preset 'turbo'"):
        uidil.train(TrainConfig(preset="turbo", method="bc", demos=str(d2_demos), out=str(tmp_path / "t")))
    assert not (tmp_path / "t").exists()


@pytest.mark.parametrize(
    "call, message",
    [
        ("mean_action(np.zeros((2, 5)))", "size 17"),
        ("predict(np.zeros(17) + 1j)", "complex"),
        ("load_policy(None)", "takes a run folder"),
        ("load_policy(5)", "takes a run folder"),
        ("load_demonstrations(None)", "takes a file path"),
        ("train(TrainConfig(task=None, out=str(tmp)))", "config.task must be"),
        ("history_predict(np.zeros((2, 17)), episode_start=[True, False, True])", "episode_start must be"),
    ],
)
def test_the_api_raises_the_librarys_own_error(gail_run, d2_demos, tmp_path, call, message):
    import numpy as np

    import uidil
    from uidil.config import TrainConfig

    policy = uidil.load_policy(gail_run)
    if "history" in call:
        cfg = TrainConfig.from_preset("fast", method="bc", bc_history=1, demos=str(d2_demos), out=str(tmp_path / "h"))
        history = uidil.load_policy(uidil.train(cfg)["run_dir"])
        assert history.history == 1
    else:
        history = policy
    scope = {
        "np": np,
        "tmp": tmp_path / "x",
        "TrainConfig": TrainConfig,
        "mean_action": policy.mean_action,
        "predict": policy.predict,
        "history_predict": history.predict,
        "load_policy": uidil.load_policy,
        "load_demonstrations": uidil.load_demonstrations,
        "train": uidil.train,
    }
    with pytest.raises(UidError, match=message):
        eval(call, scope)  # noqa: S307 - the test's own expressions


def _spec(tmp_path: Path, sets: str, demos: list[str], name: str = "spec.toml") -> Path:
    spec = tmp_path / name
    listed = ", ".join(f'"{d}"' for d in demos)
    spec.write_text(
        f'tasks = ["HalfCheetah-v5"]\nmethods = ["bc"]\nseeds = [0]\ndemos = [{listed}]\nsteps = 2000\n{sets}'
    )
    return spec


def test_a_sweep_refuses_a_demonstration_file_made_from_another_definition(tmp_path, d2_files):
    """Issue 37: a changed demo set (same name, another path) used to reuse the stale demos/<set>-<task>.h5."""
    four = tmp_path / "four"
    four.mkdir()
    for f in d2_files:
        (four / f.name).symlink_to(f)
    three = tmp_path / "three"
    three.mkdir()
    for f in d2_files[:3]:
        (three / f.name).symlink_to(f)
    out = tmp_path / "s"
    spec = _spec(tmp_path, f'[demo_sets.D]\npath = "{four}"\n', ["D"])
    code, text = _cli("sweep", spec, "--out", out, "--preset", "fast")
    assert code == 0, text
    stamp = (out / "demos" / "D-HalfCheetah-v5.h5").read_bytes()
    spec = _spec(tmp_path, f'[demo_sets.D]\npath = "{three}"\n', ["D"])
    code, text = _cli("sweep", spec, "--out", out, "--preset", "fast", "--seeds", "0")
    assert code == 2 and "changed since this sweep made" in " ".join(text.split()), text
    assert (out / "demos" / "D-HalfCheetah-v5.h5").read_bytes() == stamp


@pytest.mark.parametrize(
    "names, message",
    [
        (["one-set", "one:set"], "would share the folder"),
        (["."], "cannot name a folder"),
        ([".."], "cannot name"),
        ([""], "cannot name"),
    ],
)
def test_demonstration_set_names_that_would_share_or_escape_a_folder_are_refused(tmp_path, d2_demos, names, message):
    sets = "".join(f'[demo_sets."{n}"]\npath = "{d2_demos}"\n' for n in names)
    code, text = _cli("sweep", _spec(tmp_path, sets, names), "--out", tmp_path / "s", "--preset", "fast")
    assert code == 2 and message in " ".join(text.split()), text
    assert not (tmp_path / "s").exists()


def test_import_into_a_folder_is_refused_before_reading_anything(tmp_path, d2_files):
    d = tmp_path / "folder"
    d.mkdir()
    code, text = _cli("demos", "import", d2_files[0], "--task", "HalfCheetah-v5", "--out", d, "--overwrite")
    assert code == 2 and "is a folder" in text and list(d.iterdir()) == []


def test_t_rex_on_one_demonstrator_says_what_to_do_on_the_command_line(d2_demos, tmp_path):
    from uidil.data import load, save

    demos = load(d2_demos)
    one = demos.select(demos.source == 0)
    save(one, tmp_path / "one.h5")
    code, text = _cli(
        "train", "--method", "t-rex", "--demos", tmp_path / "one.h5", "--preset", "fast", "--out", tmp_path / "r"
    )
    text = " ".join(text.split())
    assert code == 2 and "uid demos import FILE1 FILE2" in text and "by='episode'" not in text, text


def test_a_sweep_never_retrains_a_run_another_driver_finished(tmp_path, d2_demos):
    """Two drivers on one --out: a run the other finished after this driver made its queue is not trained again."""
    from uidil.experiments.spec import load_spec
    from uidil.experiments.sweep import run_sweep

    spec = tmp_path / "spec.toml"
    spec.write_text(
        f'tasks = ["HalfCheetah-v5"]\nmethods = ["bc"]\nseeds = [0, 1]\n[demo_sets.D]\npath = "{d2_demos}"\n'
    )
    plan = load_spec(spec, preset="fast")
    out = tmp_path / "s"
    submitted: list[str] = []

    class OtherDriverFinishes:
        workers = 1

        def submit(self, root: Path, name: str) -> str:
            submitted.append(name)
            for r in plan.runs:  # meanwhile the other driver finishes every other run
                if r.name != name:
                    (root / r.name).mkdir(parents=True, exist_ok=True)
                    (root / r.name / "summary.json").write_text(json.dumps({"steps": 10**9, "final_return": 0.0}))
            (root / name).mkdir(parents=True, exist_ok=True)
            (root / name / "summary.json").write_text(json.dumps({"steps": 10**9, "final_return": 1.0}))
            return name

        def poll(self, handle: str) -> tuple[bool, str | None]:
            return True, None

        def close(self) -> None:
            pass

    states = run_sweep(plan, out, OtherDriverFinishes(), poll_seconds=0.0)
    assert len(submitted) == 1 and all(s.state == "done" for s in states)


def test_fetch_refuses_a_mirror_file_of_the_wrong_size_without_reading_it(tmp_path):
    from uidil.data.fetch import UID_OFFICIAL

    first = next(iter(UID_OFFICIAL))
    huge = tmp_path / "mirror" / first
    huge.parent.mkdir(parents=True)
    with open(huge, "wb") as f:
        f.truncate(1 << 34)  # 16 GiB, sparse: reading it whole would take minutes and fill the disk
    code, text = _cli(
        "demos", "fetch", "uid-official", "--out", tmp_path / "got", "--base-url", (tmp_path / "mirror").as_uri() + "/"
    )
    assert code == 2 and "not the published file" in text and "announced" in text, text
    assert not list((tmp_path / "got").rglob("*.part")) and not (tmp_path / "got" / first).exists()


def test_every_policy_and_checkpoint_committed_under_results_loads_without_pickles():
    """Files written by earlier versions (the 43 .pt files kept under results/, 2026-12-13 onwards) load under the
    restricted loader: refusing pickled objects breaks none of them."""
    from uidil.fileio import load_torch_data

    files = sorted((Path(__file__).resolve().parents[1] / "results").rglob("*.pt"))
    assert files, "results/ holds no .pt file"
    for f in files:
        assert isinstance(load_torch_data(f), dict), f
