"""Crafted files through the command line: one line naming the file, exit status 2, with the one-line
handler narrowed to the project's error classes (plus OSError and MemoryError), so no bare ValueError
of a file is left to it."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from model_file_crafting import rewrite, trained_model

import reqiba_sb3.cli.main as cli
from reqiba_sb3.common.errors import ReqibaError
from reqiba_sb3.model_files import INFO_ENTRY, save_model


@pytest.fixture(autouse=True)
def _narrow_handler(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cli, "USER_ERRORS", (ReqibaError, OSError, MemoryError))


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return save_model(trained_model(episodes=1), tmp_path_factory.mktemp("cli") / "m.zip")


def one_line(capsys: pytest.CaptureFixture[str], argv: list[str], *words: str) -> str:
    code = cli.main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == cli.USAGE_ERROR and len(lines) == 1 and "Traceback" not in err, (code, err[-2000:])
    assert all(w in lines[0] for w in words), lines[0]
    assert len(lines[0]) < 1000, len(lines[0])
    return lines[0]


def evaluate(path: Path, out: Path) -> list[str]:
    return [
        "evaluate",
        "--schemes",
        "none",
        "--model",
        str(path),
        "--episodes",
        "1",
        "--no-progress",
        "--out-dir",
        str(out),
    ]


CRAFTED = {
    "no reqiba.json": (lambda p, o: rewrite(p, o, entries={INFO_ENTRY: None}), "DoubleDQN.load"),
    "bzip2": (lambda p, o: rewrite(p, o, compression=zipfile.ZIP_BZIP2), "compression method 12"),
    "deep JSON": (lambda p, o: rewrite(p, o, entries={INFO_ENTRY: b"[" * 200_000}), "nested deeper"),
    "wide net": (
        lambda p, o: rewrite(p, o, info=lambda i: i["policy"]["kwargs"].update(net_arch=[16000, 16000])),
        "refused before building",
    ),
    "seed": (lambda p, o: rewrite(p, o, info=lambda i: i["algorithm"]["kwargs"].update(seed="abc")), "seed='abc'"),
    "NaN": (lambda p, o: rewrite(p, o, tensors=lambda t: t["q_net.shared.0.bias"].fill_(float("nan"))), "non-finite"),
    "path": (
        lambda p, o: rewrite(p, o, info=lambda i: i["config"].update(ipnn_weights="/etc/passwd")),
        "does not embed",
    ),
}


@pytest.mark.parametrize("name", list(CRAFTED))
def test_crafted_model_files_are_one_line_exit_2(saved: Path, tmp_path: Path, capsys, name: str) -> None:
    craft, words = CRAFTED[name]
    crafted = craft(saved, tmp_path / "crafted.zip")
    one_line(capsys, evaluate(crafted, tmp_path / "out"), str(crafted), words)


def test_missing_and_junk_model_files(tmp_path: Path, capsys) -> None:
    one_line(capsys, evaluate(tmp_path / "nope.zip", tmp_path / "out"), "model file not found", "nope.zip")
    (tmp_path / "junk.zip").write_bytes(b"PK\x05\x06" + bytes(18))
    one_line(capsys, evaluate(tmp_path / "junk.zip", tmp_path / "out"), "junk.zip")


def test_a_billion_laughs_settings_file_is_one_short_line(tmp_path: Path, capsys) -> None:
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 10)]
    bomb = tmp_path / "bomb.yml"
    bomb.write_text("\n".join(lines) + "\n")
    assert bomb.stat().st_size < 500
    line = one_line(capsys, ["train", "--config", str(bomb), "--episodes", "1"], str(bomb), "aliases expand")
    assert len(line) < 300
    line = one_line(capsys, ["evaluate", "--schemes", "closest", "--config", str(bomb)], str(bomb), "aliases expand")
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 200_000)
    one_line(capsys, ["evaluate", "--schemes", "closest", "--config", str(deep)], str(deep), "nested deeper")
