"""Each setting's names are declared on its field and checked in one place (issue 39 item 2): ``config.py`` stays
a leaf, so a field whose names are the keys of a higher module's table writes them out, and this file checks they
are that table's."""

import dataclasses
import re
from pathlib import Path

import pytest

from uidil.config import FIELDS, TrainConfig, check_choice, check_ranges
from uidil.errors import UidError

SRC = Path(__file__).resolve().parents[1] / "src" / "uidil"

#: the string settings that take any text (a registry's name, checked by the registry; a path; a device)
FREE_TEXT = {"method", "task", "demos", "demos_name", "out", "disc_obs", "device"}
CHOICE_FIELDS = sorted(n for n, f in FIELDS.items() if f.metadata["choices"] is not None)


def test_every_name_setting_declares_its_choices():
    names = {f.name for f in dataclasses.fields(TrainConfig) if f.type in ("str", "str | None")}
    assert {n for n in names if FIELDS[n].metadata["choices"] is None} == FREE_TEXT
    assert len(CHOICE_FIELDS) == 16, CHOICE_FIELDS


def test_the_choices_written_in_config_are_the_tables_of_the_modules_that_use_them():
    from uidil import config
    from uidil.algorithms.method_types import GAIL_REWARDS
    from uidil.algorithms.methods import POLICY_READS
    from uidil.algorithms.scoring import _BC_SCORERS, SCORERS
    from uidil.data import MIXINGS
    from uidil.objectives import CORRECTIONS, DIVERGENCES
    from uidil.objectives.rilco import SYMMETRIC_LOSSES
    from uidil.rl import LEARNERS

    assert config.LEARNER_NAMES == LEARNERS
    assert config.CORRECTION_NAMES == CORRECTIONS
    assert tuple(DIVERGENCES) == config.DIVERGENCE_NAMES
    assert tuple(GAIL_REWARDS) == config.GAIL_REWARD_NAMES
    assert tuple(SYMMETRIC_LOSSES) == config.RIL_LOSS_NAMES
    assert config.TRAIN_SCORERS == tuple(_BC_SCORERS) == tuple(s for s in SCORERS if s != "discriminator")
    assert tuple(MIXINGS) == config.MIXING_NAMES
    assert tuple(config.PRESETS) == config.PRESET_NAMES
    assert tuple(POLICY_READS) == config.BC_POLICIES


@pytest.mark.parametrize("name", CHOICE_FIELDS)
def test_a_name_outside_a_fields_choices_is_refused_naming_the_option_and_the_closest(name):
    choices = FIELDS[name].metadata["choices"]
    wrong = choices[-1][:-1] + "x"  # one letter off the last choice
    flag = "--" + name.replace("_", "-")
    with pytest.raises(UidError) as err:
        check_ranges(TrainConfig(**{name: wrong}))
    msg = str(err.value)
    assert msg.startswith(f"unknown {flag} value {wrong!r}.") and f"Did you mean {choices[-1]!r}" in msg, msg
    assert all(c in msg for c in choices)
    for value in choices:  # every choice passes
        check_ranges(TrainConfig(**{name: value}))


def test_none_is_the_methods_default_and_a_note_says_why_a_name_of_another_command_is_refused():
    check_choice(TrainConfig(correction=None), "correction")
    with pytest.raises(UidError, match="unknown --correction value 'nnPU'. Did you mean 'nnpu'"):
        check_choice(TrainConfig(correction="nnPU"), "correction")
    with pytest.raises(UidError, match=r"--scorer discriminator: .*uid demos score --by discriminator"):
        check_ranges(TrainConfig(scorer="discriminator"))


def test_no_module_checks_a_settings_names_again():
    """The field's declaration is the one check (``check_ranges``): no ``cfg.learner not in LEARNERS`` elsewhere."""
    pattern = re.compile(r"\.(" + "|".join(CHOICE_FIELDS) + r") not in ")
    found = [
        f"{p.relative_to(SRC)}: {line.strip()}"
        for p in sorted(SRC.rglob("*.py"))
        for line in p.read_text().splitlines()
        if pattern.search(line)
    ]
    assert found == []
