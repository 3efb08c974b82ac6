"""Unknown names are refused with the closest valid names, whatever their case."""

from typer.testing import CliRunner

from uidil.cli import app
from uidil.errors import unknown_name

runner = CliRunner()


def test_unknown_names_suggest_the_closest_valid_ones_case_insensitively():
    msg = str(unknown_name("method", "GAIL", ["uid-gail", "gail", "bc", "wail"]))
    assert "Did you mean 'gail'" in msg
    msg = str(unknown_name("task", "halfcheetah-v5", ["Walker2d-v5", "HalfCheetah-v5"]))
    assert "Did you mean 'HalfCheetah-v5'" in msg
    assert "Did you mean" not in str(unknown_name("method", "zzzzzz", ["gail"]))


def test_a_method_in_capitals_is_refused_with_its_lower_case_name(tmp_path):
    res = runner.invoke(app, ["train", "--method", "GAIL", "--preset", "fast", "--out", str(tmp_path / "r")])
    assert res.exit_code == 2 and "Did you mean 'gail'" in res.output
    assert not (tmp_path / "r").exists()
