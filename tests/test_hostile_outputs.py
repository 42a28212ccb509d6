"""Hostile result files and hostile names: the readers of results (``reqiba appendix``, ``claim_metrics``,
``lookahead_report``, ``paired_table``) refuse bad values, missing columns and rows, huge fields and FIFOs
in one line; names from files are neutralised in CSV, Markdown and terminal output; outputs never
overwrite a file a received settings file names, never go through symlinks, and killed runs leave no
temporaries a later run keeps (each test is one failure class of an independent attack on the readers)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from reqiba_sb3.cli.main import USAGE_ERROR, error_text, main
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.common.file_reading import MAX_CSV_FIELD_CHARS
from reqiba_sb3.common.files import atomic_path, refuse_symlinks, remove_stale_temporaries
from reqiba_sb3.common.text import csv_cell, markdown_cell, printable
from reqiba_sb3.evaluation.tables import markdown_table, write_csv_atomic
from reqiba_sb3.experiments.appendix.compute import SWEEP_NUMBERS, read_sweep_rows
from reqiba_sb3.experiments.lookahead_report import read_record
from reqiba_sb3.experiments.paired_table import OPTIMUM_COLUMN, read_episodes
from reqiba_sb3.experiments.sweep.claim_metrics import STATISTICS, read_sweep_csv

ROOT = Path(__file__).resolve().parents[1]


def write_csv(path: Path, rows: list[dict[str, object]]) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def refused(fn, path: Path, pattern: str, *args: object) -> str:
    with pytest.raises(ReqibaFileError, match=pattern) as err:
        fn(path, *args)
    text = str(err.value)
    assert "\n" not in text and len(text) < 600 and str(path) in text, text
    return text


# ------------------------------------------------------------------- F15: result-file readers
def sweep_rows() -> list[dict[str, object]]:
    numbers = {k: 1.0 for k in (*SWEEP_NUMBERS, *STATISTICS.values())}
    base = {"label": "x", **numbers, "episodes": 3}
    return [{"protocol": p, "scheme": s, **base} for p in ("online", "heldout") for s in ("closest", "ddqn_ipnn")]


def test_the_sweep_csv_readers_refuse_bad_values_columns_rows_and_fifos(tmp_path: Path) -> None:
    good = write_csv(tmp_path / "good.csv", sweep_rows())
    assert len(read_sweep_rows(good, 1.0)) == 4
    bad = sweep_rows()
    bad[1]["fraction_of_optimum_ratio_of_means"] = "abc"
    refused(
        read_sweep_rows, write_csv(tmp_path / "v.csv", bad), r"line 3: fraction_of_optimum_ratio_of_means='abc'", 1.0
    )
    missing = [{k: v for k, v in r.items() if k != "episodes"} for r in sweep_rows()]
    refused(read_sweep_rows, write_csv(tmp_path / "c.csv", missing), r"lacks the column\(s\) \['episodes'\]", 1.0)
    no_closest = [r for r in sweep_rows() if not (r["scheme"] == "closest" and r["protocol"] == "heldout")]
    refused(read_sweep_rows, write_csv(tmp_path / "r.csv", no_closest), r"no heldout row of the closest BS", 1.0)
    refused(read_sweep_rows, good, r"no row at value 2", 2.0)
    huge = sweep_rows()
    huge[0]["label"] = "L" * (MAX_CSV_FIELD_CHARS + 1)
    refused(
        read_sweep_rows, write_csv(tmp_path / "h.csv", huge), rf"a field over {MAX_CSV_FIELD_CHARS} characters", 1.0
    )
    giant = sweep_rows()
    giant[0]["label"] = "G" * 200_000  # over the csv module's own field limit too
    refused(read_sweep_csv, write_csv(tmp_path / "g.csv", giant), r"a field over|not valid CSV")
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    refused(read_sweep_rows, fifo, r"is not a regular file", 1.0)  # opened, it would block forever
    refused(read_sweep_csv, fifo, r"is not a regular file")
    (tmp_path / "bin.csv").write_bytes(b"protocol,scheme\n\xff\xfe,x\n")
    refused(read_sweep_csv, tmp_path / "bin.csv", r"is not UTF-8 text")


def test_claim_metrics_is_one_line(tmp_path: Path) -> None:
    bad = sweep_rows()
    bad[0]["value"] = "nan?"
    path = write_csv(tmp_path / "bad.csv", bad)
    out = subprocess.run(
        [sys.executable, "-m", "reqiba_sb3.cli.claim_metrics", str(path), "--scheme", "ddqn_ipnn"],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=120,
        check=False,
    )
    lines = out.stderr.strip().splitlines()
    assert out.returncode == USAGE_ERROR and len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    assert "line 2: value='nan?' is not a number" in lines[0]


def test_the_episodes_reader_refuses_bad_values(tmp_path: Path) -> None:
    row = {"scheme": "closest", "seed": 3, "throughput": 1.0, "handover_rate_per_min": 0.5, OPTIMUM_COLUMN: 2.0}
    assert read_episodes(str(write_csv(tmp_path / "ok.csv", [row]))) == {
        "closest": {3: {"throughput": 1.0, "handover_rate_per_min": 0.5, OPTIMUM_COLUMN: 2.0}}
    }
    for change, pattern in [
        ({"seed": 1.5}, r"seed=1.5 is not a seed"),
        ({"seed": -1}, r"seed=-1.0 is not a seed"),
        ({"throughput": "x"}, r"throughput='x' is not a number"),
        ({"extra": "y"}, r"extra='y' is not a number"),
    ]:
        path = write_csv(tmp_path / "bad.csv", [{**row, **change}])
        refused(lambda p: read_episodes(str(p)), path, pattern)
    header_only = tmp_path / "empty.csv"
    header_only.write_text(",".join(row) + "\n")
    refused(lambda p: read_episodes(str(p)), header_only, r"has no rows")


def lookahead_record() -> dict[str, object]:
    scores = {"fraction": [0.9, 0.8], "handovers_per_min": [1.0, 2.0]}
    return {
        "case": "h100_q0.5",
        "uav_height_m": 100.0,
        "turn_probability": 0.5,
        "train_seed": 0,
        "episodes": 10,
        "hyperparams": {},
        "eval_seeds": [1, 2],
        "train_seconds": 3.0,
        "held_out": {"agent": scores, "ipnn_sinr": scores, "lookahead_planner": scores},
        "online_fraction": [0.5],
        "online_handovers_per_min": [1.0],
    }


@pytest.mark.parametrize(
    ("edit", "pattern"),
    [
        (lambda r: r.pop("case"), r"case=None is invalid: allowed a string"),
        (lambda r: r.update(train_seconds="3"), r"train_seconds='3' is invalid: allowed a finite number"),
        (lambda r: r.update(eval_seeds=[1]), r"eval_seeds=\[1\] is invalid: allowed two integers"),
        (lambda r: r["held_out"].pop("agent"), r"held_out.agent=None is invalid: allowed a mapping"),
        (lambda r: r.update(online_fraction=[]), r"online_fraction=\[\] is invalid: allowed a non-empty list"),
        (lambda r: r.update(online_fraction=["x" * 10_000]), r"online_fraction=\['xxx.*characters\)"),
    ],
)
def test_lookahead_records_are_checked(tmp_path: Path, edit, pattern: str) -> None:
    record = lookahead_record()
    path = tmp_path / "r.json"
    path.write_text(json.dumps(record))
    assert read_record(path) == record
    edit(record)
    path.write_text(json.dumps(record))
    refused(read_record, path, pattern)


# ------------------------------------------------------------------- F18 and names in outputs
NAMES = {
    "surrogate": ("model\udcff.zip", "model\\udcff.zip"),
    "formula": ('=HYPERLINK("http://x")', '\'=HYPERLINK("http://x")'),
    "plus": ("+1+2", "'+1+2"),
    "at": ("@SUM(A1)", "'@SUM(A1)"),
    "number": ("-3.5", "-3.5"),
    "escape": ("\x1b[2Jclear", "\\x1b[2Jclear"),
}


@pytest.mark.parametrize("name", list(NAMES))
def test_names_from_files_are_neutralised_in_csv(tmp_path: Path, name: str) -> None:
    label, cell = NAMES[name]
    path = write_csv_atomic(tmp_path / "summary.csv", [{"scheme": label, "throughput": 1.5}], ["scheme", "throughput"])
    with open(path, newline="", encoding="utf-8") as fh:  # UTF-8 throughout, no UnicodeEncodeError
        assert list(csv.reader(fh)) == [["scheme", "throughput"], [cell, "1.5"]]
    assert csv_cell(label) == cell


def test_names_from_files_stay_one_markdown_cell_and_one_terminal_line() -> None:
    table = markdown_table(["scheme", "x"], [["a|b\\c", "1"], ["\x1b[31mred\nnext", "2"]])
    rows = table.splitlines()
    assert len(rows) == 4 and all(r.count("|") - r.count("\\|") == 3 for r in rows), table
    # the escapes of printable() are escaped once more, so Markdown shows them as typed: \x1b[31mred\nnext
    assert "a\\|b\\\\c" in table and "\\\\x1b[31mred\\\\nnext" in table
    assert markdown_cell("x|y") == "x\\|y" and printable("a\x07b") == "a\\x07b"
    assert error_text(ReqibaFileError("model \x1b[2J\udcff.zip is bad")) == "model \\x1b[2J\\udcff.zip is bad"


def test_model_labels_and_paths_with_equals_signs(tmp_path: Path) -> None:
    from reqiba_sb3.cli.evaluate import model_spec

    odd = tmp_path / "lr=1e-3" / "model.zip"
    odd.parent.mkdir()
    odd.write_bytes(b"")
    assert model_spec(str(odd)) == (None, str(odd))  # an existing path is taken whole
    assert model_spec(f"mine={odd}") == ("mine", str(odd))
    assert model_spec("a=b=c.zip") == ("a", "b=c.zip")
    assert model_spec("plain.zip") == (None, "plain.zip")


# ------------------------------------------------------------------- design: where outputs go
def test_a_received_settings_file_never_replaces_an_existing_file(tmp_path: Path, capsys) -> None:
    precious = tmp_path / "thesis.zip"
    precious.write_bytes(b"my work")
    settings = tmp_path / "received.yml"
    settings.write_text(f"output: {precious}\nepisodes: 1\n")
    code = main(["train", "--config", str(settings)])
    line = capsys.readouterr().err.strip()
    assert code == USAGE_ERROR and "exists: refused" in line and "--overwrite" in line, line
    assert precious.read_bytes() == b"my work"


def test_writes_never_go_through_a_symlink(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / "points").symlink_to(elsewhere)
    with pytest.raises(ReqibaFileError, match=r"points is a symbolic link: files under .* only through real"):
        refuse_symlinks(out, out / "points" / "g" / "p.json")
    assert refuse_symlinks(out, out / "models" / "m.zip") == out / "models" / "m.zip"
    linked_root = tmp_path / "link_to_sweep"
    linked_root.symlink_to(out)  # the directory the user named may itself be a link
    assert refuse_symlinks(linked_root, linked_root / "a.csv") == linked_root / "a.csv"


def test_a_write_error_names_the_file(tmp_path: Path) -> None:
    target = tmp_path / "summary.csv"
    with pytest.raises(OSError) as err, atomic_path(target):
        raise OSError(27, "File too large")  # what a write past RLIMIT_FSIZE raises: no file name
    assert err.value.filename == str(target)
    assert error_text(err.value) == f"[Errno 27] File too large: '{target}'" or str(target) in error_text(err.value)
    assert not list(tmp_path.iterdir())  # no temporary left


def test_a_killed_training_run_leaves_no_temporary_that_the_next_keeps(tmp_path: Path, monkeypatch, capsys) -> None:
    models = tmp_path / "models"
    models.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = models / f".m.zip.{int(dead.stdout)}-0123abcd.tmp.zip"
    stale.write_bytes(b"half a model")
    mine = models / f".m.zip.{os.getpid()}-0123abcd.tmp.zip"  # a running writer's: kept
    mine.write_bytes(b"being written")
    from reqiba_sb3.cli import train as train_cli

    def stop(*args: object, **kwargs: object) -> None:
        raise ReqibaFileError("stopped before training (test)")

    monkeypatch.setattr(train_cli, "run_training", stop)
    code = main(["train", "--episodes", "1", "--env", "episode_steps=12", "--output", str(models / "m.zip")])
    captured = capsys.readouterr()
    assert code == USAGE_ERROR and f"removed {stale}" in captured.out, captured
    assert not stale.exists() and mine.exists()
    assert remove_stale_temporaries(models) == []


# ------------------------------------------------------------------- F19: a received rl-zoo3 run
ZOO_CONFIG = """!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 64
  - - policy_kwargs
    - dict(net_arch=[64])
"""


def test_a_received_zoo_run_is_inspected_without_running_it(tmp_path: Path, capsys) -> None:
    from reqiba_sb3.zoo import main as zoo_main
    from reqiba_sb3.zoo import read_zoo_config

    run = tmp_path / "logs" / "double_dqn" / "Reqiba-v0_1" / "Reqiba-v0"
    run.mkdir(parents=True)
    (run / "config.yml").write_text(ZOO_CONFIG)  # what rl-zoo3 writes (yaml.dump of an OrderedDict)
    assert read_zoo_config(run / "config.yml") == {"batch_size": 64, "policy_kwargs": "dict(net_arch=[64])"}
    assert zoo_main(["inspect", str(run.parent)]) == 0
    out = capsys.readouterr().out
    assert "batch_size: 64" in out and "Do not run `enjoy` on a run you received" in out
    marker = tmp_path / "ran"
    for payload in (
        f"!!python/object/apply:os.system ['touch {marker}']",
        "!!python/object/apply:collections.OrderedDict\n- - - x\n"
        f"    - !!python/object/apply:os.system ['touch {marker}']",
        "!!python/name:os.system",
    ):
        (run / "config.yml").write_text(payload)  # what `enjoy` (yaml.UnsafeLoader) would run
        assert zoo_main(["inspect", str(run / "config.yml")]) == USAGE_ERROR
        line = capsys.readouterr().err.strip()
        assert "\n" not in line and "is refused (nothing in it was run)" in line, line
        assert not marker.exists()
