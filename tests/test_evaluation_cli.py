"""``reqiba evaluate``: outputs (CSV + Markdown, atomic), config file and flags, errors."""

from __future__ import annotations

import csv
import json
import re

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.cli.main import main
from reqiba_sb3.common.provenance import PROVENANCE_COLUMNS, settings_hash
from reqiba_sb3.evaluation import EPISODE_COLUMNS, SUMMARY_COLUMNS, evaluate_schemes
from reqiba_sb3.evaluation.runner import EVALUATION_BEHAVIOUR, rebuild_summary

FAST = ["--episode-steps", "20", "--area-m", "3000", "--n-interferers", "30", "--no-progress"]


def read_csv(path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_evaluate_writes_tables(tmp_path, capsys) -> None:
    out = tmp_path / "res"
    args = [
        "evaluate",
        "--schemes",
        "closest",
        "random",
        "optimum",
        "--episodes",
        "3",
        "--seed",
        "40",
        "--out-dir",
        str(out),
        *FAST,
    ]
    assert main(args) == 0
    printed = capsys.readouterr().out
    summary = read_csv(out / "summary.csv")
    assert list(summary[0]) == [*SUMMARY_COLUMNS, *PROVENANCE_COLUMNS]
    assert [r["scheme"] for r in summary] == ["closest", "random", "optimum"]
    assert all(r["episodes"] == "3" for r in summary)
    assert float(summary[0]["normalised_throughput_mean_of_ratios"]) == 1.0
    assert float(summary[2]["fraction_of_optimum_mean_of_ratios"]) == 1.0
    episodes = read_csv(out / "episodes.csv")
    assert list(episodes[0]) == [*EPISODE_COLUMNS, *PROVENANCE_COLUMNS] and len(episodes) == 9
    assert sorted({int(r["seed"]) for r in episodes}) == [40, 41, 42]
    md = (out / "summary.md").read_text()
    table, line = md.rstrip("\n").rsplit("\n", 1)
    assert md.splitlines()[0].startswith("| scheme") and "| optimum" in md and table in printed
    # provenance: every file names the version, the commit and the hash of the settings in provenance.json
    record = json.loads((out / "provenance.json").read_text())
    assert record["settings_hash"] == settings_hash(record["settings"], EVALUATION_BEHAVIOUR)
    assert record["settings"]["seeds"] == {"first": 40, "last": 42, "count": 3}
    assert record["files"]["summary.csv"] == list(summary[0])
    assert {r["settings_hash"] for r in summary + episodes} == {record["settings_hash"]}
    version, commit, digest = record["package_version"], record["commit"], record["settings_hash"]
    assert line == f"Provenance: reqiba-sb3 {version}, commit {commit}, settings hash {digest}."
    assert "seeds 40..42" in printed
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files left

    # the CLI numbers are the Python API's numbers for the same config and seeds
    cfg = ReqibaConfig(episode_steps=20, area_m=3000.0, n_interferers=30)
    api = evaluate_schemes(cfg, ["closest", "random", "optimum"], [40, 41, 42])
    for row, api_row in zip(summary, api.rows, strict=True):
        assert float(row["throughput_mean"]) == api_row["throughput_mean"]

    # the summary rebuilt from episodes.csv alone is the same, with the same settings hash
    before = (out / "summary.csv").read_text()
    rebuild_summary(out, cfg)
    assert (out / "summary.csv").read_text() == before
    rebuilt = json.loads((out / "provenance.json").read_text())
    assert rebuilt["settings_hash"] == record["settings_hash"] and "episodes.csv" in rebuilt["inputs"]
    # another scenario is another hash
    rebuild_summary(out, cfg.replace(uav_height_m=50.0))
    assert json.loads((out / "provenance.json").read_text())["settings_hash"] != record["settings_hash"]


def test_evaluate_config_file_and_flag_override(tmp_path) -> None:
    cfg_file = tmp_path / "scenario.yaml"
    cfg_file.write_text("uav_height_m: 50\nhandover_penalty: 0.2\nepisode_steps: 20\nn_interferers: 30\n")
    json_file = tmp_path / "scenario.json"
    json_file.write_text(
        json.dumps({"uav_height_m": 50, "handover_penalty": 0.2, "episode_steps": 20, "n_interferers": 30})
    )
    train_file = tmp_path / "train.yml"  # a `reqiba train` settings file: its env mapping applies
    train_file.write_text(
        "env:\n  uav_height_m: 50\n  handover_penalty: 0.2\n  episode_steps: 20\n"
        "  n_interferers: 30\nepisodes: 300\nseed: 4\n"
    )
    runs = {}
    for name, extra in (
        ("yaml", ["--config", str(cfg_file)]),
        ("json", ["--config", str(json_file)]),
        ("train", ["--config", str(train_file)]),
        ("env", ["--env", "uav_height_m=50", "handover_penalty=0.2", "episode_steps=20", "n_interferers=30"]),
        (
            "flags",
            ["--uav-height-m", "50", "--handover-penalty", "0.2", "--episode-steps", "20", "--n-interferers", "30"],
        ),
        ("override", ["--config", str(cfg_file), "--handover-penalty", "1.0"]),
    ):
        out = tmp_path / name
        assert (
            main(
                [
                    "evaluate",
                    "--schemes",
                    "omni_sinr",
                    "--episodes",
                    "2",
                    "--no-optimum",
                    "--no-progress",
                    "--out-dir",
                    str(out),
                    *extra,
                ]
            )
            == 0
        )
        runs[name] = read_csv(out / "summary.csv")[0]["throughput_mean"]
    assert runs["yaml"] == runs["json"] == runs["train"] == runs["env"] == runs["flags"]
    assert float(runs["override"]) > float(runs["yaml"])  # tau = 1 removes the handover penalty


def test_evaluate_errors(tmp_path, capsys) -> None:
    base = ["evaluate", "--episodes", "1", "--no-progress", "--out-dir", str(tmp_path)]
    assert main([*base, "--schemes", "nearest"]) == 2
    assert re.search(r"unknown scheme\(s\) \['nearest'\]", capsys.readouterr().err)
    assert main([*base, "--schemes", "closest", "--handover-penalty", "1.5"]) == 2
    assert re.search("handover_penalty=1.5 is out of range", capsys.readouterr().err)
    assert main([*base, "--schemes", "none"]) == 2
    assert re.search("nothing to evaluate", capsys.readouterr().err)
    assert main([*base, "--schemes", "none", "--model", str(tmp_path / "nope.zip")]) == 2
    assert re.search("model file not found", capsys.readouterr().err)
    bad = tmp_path / "bad.yaml"
    bad.write_text("- just\n- a list\n")
    assert main([*base, "--schemes", "closest", "--config", str(bad)]) == 2
    assert re.search("must hold a mapping", capsys.readouterr().err)
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("uav_altitude: 10\n")
    assert main([*base, "--schemes", "closest", "--config", str(unknown)]) == 2
    assert re.search("unknown ReqibaConfig field", capsys.readouterr().err)
    assert main([*base, "--schemes", "closest", "--env", "uav_height_m"]) == 2
    assert re.search("--env entry 'uav_height_m' is invalid", capsys.readouterr().err)
    assert (
        main(["evaluate", "--episodes", "0", "--schemes", "closest", "--no-progress", "--out-dir", str(tmp_path)]) == 2
    )
    assert re.search("--episodes=0", capsys.readouterr().err)


def test_evaluate_removes_what_a_killed_run_left(tmp_path, kill_while_writing) -> None:
    out = tmp_path / "res"
    kill_while_writing(out / "summary.csv", "scheme,episodes\nclos")
    assert len([p for p in out.iterdir() if p.name.startswith(".summary.csv.")]) == 1  # the kill's leftover
    assert (
        main(["evaluate", "--schemes", "closest", "--episodes", "1", "--no-optimum", "--out-dir", str(out), *FAST]) == 0
    )
    assert sorted(p.name for p in out.iterdir()) == ["episodes.csv", "provenance.json", "summary.csv", "summary.md"]
