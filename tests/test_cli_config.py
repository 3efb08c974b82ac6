"""`uid train`'s options are generated from TrainConfig: every field settable, unread ones refused."""

import dataclasses
import json

import pytest
import typer
from typer.testing import CliRunner

from uidil.algorithms.reads import fields_read, settings_read
from uidil.cli import app
from uidil.cli_config import option_name
from uidil.config import FIELDS, TrainConfig

runner = CliRunner()


def train_options() -> set[str]:
    cmd = typer.main.get_command(app).commands["train"]
    return {o for p in cmd.params for o in p.opts}


def test_every_field_is_an_option_with_its_help():
    opts = train_options()
    for name, f in FIELDS.items():
        assert option_name(name) in opts, name
        assert f.metadata["help"], name
    res = runner.invoke(app, ["train", "--help"], terminal_width=200)
    assert "--disc-lr" in res.output and "--gae-lambda" in res.output and "--wgail-beta" in res.output


@pytest.mark.parametrize(
    "args, message",
    [
        (["--method", "gail", "--divergence", "kl"], "uid-f"),
        (["--method", "gail", "--alpha", "0.5"], "uid-gail"),
        (["--method", "bc", "--disc-lr", "0.1"], "gail"),
        (["--method", "gail", "--learner", "ppo", "--max-kl", "0.02"], "trpo"),
        (["--method", "uid-gail", "--wgail-beta", "2"], "wgail"),
    ],
)
def test_a_setting_the_method_does_not_read_is_an_error(tmp_path, args, message):
    res = runner.invoke(app, ["train", "--out", str(tmp_path / "r"), *args])
    assert res.exit_code == 2, res.output
    assert "does not read it" in res.output and message in res.output
    assert not (tmp_path / "r").exists()


def test_resume_with_a_changed_setting_is_refused(tmp_path):
    run = tmp_path / "r"
    run.mkdir()
    (run / "config.json").write_text(TrainConfig(out=str(run), demos="x.h5").to_json())
    res = runner.invoke(app, ["train", "--out", str(run), "--resume", "--alpha", "0.5"])
    assert res.exit_code == 2 and "alpha" in res.output and "0.7" in res.output
    res = runner.invoke(app, ["train", "--out", str(run), "--resume", "--hidden", "64,64"])
    assert res.exit_code == 2 and "hidden" in res.output


def test_settings_record_exactly_what_the_method_reads():
    s = settings_read(TrainConfig(method="pu-gail", correction="clip"))
    assert s["correction"] == "clip" and s["pu_prior"] == 0.5  # recorded, not guessed by a name prefix
    assert "alpha" not in s and "divergence" not in s
    assert "alpha" in fields_read("uid-gail") and "alpha" not in fields_read("gail")
    assert "disc_lr" not in fields_read("bc") and "steps" not in fields_read("bc")
    assert set(settings_read(TrainConfig(method="gail"))) <= set(FIELDS)


def test_hidden_and_env_kwargs_parse(tmp_path, monkeypatch):
    seen = {}

    def fake_train_run(cfg, **kw):
        seen["cfg"] = cfg
        return {"method": cfg.method, "task": cfg.task, "seed": cfg.seed, "final_return": 0.0, "final_window": 1}

    import uidil.algorithms.run as run_mod

    monkeypatch.setattr(run_mod, "train_run", fake_train_run)
    res = runner.invoke(
        app,
        [
            "train",
            "--out",
            str(tmp_path / "r"),
            "--demos",
            "d.h5",
            "--hidden",
            "64,32",
            "--env-kwarg",
            "max_episode_steps=300",
            "--disc-lr",
            "0.001",
            "--preset",
            "fast",
            "--quiet",
        ],
    )
    assert res.exit_code == 0, res.output
    cfg = seen["cfg"]
    assert cfg.hidden == (64, 32) and cfg.disc_lr == 0.001
    assert cfg.env_kwargs == {"max_episode_steps": 300}
    assert cfg.steps == 2000  # the preset applies where nothing was given
    assert json.loads(TrainConfig(**dataclasses.asdict(cfg)).to_json())["hidden"] == [64, 32]


def test_the_task_comes_from_the_demonstration_file(tmp_path):
    """A Walker2d file must not silently train HalfCheetah-v5 (both are 17/6-dimensional)."""
    import numpy as np

    from uidil.data import Demonstrations, save

    n = 20
    demos = Demonstrations(
        observations=np.zeros((n, 17), np.float32),
        actions=np.zeros((n, 6), np.float32),
        next_observations=np.zeros((n, 17), np.float32),
        next_known=np.ones(n, bool),
        terminated=np.zeros(n, bool),
        truncated=np.eye(1, n, n - 1, dtype=bool)[0],
        task="Walker2d-v5",
    )
    path = save(demos, tmp_path / "walker.h5")
    res = runner.invoke(
        app,
        [
            "train",
            "--demos",
            str(path),
            "--task",
            "HalfCheetah-v5",
            "--preset",
            "fast",
            "--out",
            str(tmp_path / "r"),
            "--quiet",
        ],
    )
    assert res.exit_code == 2 and "Walker2d-v5" in res.output and "HalfCheetah-v5" in res.output
    assert not (tmp_path / "r").exists()
    res = runner.invoke(
        app,
        ["train", "--demos", str(path), "--preset", "fast", "--mixing", "all", "--out", str(tmp_path / "r"), "--quiet"],
    )
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "r" / "config.json").read_text())["task"] == "Walker2d-v5"


def help_panels(args: list[str]) -> dict[str, str]:
    """Each option of a command's ``--help`` -> the title of the panel it is shown in."""
    import re

    res = runner.invoke(app, [*args, "--help"], env={"COLUMNS": "250"})
    panels, title = {}, None
    for line in res.output.splitlines():
        if line.startswith("╭─ "):
            title = line[3:].split(" ─")[0].strip()
        elif (m := re.match(r"│ (?:\*\s+)?(--[a-z0-9-]+)", line)) and title:
            panels.setdefault(m.group(1), title)
    return panels


def test_settings_are_shown_by_the_group_they_declare_under_their_flat_names():
    """Issue 39 item 2: a setting declares its group where it is declared (``group=``); ``uid train --help`` shows
    the groups as panels, in GROUPS' order; the option, a spec's key and config.json's key stay the field's name."""
    from uidil.config import GROUPS
    from uidil.version import RECORD_KEYS

    panels = help_panels(["train"])
    for name, f in FIELDS.items():
        assert f.metadata["group"] in GROUPS, name
        assert panels[option_name(name)] == GROUPS[f.metadata["group"]], name
    assert panels["--bc-ensemble"] == "Cloning" and panels["--scorer"] == "Scoring and selection"
    assert panels["--grad-penalty"] == "Discriminator" and panels["--rex-pairs"] == GROUPS["ranking"]
    shown = [t for t in dict.fromkeys(panels.values()) if t in GROUPS.values()]
    assert shown == list(GROUPS.values())  # the panels in the groups' order
    assert set(json.loads(TrainConfig().to_json())) == set(FIELDS) | set(RECORD_KEYS)


def test_a_methods_settings_by_group():
    from uidil.algorithms.reads import settings_by_group

    rnn = settings_by_group("bc-rnn")
    assert "bc_seq_len" in rnn["cloning"] and "bc_policy" not in rnn["cloning"] and "discriminator" not in rnn
    uid_ = settings_by_group("uid-gail")
    assert uid_["objective"] == ["alpha", "alpha_estimate", "correction", "gail_reward"]
    assert "disc_lr" in uid_["discriminator"] and "cloning" not in uid_
    assert sorted(n for names in uid_.values() for n in names) == sorted(fields_read("uid-gail"))
    res = runner.invoke(app, ["methods", "bc-rnn"], env={"COLUMNS": "250"})
    assert res.exit_code == 0 and "Cloning: --bc-steps, --bc-holdout" in res.output and "--disc-lr" not in res.output
    res = runner.invoke(app, ["methods", "bcc"])
    assert res.exit_code == 2 and "Did you mean 'bc'" in res.output


def method_names_in(text: str, allowed: tuple[str, ...] = ()) -> list[str]:
    """The methods' names written in ``text`` as names (not inside an option such as ``--bc-steps`` or a docs path),
    other than ``allowed`` (a setting's own choices: ``--init-policy bc``)."""
    import re

    from uidil.algorithms.methods import METHODS

    text = re.sub(r"docs/\S+", "", text)
    return [m for m in METHODS if m not in allowed and re.search(rf"(?<![\w-]){re.escape(m)}(?![\w-])", text)]


def test_no_setting_names_a_method_in_its_declared_help_the_registry_does():
    """Issue 39 item 2: which methods read a setting, and their defaults of it, come from the rows when the help is
    built (cli_config.generated_help), so they cannot drift (the typed list of --bc-steps had left out four)."""
    from uidil.algorithms.reads import readers_of
    from uidil.cli_config import generated_help, setting_help

    for name, f in FIELDS.items():
        assert method_names_in(f.metadata["help"], f.metadata["choices"] or ()) == [], name
        if f.metadata["reader"] == "method":
            assert f" Read by: {', '.join(readers_of(name))}." in setting_help(name), name
    assert method_names_in("uid-f: js; --bc-steps, docs/methods/uid-gail.md, --init-policy bc", ("bc",)) == ["uid-f"]
    assert generated_help("divergence") == " Read by: uid-f."
    assert "bcnd" in generated_help("bc_steps") and "uid-ref" in generated_help("bc_steps")
    assert generated_help("grad_penalty") == " Default: 10."  # every adversarial row's
    assert "Default: nnpu for pu-gail; none for uid-f, uid-gail" in generated_help("correction")
    assert "Default: 0 for bc, bc-chunk, bc-rnn; 0.2 for bc-filter" in generated_help("bc_holdout")
    assert "Fixed by the method: bc-rnn (rnn), bc-chunk (chunk)." in generated_help("bc_policy")
    assert generated_help("method").startswith(" One of: gail, uid-gail,")
    res = runner.invoke(app, ["train", "--help"], env={"COLUMNS": "250"})
    assert "Read by: wgail." in res.output and "Default: 5." in res.output
