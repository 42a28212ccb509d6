"""Hostile YAML in settings files, ``--config``, ``--env`` and ``--hyperparams``: every constructor error of
PyYAML, non-string keys and values that are not plain data are one line naming the file (or the value is
kept as the text given), never a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from reqiba_sb3.cli.args import parse_assignments
from reqiba_sb3.cli.main import USAGE_ERROR, main
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.common.yaml_loader import MAX_DEPTH, plain_data_problem, read_mapping_file, scalar

#: Values each of whose tag constructors raised a plain ValueError, TypeError, AttributeError, IndexError or
#: KeyError inside PyYAML's safe loader (a traceback in every reader).
CONSTRUCTOR_ERRORS = {
    "!!float abc": "cannot read float 'abc'",
    "2020-13-45": "cannot read timestamp '2020-13-45': month must be in 1..12",
    "1" * 5000: "cannot read int",
    "!!timestamp x": "cannot read timestamp 'x'",
    "!!int 0xZZ": "cannot read int '0xZZ'",
    "!!bool maybe": "cannot read bool 'maybe'",
    "!!float": "cannot read float ''",
}


def _one_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == USAGE_ERROR and len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize(("value", "message"), CONSTRUCTOR_ERRORS.items(), ids=range(len(CONSTRUCTOR_ERRORS)))
def test_every_constructor_error_is_one_line_naming_the_file_and_line(tmp_path: Path, value: str, message: str) -> None:
    path = tmp_path / "s.yml"
    path.write_text(f"env:\n  uav_height_m: {value}\n")
    with pytest.raises(ReqibaFileError) as info:
        read_mapping_file(path, "settings file")
    text = str(info.value)
    assert text.startswith(f"settings file {path} is not valid YAML: {message}"), text
    assert "at line 2, column 17" in text and len(text.replace(str(path), "")) < 300


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1: a\n", "the document: key 1 is a int: allowed string keys"),
        ("env:\n  ? [1, 2]\n  : x\n", "found unhashable key"),
        ("env: {true: 3}\n", "env: key True is a bool: allowed string keys"),
        ("hyperparams:\n  gamma: !!binary AAAA\n", "hyperparams.gamma=b'\\x00\\x00\\x00' is a bytes"),
        ("env:\n  uav_height_m: 2020-01-01\n", "env.uav_height_m=datetime.date(2020, 1, 1) is a date"),
        ("seed: !!set {a}\n", "seed={'a'} is a set"),
        ("seed: 99999999999999999999\n", "seed: integer 99999999999999999999 does not fit in 64 bits"),
        ("env: " + "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1) + "\n", "nested deeper than can be read"),
    ],
)
def test_keys_must_be_strings_and_values_plain_data(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "s.yml"
    path.write_text(text)
    with pytest.raises(ReqibaFileError, match=None) as info:
        read_mapping_file(path, "settings file")
    assert message in str(info.value), str(info.value)


def test_command_line_values_that_are_not_plain_data_stay_the_text_given() -> None:
    for text in (*CONSTRUCTOR_ERRORS, "2020-01-01", "!!binary AAAA", "!!set {a}", "{1: 2}"):
        assert scalar(text) == text
    assert parse_assignments(["uav_height_m=!!float abc", "x=1e3"], "--env") == {
        "uav_height_m": "!!float abc",
        "x": 1e3,
    }
    assert plain_data_problem({"a": [1, 2.5, None, True, {"b": "c"}]}) is None


@pytest.mark.parametrize("value", ["!!float abc", "2020-13-45", "!!int 0xZZ", "1" * 5000])
def test_cli_values_and_files_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str) -> None:
    # --env: the text given is the value, refused by the field's own check
    line = _one_line(capsys, ["train", "--env", f"uav_height_m={value}", "--episodes", "1"])
    assert "uav_height_m=" in line and len(line) < 300, line
    # --hyperparams likewise
    line = _one_line(capsys, ["train", "--hyperparams", f"gamma={value}", "--episodes", "1"])
    assert "gamma=" in line and len(line) < 300, line
    # a settings file (train) and a --config file (evaluate): the file and the line
    path = tmp_path / "s.yml"
    path.write_text(f"env:\n  uav_height_m: {value}\n")
    for argv in (["train", "--config", str(path)], ["evaluate", "--config", str(path), "--schemes", "closest"]):
        line = _one_line(capsys, argv)
        assert str(path) in line and "line 2" in line, line
    keys = tmp_path / "k.yml"
    keys.write_text("1: a\nenv: {}\n")
    for argv in (["train", "--config", str(keys)], ["evaluate", "--config", str(keys), "--schemes", "closest"]):
        assert "key 1 is a int: allowed string keys" in _one_line(capsys, argv)
