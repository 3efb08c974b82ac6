"""The README's shell examples run as written (issue 40).

Every command of every ```bash block of the README has a rule here: run as written, run with the fast preset in
place of its budget (a command that trains for hours), or not run, with the reason and the test that covers it
instead. ``test_every_readme_command_has_a_rule`` fails when the README gains a command without one, and
``test_every_uid_command_of_the_readme_parses`` checks each ``uid`` line's options and values against the CLI
itself (a renamed flag or a typo fails here, in a second, without running anything). The slow test runs them
all, in order, in a scratch folder laid out like a checkout beside ``../shared``. (The README's Python examples
run in ``tests/test_api.py`` and ``tests/test_export.py``.)
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SHARED = ROOT.parent / "shared"


@dataclass(frozen=True)
class Command:
    line: int  # the README line its block starts at
    text: str  # one command, continuation lines joined, comments removed


def readme_commands(text: str | None = None) -> list[Command]:
    """Every command of the README's ```bash blocks, in order."""
    text = README.read_text() if text is None else text
    out: list[Command] = []
    for m in re.finditer(r"```bash\n(.*?)```", text, re.S):
        start = text[: m.start()].count("\n") + 1
        current = ""
        for raw in m.group(1).split("\n"):
            line = "" if raw.lstrip().startswith("#") else re.sub(r"\s+#.*$", "", raw).rstrip()
            if line.endswith("\\"):
                current += line[:-1] + " "
                continue
            current += line
            if current.strip():
                out.append(Command(start, " ".join(current.split())))
            current = ""
    return out


# What the test does with each command (matched by prefix, first match wins): "run" as written; "fast": the
# budget options dropped and the fast preset given (the command's meaning kept: same method, task, data and
# folder); "resume": the README's resume line, given twice the fast budget (the run it resumes finished, and resuming a
# finished run is refused: tests/test_train.py); "d1-fast": D1 from the seconds-long expert, its checkpoints named
# (see as_run); a string starting "skip:" says why not and what covers it instead.
FAST_DROP = ("--steps", "--checkpoint-every")
RULES: list[tuple[str, str]] = [
    ("pip install", "skip: .ci/run installs the project exactly this way on every landing"),
    ("ruff ", "skip: .ci/run and CI run the linters"),
    ("mypy", "skip: .ci/run and CI run mypy"),
    ("python -m pytest", "skip: this is the suite itself"),
    (
        "uid quickstart",
        "skip: hours at its default budget; tests/test_train.py::test_quickstart_fast runs it with the fast preset",
    ),
    (
        "uid demos import ~/.cache/huggingface",
        "skip: needs a LeRobot download and gym-pusht; the LeRobot import is "
        "tested on v2.1 and v3.0 datasets in tests/test_lerobot.py",
    ),
    (
        "uid sweep experiments/table2.toml --out /shared/t2 --backend ray",
        "skip: needs a Ray cluster; the Ray backend "
        "is tested on a local Ray in tests/test_sweep.py::test_ray_backend_runs_a_spec",
    ),
    ("tensorboard ", "skip: a viewer, not a uid command"),
    ("uid export runs/api-uid", "skip: needs the Python example's run; tests/test_export.py runs this line after it"),
    ("uid train --out runs/uid0 --resume", "resume"),
    ("uid train --method", "fast"),
    ("uid expert train", "fast"),
    ("uid demos collect experts/hc --kind d1", "d1-fast"),
    ("uid sweep experiments/table2.toml --out sweeps/table2", "fast-sweep"),
    ("uid ", "run"),
]


def rule(command: str) -> str:
    for prefix, what in RULES:
        if command.startswith(prefix):
            return what
    return "missing"


def as_run(command: str, scratch: Path) -> str:
    """The command line the slow test runs for a README command (its rule applied)."""
    what = rule(command)
    words = shlex.split(command)
    if what in ("fast", "fast-sweep"):
        kept: list[str] = []
        skip = False
        for w in words:
            if skip:
                skip = False
                continue
            if w in FAST_DROP:
                skip = True
                continue
            kept.append(w)
        words = kept if "--preset" in kept else [*kept, "--preset", "fast"]
        if words[:2] == ["uid", "expert"]:
            words += ["--steps", "4000", "--checkpoint-every", "1000"]  # checkpoints for D1 to choose among
    if what == "d1-fast":  # the seconds-long expert above has not learned (its returns about 0), so fractions of its
        words += ["--checkpoint", "1000", "--checkpoint", "2000", "--checkpoint", "3000"]  # return order nothing
    if what == "resume":
        words += ["--steps", "4000"]
    if what == "fast-sweep":  # one cell of Table 2's 16 at seed 0: the same code path as all 80
        words += ["--seeds", "0", "--only", "HalfCheetah-v5/D2/*"]
    words = [w.replace("/tmp/", f"{scratch}/tmp/") for w in words]
    return " ".join(shlex.quote(w) if "*" not in w or w.startswith("HalfCheetah") else w for w in words)


def test_every_readme_command_has_a_rule() -> None:
    commands = readme_commands()
    assert len(commands) > 20, "the README's bash blocks were not found"
    missing = [c.text for c in commands if rule(c.text) == "missing"]
    assert not missing, f"README commands without a rule in tests/test_readme.py: {missing}"
    assert any(rule(c.text) == "run" for c in commands)


def test_the_rules_change_only_the_budget() -> None:
    scratch = Path("/s")
    line = "uid train --method gail --task HalfCheetah-v5 --demos d2.h5 --steps 2000000 --seed 0 --out runs/gail0"
    assert as_run(line, scratch) == (
        "uid train --method gail --task HalfCheetah-v5 --demos d2.h5 --seed 0 --out runs/gail0 --preset fast"
    )
    assert as_run("uid train --demos d2.h5 --preset fast --out /tmp/smoke", scratch).endswith("--out /s/tmp/smoke")
    assert "--only 'HalfCheetah-v5/D2/*'" not in as_run("uid methods", scratch)
    assert as_run("uid demos import ../a/*.h5 --out x.h5", scratch) == "uid demos import ../a/*.h5 --out x.h5"


def _usage_error() -> type[Exception]:
    """The CLI parser's usage-error class (typer ships its own click: the base of ``typer.BadParameter``)."""
    import typer

    return next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")


def _parse(words: list[str]) -> None:
    """Parse a ``uid`` command line with the CLI's own parser, down to the command, without running it."""
    import typer.main

    from uidil.cli import app

    command = typer.main.get_command(app)
    ctx = command.make_context("uid", list(words), resilient_parsing=False)
    while hasattr(command, "resolve_command"):  # a group: find the sub-command, parse its options
        rest = list(getattr(ctx, "protected_args", None) or getattr(ctx, "_protected_args", [])) + list(ctx.args)
        name, sub, rest = command.resolve_command(ctx, rest)
        assert sub is not None, f"no command {name!r}"
        command = sub
        ctx = sub.make_context(name or "", rest, parent=ctx)
    assert not ctx.args, f"arguments left over: {ctx.args}"


def test_every_uid_command_of_the_readme_parses() -> None:
    """Each ``uid`` line's options exist and take its values (a typo or a renamed flag fails here)."""
    failures = []
    checked = 0
    for c in readme_commands():
        if not c.text.startswith("uid "):
            continue
        try:
            _parse(shlex.split(c.text)[1:])
            checked += 1
        except (_usage_error(), AssertionError) as exc:
            failures.append(f"README line {c.line}: {c.text}\n  {exc}")
    assert not failures, "\n".join(failures)
    assert checked > 20


def test_the_parse_check_catches_a_typo() -> None:
    with pytest.raises(_usage_error()):
        _parse(["train", "--methd", "gail"])
    with pytest.raises(_usage_error()):
        _parse(["demos", "inf", "d2.h5"])
    with pytest.raises(_usage_error()):
        _parse(["train", "--steps", "many"])


@pytest.mark.slow
@pytest.mark.skipif(not (SHARED / "data" / "uid-official").is_dir(), reason="needs ../shared/data/uid-official")
def test_the_readme_shell_examples_run(tmp_path: Path) -> None:
    """Every README command with a rule to run it, in the README's order, in a checkout-like scratch folder: each
    exits 0 (the lines after `uid train ... --out runs/uid0` read what the earlier lines wrote)."""
    work = tmp_path / "repo"
    work.mkdir()
    (tmp_path / "shared").symlink_to(SHARED)
    (work / "experiments").symlink_to(ROOT / "experiments")
    (work / "tmp").mkdir()
    results = work / "results" / "table2"
    results.mkdir(parents=True)
    (results / "runs.tar.xz").symlink_to(ROOT / "results" / "table2" / "runs.tar.xz")  # read by --reuse
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    env["HOME"] = str(tmp_path / "home")
    ran = []
    for c in readme_commands():
        if rule(c.text).startswith("skip:"):
            continue
        line = as_run(c.text, work)
        proc = subprocess.run(["bash", "-c", line], cwd=work, env=env, capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, f"README line {c.line}: {line}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        ran.append(line)
    assert len(ran) > 15
    assert (work / "d2-curated.h5").is_file() and (work / "lerobot" / "d2-curated" / "meta").is_dir()
    assert (work / "runs" / "uid0" / "summary.json").is_file()
