"""rl-zoo3 configs (stock DQN and DoubleDQN entry point), `reqiba train` and the training API's checks,
scientific notation in user values, atomic model saving."""

from __future__ import annotations

import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

from reqiba_sb3 import DoubleDQN, ReqibaConfig
from reqiba_sb3.algorithms.hyperparams import NoTrainingWarning
from reqiba_sb3.cli import train as training_cli
from reqiba_sb3.cli.args import load_config_file, parse_assignments
from reqiba_sb3.cli.ipnn_dataset import parse_overrides
from reqiba_sb3.cli.main import build_parser
from reqiba_sb3.cli.main import main as reqiba_main
from reqiba_sb3.cli.train import load_settings_file, resolve
from reqiba_sb3.config.bounds import MEMORY_BUDGET_BYTES, check_replay_memory, transition_bytes
from reqiba_sb3.config.variants import INTERFERENCE_MODES
from reqiba_sb3.envs import ReqibaEnv
from reqiba_sb3.policies import IPNNWeightsError, default_weights_path
from reqiba_sb3.policies.frozen_stage import reduced_space, with_features_key
from reqiba_sb3.training import PRESETS, make_model, save_model, train

ROOT = Path(__file__).resolve().parents[1]
TINY = ["-n", "300", "-params", "learning_starts:100", "batch_size:32", "--eval-freq", "-1", "--seed", "0"]


def run(args: list[str], cwd: Path) -> str:
    out = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, check=False, timeout=600)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-4000:]
    return out.stdout


@pytest.mark.integration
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


def test_reqiba_train_defaults_to_the_fast_preset_and_says_what_it_costs(capsys: pytest.CaptureFixture[str]) -> None:
    from reqiba_sb3.cli.main import build_parser
    from reqiba_sb3.cli.train import resolve
    from reqiba_sb3.training.presets import estimated_seconds, format_duration

    parser = build_parser(["train"])
    settings = resolve(parser.parse_args(["train"]))
    assert (settings["preset_name"], settings["preset_defaulted"]) == ("fast", True)
    settings = resolve(parser.parse_args(["train", "--preset", "paper"]))
    assert (settings["preset_name"], settings["preset_defaulted"]) == ("paper", False)
    # 500 fast episodes at 0.18 s, 2000 paper episodes at 0.75 s; halved with 50-step episodes.
    assert estimated_seconds("fast", 500) == pytest.approx(90.0)
    assert estimated_seconds("paper", 2000, episode_steps=50) == pytest.approx(750.0)
    assert [format_duration(s) for s in (42.4, 90.0, 1500.0, 11_880.0)] == ["42 s", "1.5 min", "25.0 min", "3.3 h"]
    # A refusal comes before anything is printed.
    assert reqiba_main(["train", "--episodes", "1", "--env", "episode_steps=5", "--output", "/dev/null/m.zip"]) == 2
    assert "Training" not in capsys.readouterr().out


def test_reqiba_train_prints_preset_episodes_and_estimate_first(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["train", "--episodes", "2", "--env", "episode_steps=10", "--no-progress-bar"]
    assert reqiba_main([*argv, "--output", str(tmp_path / "m.zip"), "--tensorboard-log", str(tmp_path / "tb")]) == 0
    first, second = capsys.readouterr().out.splitlines()[:2]
    assert first.startswith("Training REQIBA (IPNN+DDQN) (fast preset, the default; 2 episodes, seed 0)"), first
    # fast: 0.18 s per 100-decision episode -> 2 x 10 decisions = 0.036 s; paper: 2000 x 0.075 s = 150 s
    assert second.startswith("Estimated time: about 0 s on a 2-core machine"), second
    assert second.endswith("; --preset paper (the paper's Table II, 2000 episodes) takes about 2.5 min"), second
    assert reqiba_main([*argv, "--preset", "fast", "--output", str(tmp_path / "m.zip")]) == 0
    first, second = capsys.readouterr().out.splitlines()[:2]
    assert first.startswith("Training REQIBA (IPNN+DDQN) (fast preset; 2 episodes, seed 0)"), first
    assert "--preset paper" not in second, second


def test_reqiba_train_rejects_bad_settings(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # One line each, status 2 (tests/test_cli_errors.py has the other cases).
    bad = tmp_path / "bad.yml"
    bad.write_text("env: {uav_height_m: 50}\nepisodez: 3\n")
    assert reqiba_main(["train", "--config", str(bad)]) == 2
    assert "unknown key(s) ['episodez']" in capsys.readouterr().err
    assert reqiba_main(["train", "--env", "handover_penalty=3"]) == 2
    assert "handover_penalty=3" in capsys.readouterr().err
    assert reqiba_main(["train", "--hyperparams", "batch_size"]) == 2
    assert "--hyperparams entry 'batch_size' is invalid" in capsys.readouterr().err


def test_scientific_notation_is_a_number_everywhere(tmp_path: Path) -> None:
    assert parse_assignments(["noise_w=8e-13", "learning_rate=1e-4", "n=1E+3", "name=abc"], "--env") == {
        "noise_w": 8e-13,
        "learning_rate": 1e-4,
        "n": 1000.0,
        "name": "abc",
    }
    scenario = tmp_path / "scenario.yml"
    scenario.write_text("noise_w: 8e-13\nbs_power_w: 4e1\n")
    assert ReqibaConfig.from_dict(load_config_file(scenario)) == ReqibaConfig(noise_w=8e-13, bs_power_w=40.0)
    settings = tmp_path / "train.yml"
    settings.write_text("env:\n  noise_w: 8e-13\nhyperparams:\n  learning_rate: 1e-4\n")
    loaded = load_settings_file(str(settings))
    assert loaded["env"]["noise_w"] == 8e-13 and loaded["hyperparams"]["learning_rate"] == 1e-4
    assert parse_overrides(["noise_w=9e-13"]).noise_w == 9e-13  # reqiba ipnn-dataset --set
    assert yaml.safe_load("x: 8e-13") == {"x": "8e-13"}  # PyYAML's own loader is left as it is


def test_the_yaml_loader_imports_without_torch() -> None:
    code = "import sys, reqiba_sb3.common.yaml_loader, reqiba_sb3.cli.args; assert 'torch' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, timeout=120)


def test_reqiba_train_field_flags_override_env_and_settings(tmp_path: Path) -> None:
    settings = tmp_path / "train.yml"
    settings.write_text("env: {uav_height_m: 60, episode_steps: 20, noise_w: 1e-12}\npreset: fast\n")
    args = build_parser(["train"]).parse_args(
        [
            "train",
            "--config",
            str(settings),
            "--env",
            "uav_height_m=70",
            "bs_height_m=25",
            "--bs-height-m",
            "35",
            "--noise-w",
            "8e-13",
            "--interference",
            "none",
            "--hyperparams",
            "learning_rate=1e-4",
        ]
    )
    resolved = resolve(args)
    cfg = resolved["config"]
    assert (cfg.uav_height_m, cfg.bs_height_m, cfg.noise_w, cfg.episode_steps) == (70.0, 35.0, 8e-13, 20)
    assert resolved["interference"] == "none" and resolved["overrides"] == {"learning_rate": 1e-4}
    assert resolved["output"] == "models/reqiba_none_seed0.zip" and resolved["n_envs"] == 1


def test_cli_choices_come_from_presets_and_interference_modes(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(training_cli, "PRESETS", {**PRESETS, "tiny": PRESETS["fast"]})
    monkeypatch.setattr(training_cli, "INTERFERENCE_MODES", (*INTERFERENCE_MODES, "other"))
    args = build_parser(["train"]).parse_args(["train", "--preset", "tiny", "--interference", "other"])
    assert (args.preset, args.interference) == ("tiny", "other")


def test_failed_save_leaves_no_file(tmp_path: Path) -> None:
    def broken(path: str) -> None:
        Path(path).write_bytes(b"half a zip")
        raise OSError("disk full")

    model = make_model(ReqibaConfig(episode_steps=20, n_interferers=20), preset_name="fast")
    model.save = broken  # type: ignore[method-assign]
    target = tmp_path / "model.zip"
    with pytest.raises(OSError, match="disk full"):
        save_model(model, target)
    assert not target.exists() and list(tmp_path.iterdir()) == []


TINY_ENV = ReqibaConfig(episode_steps=20, n_interferers=20)


def test_ipnn_weights_of_another_channel_are_refused_before_training(tmp_path: Path) -> None:
    match = r'trained for alpha_los=2\.1, the scenario has alpha_los=3\.0: .*"reqiba ipnn-train --set alpha_los=3\.0 '
    with pytest.raises(IPNNWeightsError, match=match):
        make_model(ReqibaConfig(alpha_los=3.0, episode_steps=20), preset_name="fast")
    assert issubclass(IPNNWeightsError, ValueError)  # one line from the CLI
    model = make_model(ReqibaConfig(alpha_los=3.0, episode_steps=20), preset_name="fast", interference="none")
    assert model.policy.q_net.features_extractor.ipnn is None  # the ablation without IPNN needs no weights
    # the scenario's ipnn_weights are the ones the extractor loads
    weights = tmp_path / "ipnn.safetensors"
    shutil.copy(default_weights_path(), weights)
    model = make_model(TINY_ENV.replace(ipnn_weights=str(weights)), preset_name="fast")
    for net in (model.policy.q_net, model.policy.q_net_target):
        assert net.features_extractor.ipnn.metadata["path"] == str(weights)


def test_bad_hyperparameters_are_refused_by_the_python_api() -> None:
    with pytest.raises(ValueError, match=r"hyperparameter gamma=5 is invalid: allowed a number in \[0, 1\]"):
        train(TINY_ENV, episodes=1, overrides={"gamma": 5})
    with pytest.raises(ValueError, match=r"unknown ReqibaPolicy keyword argument\(s\) \['net_arc'\]"):
        make_model(TINY_ENV, policy_kwargs={"net_arc": [64]})
    with pytest.raises(ValueError, match=r"policy_kwargs net_arch=\[64, 0\] is invalid"):
        make_model(TINY_ENV, policy_kwargs={"net_arch": [64, 0]})
    with pytest.raises(ValueError, match="conflicts with interference='ipnn'"):
        make_model(TINY_ENV, policy_kwargs={"features_extractor_kwargs": {"interference": "raw"}})
    with pytest.raises(ValueError, match=r"n_envs=0 is invalid"):
        make_model(TINY_ENV, n_envs=0)
    with pytest.raises(TypeError, match="variant"):
        make_model(TINY_ENV, preset_name="fast", variant="none")  # one name: interference
    assert make_model(TINY_ENV, preset_name="fast", interference="none").reqiba_interference == "none"


def _allocated_bytes(buffer: object) -> int:
    arrays = [v for v in vars(buffer).values() if isinstance(v, np.ndarray)]
    arrays += [a for v in vars(buffer).values() if isinstance(v, dict) for a in v.values() if isinstance(a, np.ndarray)]
    return sum(a.nbytes for a in arrays)


@pytest.mark.parametrize(("cache", "per_transition"), [(True, 692), (False, 30_356)])
def test_replay_memory_is_bounded_by_the_per_transition_size(cache: bool, per_transition: int) -> None:
    space = ReqibaEnv(ReqibaConfig()).observation_space
    # cached frozen stage: i_zeta and the 32 features instead of 3 x 10 x 125 floats, twice
    estimate = transition_bytes(with_features_key(reduced_space(space), 32) if cache else space)
    assert estimate == per_transition
    hyper = {"buffer_size": 1000, "cache_frozen_features": cache}
    model = make_model(ReqibaConfig(episode_steps=20), preset_name="fast", overrides=hyper)
    # what SB3 really allocates, plus the buffer's write counts (8 bytes per slot, for the target-Q cache)
    counts = getattr(model.replay_buffer, "write_count", None)  # SB3's own buffer (raw observations) has none
    assert _allocated_bytes(model.replay_buffer) == 1000 * per_transition + (0 if counts is None else counts.nbytes)
    limit = MEMORY_BUDGET_BYTES // per_transition
    check_replay_memory(limit, per_transition)
    with pytest.raises(ValueError, match=rf"buffer_size={limit + 1} is too large: .* allowed buffer_size <= {limit}"):
        check_replay_memory(limit + 1, per_transition)
    with pytest.raises(ValueError, match=rf"allowed buffer_size <= {limit}$"):
        make_model(ReqibaConfig(episode_steps=20), preset_name="fast", overrides={**hyper, "buffer_size": 10 * limit})


@pytest.mark.parametrize(("episodes", "updates"), [(5, False), (6, True)])
def test_the_no_training_warning_matches_what_sb3_does(episodes: int, updates: bool) -> None:
    # fast preset with learning_starts=100 on 20-step episodes: SB3 trains once more than 100 steps are done
    overrides = {"learning_starts": 100, "batch_size": 16}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = train(TINY_ENV, episodes=episodes, preset_name="fast", overrides=overrides)
    warned = [w for w in caught if issubclass(w.category, NoTrainingWarning)]
    assert (result.model._n_updates > 0) == updates
    assert len(warned) == (0 if updates else 1)
    if warned:
        assert "100 env steps (5 episodes x 20 steps) do not pass learning_starts=100" in str(warned[0].message)
