"""Model files: what they carry (scenario, settings, tensors, weights), how they reload, and the scenario checks."""

from __future__ import annotations

import inspect
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from model_file_crafting import CFG, TINY, info_of, observations, q_values, rewrite, trained_model
from stable_baselines3 import DQN

from reqiba_sb3 import DoubleDQN, ReqibaConfig
from reqiba_sb3.baselines import make_env
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.evaluation import evaluate_schemes
from reqiba_sb3.evaluation.models import ModelScheme, describe_scenario, evaluation_config
from reqiba_sb3.ipnn.weights import EMBEDDED_PREFIX, read_weights, write_weights
from reqiba_sb3.model_files import (
    FORMAT_VERSION,
    TENSORS_ENTRY,
    ModelFileError,
    load_model,
    load_model_file,
    read_model_info,
    save_model,
    scenario_differences,
)
from reqiba_sb3.model_files.settings import ATTRIBUTE_OF, POLICY_DERIVED, algorithm_keywords
from reqiba_sb3.policies import ReqibaPolicy, default_weights_path
from reqiba_sb3.training import make_model

SEEDS = [3, 4]


@pytest.fixture(scope="module")
def trained() -> DoubleDQN:
    """A REQIBA model trained three episodes at 50 m."""
    return trained_model()


# ------------------------------------------------------------------------------------ what a file carries
def test_a_model_reloads_with_the_same_q_values_settings_and_scenario(trained: DoubleDQN, tmp_path: Path) -> None:
    path = save_model(trained, tmp_path / "m")
    assert path.suffix == ".zip"
    info = info_of(path)
    assert info["format_version"] == FORMAT_VERSION and info["config"] == CFG.to_dict()
    assert info["interference"] == "ipnn" and info["algorithm"]["class"] == "DoubleDQN"
    assert info["algorithm"]["kwargs"]["train_freq"] == [4, "step"] and info["algorithm"]["kwargs"]["seed"] == 0
    assert info["policy"]["kwargs"]["activation_fn"] == {"class": "ReLU"}
    loaded, read = load_model_file(path)
    obs = observations()
    np.testing.assert_array_equal(q_values(loaded, obs), q_values(trained, obs))
    assert read.config == CFG and read.interference == "ipnn" and read_model_info(path).config == CFG
    assert loaded.reqiba_config == CFG.to_dict() and loaded.reqiba_interference == "ipnn"
    for name in ("gamma", "batch_size", "exploration_schedule_name", "target_update_episodes", "train_freq", "seed"):
        assert getattr(loaded, name) == getattr(trained, name), name
    assert loaded.replay_buffer_class is trained.replay_buffer_class
    assert ModelScheme.from_file(path).config == CFG
    # SB3's own loader still reads the file (for trusted files), with the same Q-values.
    np.testing.assert_array_equal(q_values(DoubleDQN.load(path), obs), q_values(trained, obs))


def test_every_keyword_is_recorded(trained: DoubleDQN, tmp_path: Path) -> None:
    """A new DoubleDQN or ReqibaPolicy keyword is recorded without a line in the loader: this fails
    when it is neither an attribute of the same name nor in ATTRIBUTE_OF, nor saved by the policy."""
    info = info_of(save_model(trained, tmp_path / "m.zip"))
    assert sorted(info["algorithm"]["kwargs"]) == algorithm_keywords(DoubleDQN)
    assert set(ATTRIBUTE_OF) <= set(algorithm_keywords(DoubleDQN))
    policy_names = set(inspect.signature(ReqibaPolicy.__init__).parameters) - POLICY_DERIVED
    assert set(info["policy"]["kwargs"]) == policy_names


@pytest.mark.parametrize("interference", ["none", "raw"])
def test_ablation_models_reload(interference: str, tmp_path: Path) -> None:
    model = trained_model(episodes=2, interference=interference)
    loaded = load_model(save_model(model, tmp_path / f"{interference}.zip"))
    obs = observations()
    np.testing.assert_array_equal(q_values(loaded, obs), q_values(model, obs))
    assert loaded.reqiba_interference == interference and loaded.replay_buffer_class is model.replay_buffer_class


def test_policy_options_reload(tmp_path: Path) -> None:
    model = make_model(
        CFG,
        preset_name="fast",
        overrides=TINY,
        policy_kwargs={"net_arch": [24, 12], "dueling": False, "activation_fn": __import__("torch").nn.Tanh},
    )
    loaded = load_model(save_model(model, tmp_path / "plain.zip"))
    obs = observations()
    np.testing.assert_array_equal(q_values(loaded, obs), q_values(model, obs))
    assert loaded.policy.dueling is False and loaded.policy_kwargs["net_arch"] == [24, 12]


def test_sb3s_policy_and_algorithm_reload(
    untrained_dqn: Callable[[gym.Env], DoubleDQN], tiny_dqn: Callable[..., DQN], tmp_path: Path
) -> None:
    obs = observations()
    model = untrained_dqn(make_env(CFG))
    loaded = load_model(save_model(model, tmp_path / "mlp.zip"))
    np.testing.assert_array_equal(q_values(loaded, obs), q_values(model, obs))
    assert loaded.reqiba_interference is None and loaded.reqiba_config == CFG.to_dict()
    # a plain SB3 DQN loads as a DoubleDQN without double targets (the same algorithm)
    plain = tiny_dqn(make_env(CFG))
    plain.learn(30)
    loaded = load_model(save_model(plain, tmp_path / "dqn.zip"))
    np.testing.assert_array_equal(q_values(loaded, obs), q_values(plain, obs))
    assert isinstance(loaded, DoubleDQN) and loaded.double_q is False and loaded.train_freq == plain.train_freq


def test_a_loaded_model_saves_and_reloads_again(trained: DoubleDQN, tmp_path: Path) -> None:
    once = load_model(save_model(trained, tmp_path / "once.zip"))
    twice = load_model(save_model(once, tmp_path / "twice.zip"))
    obs = observations()
    np.testing.assert_array_equal(q_values(twice, obs), q_values(trained, obs))


def test_what_cannot_be_saved_is_named(trained: DoubleDQN, tmp_path: Path) -> None:
    scenario = trained.reqiba_config
    try:
        trained.learning_rate = lambda progress: 1e-3 * progress  # a schedule: no JSON form
        with pytest.raises(ValueError, match=r"learning_rate=<function .* cannot be recorded in a model file"):
            save_model(trained, tmp_path / "schedule.zip")
        trained.learning_rate = 1e-3
        del trained.reqiba_config
        trained.env = None
        with pytest.raises(ValueError, match=r"scenario is unknown: call .*attach_scenario"):
            save_model(trained, tmp_path / "unknown.zip")
    finally:
        trained.reqiba_config = scenario
    assert not list(tmp_path.iterdir())  # nothing half-written


# ------------------------------------------------------------------------------------ the scenario
def test_conflicting_scenario_is_refused_naming_the_fields(trained: DoubleDQN, tmp_path: Path) -> None:
    path = save_model(trained, tmp_path / "m50.zip")
    other = CFG.replace(uav_height_m=100.0, handover_penalty=0.8)
    scheme = ModelScheme.from_file(path)
    with pytest.raises(ValueError, match=r"model 'm50' \(.*m50.zip\) was trained on another scenario") as err:
        evaluate_schemes(other, [scheme], SEEDS, optimum=False)
    text = str(err.value)
    assert "uav_height_m: model 50.0, evaluation 100.0" in text
    assert "handover_penalty: model 0.5, evaluation 0.8" in text
    assert "allow_config_change=True" in text and "--allow-config-change" in text
    assert "episode_steps" not in text  # only the differing fields
    with pytest.raises(ValueError, match="uav_height_m: model 50.0, evaluation 100.0"):
        evaluation_config([scheme], {"uav_height_m": 100.0})
    assert evaluation_config([scheme]) == CFG
    assert evaluation_config([scheme], {"uav_height_m": 50}) == CFG
    assert describe_scenario(CFG) == "area_m=3000.0, uav_height_m=50.0, episode_steps=12, n_interferers=20"
    # Allowed: the model's scenario with the asked change, and the model plays it as it would in memory.
    changed = evaluation_config([scheme], {"uav_height_m": 100.0}, allow_config_change=True)
    assert scenario_differences(CFG, changed) == {"uav_height_m": (50.0, 100.0)}
    result = evaluate_schemes(changed, [scheme], SEEDS, optimum=False)
    direct = evaluate_schemes(changed, [ModelScheme(trained, "m50", allow_config_change=True)], SEEDS, optimum=False)
    assert list(result.values("m50", "throughput")) == list(direct.values("m50", "throughput"))


def test_models_of_different_scenarios(trained: DoubleDQN, tmp_path: Path) -> None:
    a = ModelScheme.from_file(save_model(trained, tmp_path / "a.zip"))
    trained.reqiba_config = CFG.replace(beamwidth_deg=60.0).to_dict()
    try:
        b = ModelScheme.from_file(save_model(trained, tmp_path / "b.zip"))
    finally:
        trained.reqiba_config = CFG.to_dict()
    with pytest.raises(ValueError, match=r"model 'a' .* and model 'b' .* different scenarios \(beamwidth_deg: 'a' 45"):
        evaluation_config([a, b])
    assert evaluation_config([a, b], CFG, allow_config_change=True) == CFG


def test_model_with_custom_weights_evaluates_after_the_file_is_deleted(tmp_path: Path) -> None:
    """The scenario's weights are embedded and used from memory: no file is written anywhere."""
    weights = tmp_path / "custom.safetensors"
    shutil.copyfile(default_weights_path(), weights)
    config = CFG.replace(ipnn_weights=str(weights), candidate_rule="predicted_sinr")
    model = trained_model(config, episodes=2)
    path = save_model(model, tmp_path / "custom.zip")
    before = evaluate_schemes(config, [ModelScheme(model, "m")], SEEDS, optimum=False).values("m", "throughput")
    weights.unlink()
    with pytest.raises(ReqibaFileError, match=r"ipnn_weights='.*custom.safetensors': does not exist"):
        save_model(model, tmp_path / "again.zip")  # saving needs the file (it is copied into the zip)
    listing = sorted(tmp_path.rglob("*"))
    scheme = ModelScheme.from_file(path, "m")
    assert sorted(tmp_path.rglob("*")) == listing  # nothing written
    # the copy equals the shipped file: the loaded scenario names the shipped weights
    assert scheme.config == config.replace(ipnn_weights=None)
    after = evaluate_schemes(evaluation_config([scheme]), [scheme], SEEDS, optimum=False).values("m", "throughput")
    assert list(after) == list(before)
    # other weights than the shipped ones are named by their digest, in memory
    shipped = read_weights(None)  # the same network, another training record: other bytes
    other = write_weights(
        tmp_path / "other.safetensors",
        shipped.tensors,
        shipped.architecture,
        ReqibaConfig.from_dict(shipped.config),
        {**shipped.training, "note": "a copy"},
    )
    model.reqiba_config = config.replace(ipnn_weights=str(other)).to_dict()
    again = ModelScheme.from_file(save_model(model, tmp_path / "other.zip"), "m")
    other.unlink()
    assert again.config.ipnn_weights.startswith(EMBEDDED_PREFIX)
    after = evaluate_schemes(again.config, [again], SEEDS, optimum=False).values("m", "throughput")
    assert list(after) == list(before)
    reloaded = ModelScheme.from_file(save_model(again.model, tmp_path / "again.zip"), "m")  # saves from memory
    assert reloaded.config == again.config


def test_stored_scenario_is_validated(trained: DoubleDQN, tmp_path: Path) -> None:
    path = save_model(trained, tmp_path / "m.zip")
    bad = rewrite(path, tmp_path / "bad.zip", info=lambda i: i["config"].update(uav_height_m=-5))
    with pytest.raises(ModelFileError, match=r"reqiba.json: the stored scenario is invalid: uav_height_m=-5"):
        load_model(bad)
    # a scenario whose spaces are not the model's: the tensors do not fit the model it builds
    bad = rewrite(path, tmp_path / "bad2.zip", info=lambda i: i["config"].update(n_candidates=6))
    with pytest.raises(ModelFileError, match=rf"entry '{TENSORS_ENTRY}' does not match the model its settings build"):
        load_model(bad)


def test_a_model_is_not_played_on_a_channel_its_ipnn_was_not_trained_for(trained: DoubleDQN, tmp_path: Path) -> None:
    """Even with allow_config_change: the frozen IPNN's estimates would be those of another channel."""
    scheme = ModelScheme.from_file(save_model(trained, tmp_path / "m.zip"), "m", allow_config_change=True)
    other = CFG.replace(alpha_los=3.0)
    with pytest.raises(
        ValueError,
        match=r"model 'm' .* cannot be evaluated on this scenario: its frozen IPNN was "
        r"trained for another config: trained for alpha_los=2\.1, the scenario has alpha_los=3\.0: "
        r'train matching weights with "reqiba ipnn-train --set alpha_los=3\.0',
    ):
        evaluate_schemes(other, [scheme], SEEDS, optimum=False)
    # another height is fine: the IPNN takes the height as an input
    evaluate_schemes(CFG.replace(uav_height_m=80.0), [scheme], SEEDS, optimum=False)
    # an ablation without IPNN has nothing to mismatch
    none = make_model(CFG, preset_name="fast", overrides=TINY, seed=0, interference="none")
    ModelScheme(none, "none", allow_config_change=True).check_ipnn_channel(other)


def test_the_loader_reads_only_its_entries(trained: DoubleDQN, tmp_path: Path) -> None:
    """SB3's entries may be dropped: load_model never reads them."""
    path = save_model(trained, tmp_path / "m.zip")
    with zipfile.ZipFile(path) as archive:
        sb3 = [n for n in archive.namelist() if not (n == "reqiba.json" or n.startswith("reqiba/"))]
    bare = rewrite(path, tmp_path / "bare.zip", entries=dict.fromkeys(sb3))
    obs = observations()
    np.testing.assert_array_equal(q_values(load_model(bare), obs), q_values(trained, obs))


def test_a_training_config_override_reaches_the_loaded_model(tmp_path: Path) -> None:
    config = ReqibaConfig(area_m=3000.0, episode_steps=12, n_interferers=20, n_candidates=6)
    model = trained_model(config, episodes=2)
    loaded = load_model(save_model(model, tmp_path / "six.zip"))
    assert loaded.action_space.n == 6
    np.testing.assert_array_equal(q_values(loaded, observations(config)), q_values(model, observations(config)))


def test_a_constant_schedule_learning_rate_is_recorded_as_its_value(trained: DoubleDQN, tmp_path: Path) -> None:
    """rl-zoo3 passes a constant learning rate as SB3's ``ConstantSchedule``: recorded as its float, and a
    schedule that is not constant is refused by name."""
    from stable_baselines3.common.utils import ConstantSchedule, FloatSchedule, LinearSchedule

    saved = trained.learning_rate
    try:
        trained.learning_rate = FloatSchedule(ConstantSchedule(2e-3))
        path = save_model(trained, tmp_path / "zoo.zip")
        assert info_of(path)["algorithm"]["kwargs"]["learning_rate"] == 2e-3
        loaded = load_model(path)
        assert loaded.learning_rate == 2e-3 and loaded.lr_schedule(0.3) == 2e-3
        np.testing.assert_array_equal(q_values(loaded, observations()), q_values(trained, observations()))
        trained.learning_rate = LinearSchedule(1e-3, 1e-4, 0.5)
        with pytest.raises(ValueError, match=r"learning_rate=LinearSchedule.* cannot be recorded"):
            save_model(trained, tmp_path / "linear.zip")
    finally:
        trained.learning_rate = saved
