"""``reqiba demo`` answers first: the shipped models (safe entries only, provenance checked) beat the
closest BS on held-out episodes, regenerating them is deterministic and loses nothing the policy needs,
and the demo prints the first comparison, then trains and evaluates every agent of ``DEMO_AGENTS``."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th

from reqiba_sb3 import DoubleDQN
from reqiba_sb3.cli.main import USAGE_ERROR, main
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.evaluation import DEFAULT_SEED, ModelScheme, evaluate_schemes
from reqiba_sb3.experiments.demo.models import (
    DEMO_AGENTS,
    SHIPPED_PRESET,
    DemoAgent,
    read_provenance,
    regenerate,
    shipped_model_path,
    write_safe_copy,
)
from reqiba_sb3.model_files import INFO_ENTRY, TENSORS_ENTRY, load_model_file

HELD_OUT = range(DEFAULT_SEED, DEFAULT_SEED + 10)


@pytest.mark.parametrize("agent", DEMO_AGENTS, ids=lambda a: a.name)
def test_shipped_models_match_their_provenance_and_beat_closest(agent: DemoAgent) -> None:
    record = read_provenance(agent)  # checks the file's sha256
    path = shipped_model_path(agent)
    assert path.stat().st_size < 1_000_000
    with zipfile.ZipFile(path) as archive:
        assert sorted(archive.namelist()) == [INFO_ENTRY, TENSORS_ENTRY]  # nothing pickled
    model, info = load_model_file(path)
    assert info.config == agent.config and info.interference == agent.interference
    preset = agent.preset or SHIPPED_PRESET
    assert (record["preset"], record["seed"], record["episodes"]) == (preset, 0, 500)
    assert record["train_command"].startswith(f"reqiba train --preset {preset} --seed 0")
    result = evaluate_schemes(agent.config, {"shipped": ModelScheme(model), "closest": "closest"}, HELD_OUT)
    # a trained policy: 1.74x (paper candidates) and 2.5x (predicted-SINR) the closest BS over 100 episodes
    assert result.row("shipped")["normalised_throughput_ratio_of_means"] > 1.4


def test_regenerating_is_deterministic_and_keeps_what_the_policy_needs(tmp_path: Path) -> None:
    agent = DEMO_AGENTS[0]
    first = regenerate([agent], tmp_path / "a", episodes=12)
    again = regenerate([agent], tmp_path / "b", episodes=12)
    assert first[0].read_bytes() == again[0].read_bytes()
    record = read_provenance(agent, tmp_path / "a")
    assert record["episodes"] == 12 and record["command"].endswith("--agents reqiba --episodes 12")
    assert record["git_commit"] and set(record) >= {"torch", "stable_baselines3", "train_seconds", "bytes"}
    # the cut file acts like SB3's full file (read with SB3's own loader: our test's own file)
    full = agent.train(SHIPPED_PRESET, 0, 12, output=tmp_path / "full.zip").model_path
    assert full is not None
    cut = write_safe_copy(full, tmp_path / "cut.zip")
    assert cut.stat().st_size < 0.5 * full.stat().st_size
    sb3 = DoubleDQN.load(full, device="cpu")
    safe, _ = load_model_file(cut)
    obs = {k: np.stack([v.sample() for _ in range(8)]) for k, v in sb3.observation_space.spaces.items()}
    with th.no_grad():
        q_sb3 = sb3.q_net(sb3.policy.obs_to_tensor(obs)[0])
        q_safe = safe.q_net(safe.policy.obs_to_tensor(obs)[0])
    assert th.equal(q_sb3, q_safe)
    # a changed file no longer matches its provenance; a provenance file without its keys is refused
    with first[0].open("ab") as f:
        f.write(b"\0")
    with pytest.raises(ReqibaFileError, match="does not match the sha256"):
        read_provenance(agent, tmp_path / "a")
    provenance = tmp_path / "b" / "demo_reqiba.json"
    provenance.write_text(json.dumps({k: v for k, v in record.items() if k != "seed"}))
    with pytest.raises(ReqibaFileError, match=r"lacks \['seed'\]"):
        read_provenance(agent, tmp_path / "b")


def test_demo_prints_the_first_comparison_of_the_shipped_models(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["demo", "--no-train", "--first-episodes", "2", "--out-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].startswith("[1/1] The models shipped with the package")
    for agent in DEMO_AGENTS:
        preset = agent.preset or SHIPPED_PRESET
        assert any(line.strip().startswith(f"{agent.title}: preset '{preset}', seed 0, 500 training") for line in lines)
    rows = [line.split("|")[1].strip() for line in lines if line.startswith("| ") and "episodes" not in line]
    titles = [a.title for a in DEMO_AGENTS]
    assert rows[:3] == [titles[0], titles[1], "Genie greedy (predicted-SINR candidates)"]
    assert rows[-1] == "optimum" and "closest" in rows
    assert "held-out: 2 episodes (reset seeds 2000000..2000001, never trained on); shipped models" in out
    assert "First comparison after" in out
    # nothing trained; the first comparison's tables only, the printed table's rows
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shipped"]
    summary = (tmp_path / "shipped" / "summary.md").read_text()
    assert [line.split("|")[1].strip() for line in summary.splitlines() if line.startswith("| ")][1:] == rows
    assert "Provenance: reqiba-sb3" in summary


def test_demo_trains_and_evaluates_every_agent(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["demo", "--episodes", "3", "--eval-episodes", "2", "--first-episodes", "0", "--out-dir", str(tmp_path)]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    # no library warning (matplotlib's "The figure layout has changed to tight", ...) reaches the user (the CLI
    # prints one as "reqiba demo: warning: ..."); ours for 3 episodes too few to learn from is expected
    warned = [line for line in err.splitlines() if "warning:" in line and "no gradient step will happen" not in line]
    assert warned == []
    # the progress of training and evaluation is on standard error, in one style; the results on standard output
    assert "training: 100% (" in err and "evaluate: 100% (" in err
    assert "training:" not in out and "evaluate:" not in out
    n = len(DEMO_AGENTS) + 2
    assert out.splitlines()[0].startswith(f"[1/{n}] Training {DEMO_AGENTS[0].title}")
    assert f"[{n}/{n}] Plotting" in out
    for agent in DEMO_AGENTS:
        assert (tmp_path / f"{agent.name}.zip").is_file()
    summary = (tmp_path / "evaluation" / "summary.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in summary[1:3]] == [a.title for a in DEMO_AGENTS[:2]]
    assert (tmp_path / "demo.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--no-train", "--first-episodes", "0"], "leaves nothing to do"),
        (["--first-episodes", "-1"], "--first-episodes"),
    ],
)
def test_demo_bad_flags_are_one_line_errors(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["demo", *argv, "--out-dir", str(tmp_path)]) == USAGE_ERROR
    err = capsys.readouterr().err.strip()
    assert err.startswith("reqiba demo: error: ") and message in err and len(err.splitlines()) == 1
