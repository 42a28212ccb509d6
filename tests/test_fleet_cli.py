"""``reqiba train/evaluate --fleet N`` and ``reqiba sweep fleet_size`` end to end on tiny fleets."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

pytest.importorskip("supersuit")

from reqiba_sb3.cli.main import main

TINY = ["--env", "episode_steps=10", "candidate_rule=predicted_sinr"]


def test_evaluate_fleet_writes_fractions_of_the_optimum(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["evaluate", "--fleet", "2", "--episodes", "2", *TINY, "--out-dir", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "fleet_summary.json").read_text())
    by = {r["scheme"]: r for r in rows}
    assert set(by) == {
        "fleet_lookahead_planner",
        "fleet_greedy",
        "independent lookahead_planner",
        "independent ipnn_sinr",
    }
    assert all(0 < r["fraction_of_fleet_optimum"] <= 1 + 1e-9 for r in rows)
    assert (
        by["fleet_lookahead_planner"]["fraction_of_fleet_optimum"]
        > by["independent ipnn_sinr"]["fraction_of_fleet_optimum"]
    )
    assert "fraction of fleet_optimum" in capsys.readouterr().out


def test_train_fleet_saves_the_model_and_its_held_out_evaluation(tmp_path: Path) -> None:
    out = tmp_path / "fleet.zip"
    args = ["train", "--fleet", "2", "--episodes", "2", *TINY, "--preset", "fast", "--hyperparams", "learning_starts=5"]
    args += ["batch_size=8", "--eval-episodes", "1", "--output", str(out), "--tensorboard-log", str(tmp_path / "tb")]
    assert main([*args, "--no-progress-bar", "--decision-delay-steps", "1"]) == 0
    record = json.loads(out.with_suffix(".fleet.json").read_text())
    assert out.exists() and record["mode"] == "centralised" and record["decision_delay_steps"] == 1
    assert record["fleet"]["n_uavs"] == 2 and len(record["held_out"]["rows"]) == 1
    assert any((tmp_path / "tb").rglob("events.out.tfevents*"))


def test_fleet_flags_are_checked(capsys: pytest.CaptureFixture) -> None:
    assert main(["train", "--fleet", "0"]) == 2
    assert "n_uavs=0 is invalid" in capsys.readouterr().err
    assert main(["train", "--fleet", "2", "--fleet-mode", "shared", "--decision-delay-steps", "2"]) == 2
    assert "centralised only" in capsys.readouterr().err
    assert main(["sweep", "fleet_size", "height"]) == 2


def test_sweep_fleet_size_writes_csv_and_figure(tmp_path: Path) -> None:
    args = ["sweep", "fleet_size", "--values", "1", "2", "--formation-spread-m", "50", "--eval-episodes", "1"]
    assert main([*args, *TINY, "--out-dir", str(tmp_path)]) == 0
    with (tmp_path / "fleet_size.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {(r["n_uavs"], r["scheme"]) for r in rows} >= {("1", "fleet_lookahead_planner"), ("2", "fleet_greedy")}
    solo = [r for r in rows if r["n_uavs"] == "1" and r["scheme"] == "fleet_lookahead_planner"]
    assert float(solo[0]["fraction_of_fleet_optimum"]) <= 1 + 1e-9
    assert (tmp_path / "fleet_size.png").stat().st_size > 1000
