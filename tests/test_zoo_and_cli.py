"""rl-zoo3 configs (stock DQN and DoubleDQN entry point), `reqiba train`, atomic model saving."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from reqiba_sb3 import DoubleDQN, ReqibaConfig
from reqiba_sb3.cli import main as reqiba_main
from reqiba_sb3.training import PRESETS, save_model

ROOT = Path(__file__).resolve().parents[1]
TINY = ["-n", "300", "-params", "learning_starts:100", "batch_size:32", "--eval-freq", "-1", "--seed", "0"]


def run(args: list[str], cwd: Path) -> str:
    out = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, check=False, timeout=600)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-4000:]
    return out.stdout


@pytest.mark.parametrize(
    ("entry", "algo", "conf"),
    [(["-m", "rl_zoo3.train"], "dqn", "dqn.yml"), (["-m", "reqiba_sb3.zoo", "train"], "double_dqn", "double_dqn.yml")],
)
def test_zoo_train_then_enjoy(tmp_path: Path, entry: list[str], algo: str, conf: str) -> None:
    common = ["--algo", algo, "--env", "Reqiba-v0", "--gym-packages", "reqiba_sb3", "-f", str(tmp_path)]
    run([*entry, *common, "-conf", str(ROOT / "zoo_configs" / conf), *TINY], tmp_path)
    saved = tmp_path / algo / "Reqiba-v0_1" / "Reqiba-v0.zip"
    assert saved.is_file()
    enjoy = ["-m", "rl_zoo3.enjoy"] if algo == "dqn" else ["-m", "reqiba_sb3.zoo", "enjoy"]
    out = run([*enjoy, *common, "--exp-id", "1", "--no-render", "-n", "120"], tmp_path)
    assert f"Loading {saved}" in out and "Episode Length 100" in out
    if algo == "double_dqn":
        model = DoubleDQN.load(saved)
        assert model.double_q and model.exploration_schedule_name == "exponential"


def test_paper_zoo_config_matches_the_paper_preset() -> None:
    zoo = yaml.safe_load((ROOT / "zoo_configs" / "double_dqn.yml").read_text())["Reqiba-v0"]
    episodes, kwargs = PRESETS["paper"]
    assert zoo["n_timesteps"] == episodes * ReqibaConfig().episode_steps
    for key, value in kwargs.items():
        assert zoo[key] == value, key
    fast = yaml.safe_load((ROOT / "zoo_configs" / "double_dqn_fast.yml").read_text())["Reqiba-v0"]
    episodes, kwargs = PRESETS["fast"]
    assert fast["n_timesteps"] == episodes * ReqibaConfig().episode_steps
    for key, value in kwargs.items():
        assert fast[key] == value, key


def test_reqiba_train_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    settings = tmp_path / "train.yml"
    settings.write_text(
        yaml.safe_dump(
            {
                "env": {"episode_steps": 20, "uav_height_m": 60},
                "preset": "fast",
                "hyperparams": {"learning_starts": 30, "batch_size": 16},
            }
        )
    )
    out = tmp_path / "m.zip"
    code = reqiba_main(
        [
            "train",
            "--config",
            str(settings),
            "--episodes",
            "4",
            "--seed",
            "2",
            "--output",
            str(out),
            "--tensorboard-log",
            str(tmp_path / "tb"),
            "--no-progress-bar",
        ]
    )
    assert code == 0 and out.is_file()
    text = capsys.readouterr().out
    assert "4 episodes in" in text and f"model: {out}" in text
    model = DoubleDQN.load(out)
    assert model.reqiba_config["uav_height_m"] == 60.0 and model.reqiba_config["episode_steps"] == 20
    assert model.batch_size == 16 and model.gamma == 0.1
    assert list((tmp_path / "tb").glob("reqiba_ipnn_*/events.out.tfevents.*"))


def test_reqiba_train_rejects_bad_settings(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yml"
    bad.write_text("env: {uav_height_m: 50}\nepisodez: 3\n")
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['episodez'\]"):
        reqiba_main(["train", "--config", str(bad)])
    with pytest.raises(ValueError, match="handover_penalty=3"):
        reqiba_main(["train", "--env", "handover_penalty=3"])
    with pytest.raises(ValueError, match="--hyperparams entry 'batch_size' is invalid"):
        reqiba_main(["train", "--hyperparams", "batch_size"])


def test_failed_save_leaves_no_file(tmp_path: Path) -> None:
    class Broken:
        def save(self, path: str) -> None:
            Path(path).write_bytes(b"half a zip")
            raise OSError("disk full")

    target = tmp_path / "model.zip"
    with pytest.raises(OSError, match="disk full"):
        save_model(Broken(), target)  # type: ignore[arg-type]
    assert not target.exists() and list(tmp_path.iterdir()) == []
