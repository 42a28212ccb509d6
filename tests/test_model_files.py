"""Model files: safe loading runs no code from the file, models carry their scenario and weights, old files load."""

from __future__ import annotations

import base64
import io
import json
import pickle
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
import torch

from reqiba_sb3 import DoubleDQN, ReqibaConfig
from reqiba_sb3.baselines import make_env
from reqiba_sb3.evaluation import evaluate_schemes
from reqiba_sb3.evaluation.models import ModelScheme, describe_scenario, evaluation_config
from reqiba_sb3.model_files import (
    CACHE_ENV,
    INFO_ENTRY,
    ModelFileError,
    load_model,
    read_model_info,
    save_model,
    scenario_differences,
)
from reqiba_sb3.policies.ipnn import default_weights_path
from reqiba_sb3.sb3_entries import SERIALIZED_KEY
from reqiba_sb3.training import make_model

CFG = ReqibaConfig(area_m=3000.0, episode_steps=12, n_interferers=20, uav_height_m=50.0)
TINY = {"buffer_size": 200, "learning_starts": 12, "batch_size": 8}
SEEDS = [3, 4]


class Payload:
    """Unpickling this creates ``marker`` (what a malicious entry would do, harmlessly)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Callable[..., Any], tuple[str, str]]:
        return open, (str(self.marker), "w")


@pytest.fixture(autouse=True)
def _cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    cache = tmp_path / "cache"
    monkeypatch.setenv(CACHE_ENV, str(cache))
    return cache


@pytest.fixture(scope="module")
def trained() -> DoubleDQN:
    """A REQIBA model trained a little at 50 m (so every state entry SB3 pickles is present)."""
    model = make_model(CFG, preset_name="fast", overrides=TINY, seed=0)
    model.learn(3 * CFG.episode_steps)
    return model


def observations(config: ReqibaConfig, n: int = 8) -> list[dict[str, np.ndarray]]:
    env = make_env(config)
    obs, _ = env.reset(seed=5)
    out = [obs]
    for t in range(n - 1):
        obs, *_ = env.step(t % config.n_candidates)
        out.append(obs)
    return out


def q_values(model: Any, obs: list[dict[str, np.ndarray]]) -> np.ndarray:
    with torch.no_grad():
        tensors = [model.policy.obs_to_tensor(o)[0] for o in obs]
        return np.concatenate([model.q_net(t).numpy() for t in tensors])


def rewrite(
    path: Path,
    out: Path,
    *,
    data: Callable[[dict[str, Any]], None] | None = None,
    entries: dict[str, bytes | None] | None = None,
) -> Path:
    """Copy a model zip, editing its ``data`` JSON and replacing (bytes) or dropping (None) entries."""
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(out, "w") as dst:
        for name in src.namelist():
            blob = src.read(name)
            if name == "data" and data is not None:
                parsed = json.loads(blob)
                data(parsed)
                blob = json.dumps(parsed).encode()
            if entries and name in entries:
                if entries[name] is None:
                    continue
                blob = entries[name]  # type: ignore[assignment]
            dst.writestr(name, blob)
        for name, blob in (entries or {}).items():
            if name not in src.namelist() and blob is not None:
                dst.writestr(name, blob)
    return out


def poisoned(marker: Path, entry: dict[str, Any] | None = None) -> dict[str, Any]:
    """A serialized entry whose pickle is the payload (keeping ``entry``'s JSON description, if given)."""
    payload = base64.b64encode(cloudpickle.dumps(Payload(marker))).decode()
    return {":type:": "<class 'evil'>", **(entry or {}), SERIALIZED_KEY: payload}


def serialized_keys(path: Path) -> list[str]:
    data = json.loads(zipfile.ZipFile(path).read("data"))
    return sorted(k for k, v in data.items() if isinstance(v, dict) and SERIALIZED_KEY in v)


# ------------------------------------------------------------------------------------ no code runs
def test_payload_in_every_serialized_entry_runs_nothing(trained: DoubleDQN, tmp_path: Path) -> None:
    path = save_model(trained, tmp_path / "m.zip")
    keys = serialized_keys(path)
    assert {
        "observation_space",
        "action_space",
        "policy_class",
        "lr_schedule",
        "exploration_schedule",
        "train_freq",
        "replay_buffer_class",
        "_last_obs",
        "ep_info_buffer",
    } <= set(keys)
    marker = tmp_path / "pwned"
    # The payload is real: SB3's trusting loader runs it.
    DoubleDQN.load(rewrite(path, tmp_path / "one.zip", data=lambda d: d.update(lr_schedule=poisoned(marker))))
    assert marker.exists()
    marker.unlink()
    obs = observations(CFG)
    want = q_values(trained, obs)
    for key in [*keys, "all"]:
        # The attacker keeps SB3's JSON description of the entry and swaps its pickle: it is rebuilt.
        crafted = rewrite(
            path,
            tmp_path / f"{key}.zip",
            data=lambda d, k=key: d.update({kk: poisoned(marker, d[kk]) for kk in (keys if k == "all" else [k])}),
        )
        model = load_model(crafted)
        assert not marker.exists(), key
        np.testing.assert_array_equal(q_values(model, obs), want, err_msg=key)
        # Without the description: rebuilt from other JSON (spaces: the stored scenario) or refused.
        crafted = rewrite(path, tmp_path / f"{key}_bare.zip", data=lambda d, k=key: d.update({k: poisoned(marker)}))
        if key in ("policy_class", "replay_buffer_class"):
            with pytest.raises(ModelFileError, match=f"data entry {key!r} is a pickled class whose JSON description"):
                load_model(crafted)
        elif key != "all":
            np.testing.assert_array_equal(q_values(load_model(crafted), obs), want, err_msg=key)
        assert not marker.exists(), key
    assert model.train_freq == trained.train_freq and model.observation_space == trained.observation_space
    assert model.replay_buffer_class is trained.replay_buffer_class and model.policy_class is trained.policy_class
    assert model.exploration_schedule(0.5) == trained.exploration_schedule(0.5)
    assert model.lr_schedule(0.3) == trained.lr_schedule(0.3)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d, m: d.update(evil_entry=poisoned(m)), r"data entry 'evil_entry' is a pickled <class 'evil'>"),
        (lambda d, m: d.update(learning_rate=poisoned(m)), r"data entry 'learning_rate' is a pickled schedule"),
        (lambda d, m: d.update(env="CartPole-v1"), r"data entry 'env' is not written by SB3"),
        (lambda d, m: d["policy_class"].update({"__module__": "evil"}), r"names class 'evil.ReqibaPolicy', which"),
        (
            lambda d, m: d.update(policy_kwargs={**poisoned(m), "activation_fn": "<class 'os.system'>"}),
            r"names class 'os.system', which is not one reqiba-sb3 loads",
        ),
    ],
)
def test_entries_that_cannot_be_rebuilt_are_refused(trained: DoubleDQN, tmp_path: Path, edit: Any, match: str) -> None:
    marker = tmp_path / "pwned"
    crafted = rewrite(save_model(trained, tmp_path / "m.zip"), tmp_path / "bad.zip", data=lambda d: edit(d, marker))
    with pytest.raises(ModelFileError, match=match) as err:
        load_model(crafted)
    assert str(crafted) in str(err.value)
    assert not marker.exists()


@pytest.mark.parametrize("interference", ["none", "raw"])
def test_ablation_models_load_with_the_safe_loader(interference: str, tmp_path: Path) -> None:
    """The ablations keep a TrimmedReplayBuffer (its class is named in the file): allowed, same Q-values."""
    model = make_model(CFG, preset_name="fast", overrides=TINY, seed=0, interference=interference)
    model.learn(2 * CFG.episode_steps)
    loaded = load_model(save_model(model, tmp_path / f"{interference}.zip"))
    obs = observations(CFG)
    np.testing.assert_array_equal(q_values(loaded, obs), q_values(model, obs))
    assert loaded.reqiba_interference == interference


def test_train_freq_of_an_old_file_is_read_without_unpickling(trained: DoubleDQN, tmp_path: Path) -> None:
    old = tmp_path / "old.zip"
    trained.save(old)  # no reqiba.json: train_freq comes from the pickle's opcodes
    assert load_model(old).train_freq == trained.train_freq and trained.train_freq.frequency == 4
    marker = tmp_path / "pwned"
    crafted = rewrite(old, tmp_path / "bad.zip", data=lambda d: d.update(train_freq=poisoned(marker)))
    with pytest.raises(ModelFileError, match="data entry 'train_freq' is not a plain SB3 TrainFreq"):
        load_model(crafted)
    assert not marker.exists()
    # A caller who knows the value may pass it (their own object, as in SB3's custom_objects).
    assert load_model(crafted, custom_objects={"train_freq": (2, "episode")}).train_freq.frequency == 2
    assert not marker.exists()


def test_torch_entries_with_a_payload_are_refused(
    trained: DoubleDQN, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = save_model(trained, tmp_path / "m.zip")
    marker = tmp_path / "pwned"
    buf = io.BytesIO()
    torch.save({"q_net.x": Payload(marker)}, buf)
    torch.load(io.BytesIO(buf.getvalue()), weights_only=False)  # the payload is real
    assert marker.exists()
    marker.unlink()
    for name, blob, match in [
        ("policy.pth", buf.getvalue(), r"entry 'policy.pth' names globals \['io.open'\]"),
        ("pytorch_variables.pth", pickle.dumps(Payload(marker)), "not a torch.save zip checkpoint"),
        ("extra/thing.pth", buf.getvalue(), r"entry 'extra/thing.pth' names globals"),
    ]:
        crafted = rewrite(path, tmp_path / "bad.zip", entries={name: blob})
        with pytest.raises(ModelFileError, match=match):
            load_model(crafted)
        assert not marker.exists()
    # Without the static check, SB3's torch.load(weights_only=True) (this torch) refuses it too.
    import reqiba_sb3.model_files as mf

    monkeypatch.setattr(mf, "check_torch_entries", lambda archive, source: None)
    with pytest.raises(ModelFileError, match="refused by weights-only loading"):
        load_model(rewrite(path, tmp_path / "bad2.zip", entries={"policy.pth": buf.getvalue()}))
    assert not marker.exists()


def test_not_a_model_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="model file not found"):
        load_model(tmp_path / "missing.zip")
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(ModelFileError, match=r"junk.zip is not a zip archive"):
        load_model(tmp_path / "junk.zip")
    with zipfile.ZipFile(tmp_path / "empty.zip", "w") as z:
        z.writestr("other", b"")
    with pytest.raises(ModelFileError, match="has no entry 'data'"):
        load_model(tmp_path / "empty.zip")


# ------------------------------------------------------------------------------------ the scenario
def test_model_file_carries_its_scenario_as_json(trained: DoubleDQN, tmp_path: Path) -> None:
    path = save_model(trained, tmp_path / "m.zip")
    info = json.loads(zipfile.ZipFile(path).read(INFO_ENTRY))
    assert info["config"] == CFG.to_dict() and info["interference"] == "ipnn"
    assert info["sb3"] == {"train_freq": [4, "step"]}
    read = read_model_info(path)
    assert read.config == CFG and read.interference == "ipnn" and read.origin == "reqiba.json"
    loaded = load_model(path)
    assert loaded.reqiba_config == CFG.to_dict() and loaded.reqiba_interference == "ipnn"
    assert ModelScheme.from_file(path).config == CFG
    # SB3's own loader still reads the file (for trusted files).
    obs = observations(CFG)
    np.testing.assert_array_equal(q_values(DoubleDQN.load(path), obs), q_values(trained, obs))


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
    with pytest.raises(ValueError, match="handover_penalty: model 0.5, evaluation 0.8"):
        evaluation_config([scheme], other)
    # Unless told otherwise, a model is evaluated on its own scenario; asking for it explicitly is fine.
    assert evaluation_config([scheme]) == CFG
    assert evaluation_config([scheme], {"uav_height_m": 50}) == CFG
    assert describe_scenario(CFG) == "area_m=3000.0, uav_height_m=50.0, episode_steps=12, n_interferers=20"
    assert evaluation_config([]) == ReqibaConfig()
    # Allowed: the model's scenario with the asked change, and the model plays it as it would in memory.
    changed = evaluation_config([scheme], {"uav_height_m": 100.0}, allow_config_change=True)
    assert scenario_differences(CFG, changed) == {"uav_height_m": (50.0, 100.0)}
    result = evaluate_schemes(changed, [scheme], SEEDS, optimum=False)
    direct = evaluate_schemes(changed, [ModelScheme(trained, "m50", allow_config_change=True)], SEEDS, optimum=False)
    assert list(result.values("m50", "throughput")) == list(direct.values("m50", "throughput"))


def test_models_of_different_or_unknown_scenarios(
    trained: DoubleDQN, tmp_path: Path, untrained_dqn: Callable[[gym.Env], DoubleDQN]
) -> None:
    a = ModelScheme.from_file(save_model(trained, tmp_path / "a.zip"))
    trained.reqiba_config = CFG.replace(beamwidth_deg=60.0).to_dict()
    try:
        b = ModelScheme.from_file(save_model(trained, tmp_path / "b.zip"))
    finally:
        trained.reqiba_config = CFG.to_dict()
    with pytest.raises(ValueError, match=r"model 'a' .* and model 'b' .* different scenarios \(beamwidth_deg: 'a' 45"):
        evaluation_config([a, b])
    assert evaluation_config([a, b], CFG, allow_config_change=True) == CFG
    # A file saved by plain model.save of a model without a scenario: loads, but cannot be checked.
    plain = untrained_dqn(make_env(CFG))
    plain.save(tmp_path / "plain.zip")
    unknown = ModelScheme.from_file(tmp_path / "plain.zip")
    assert unknown.config is None and read_model_info(tmp_path / "plain.zip").origin == "none"
    with pytest.raises(ValueError, match=r"model 'plain' \(.*plain.zip\) carries no scenario .*--allow-config-change"):
        evaluation_config([unknown], CFG)
    assert evaluation_config([unknown, a], allow_config_change=True) == CFG


def test_model_with_custom_weights_evaluates_after_the_file_is_deleted(tmp_path: Path, _cache: Path) -> None:
    weights = tmp_path / "custom.safetensors"
    shutil.copyfile(default_weights_path(), weights)
    config = CFG.replace(ipnn_weights=str(weights))
    model = make_model(
        config,
        preset_name="fast",
        overrides=TINY,
        seed=1,
        policy_kwargs={"features_extractor_kwargs": {"ipnn_weights": str(weights)}},
    )
    model.learn(2 * CFG.episode_steps)
    path = save_model(model, tmp_path / "custom.zip")
    before = evaluate_schemes(config, [ModelScheme(model, "m")], SEEDS, optimum=False).values("m", "throughput")
    weights.unlink()
    # saving needs the file (it is copied into the zip); the config is a value object, so saving names it
    with pytest.raises(FileNotFoundError, match="ipnn_weights=.*custom.safetensors.*not found"):
        save_model(model, tmp_path / "again.zip")
    scheme = ModelScheme.from_file(path, "m")
    cached = Path(scheme.config.ipnn_weights)
    assert cached.parent == _cache / "ipnn_weights" and cached.read_bytes() == default_weights_path().read_bytes()
    assert scheme.model.policy_kwargs["features_extractor_kwargs"]["ipnn_weights"] == str(cached)
    run = evaluation_config([scheme])  # its own scenario, pointing at the cached copy
    after = evaluate_schemes(run, [scheme], SEEDS, optimum=False).values("m", "throughput")
    assert list(after) == list(before)
    # The cached copy is the same weights as the shipped file: the scenarios compare equal.
    assert scenario_differences(run, CFG) == {}
    # The loaded model saves again (its weights now come from the cache) and loads safely again.
    again = ModelScheme.from_file(save_model(scheme.model, tmp_path / "again.zip"), "m")
    assert again.config == run
    assert list(evaluate_schemes(run, [again], SEEDS, optimum=False).values("m", "throughput")) == list(before)
    # A damaged embedded copy is refused.
    info = read_model_info(path)
    entry = info.embedded[0].entry
    with pytest.raises(ModelFileError, match="does not match its sha256"):
        load_model(rewrite(path, tmp_path / "bad.zip", entries={entry: b"xx"}))


def test_stored_scenario_is_validated(trained: DoubleDQN, tmp_path: Path) -> None:
    path = save_model(trained, tmp_path / "m.zip")
    info = json.loads(zipfile.ZipFile(path).read(INFO_ENTRY))
    info["config"]["uav_height_m"] = -5
    bad = rewrite(path, tmp_path / "bad.zip", entries={INFO_ENTRY: json.dumps(info).encode()})
    with pytest.raises(ModelFileError, match=r"reqiba.json: the stored scenario is invalid: uav_height_m=-5"):
        load_model(bad)
    info["config"]["uav_height_m"] = 50.0
    info["config"]["n_candidates"] = 6  # a scenario whose spaces are not the model's
    bad = rewrite(path, tmp_path / "bad2.zip", entries={INFO_ENTRY: json.dumps(info).encode()})
    with pytest.raises(ModelFileError, match="the file is inconsistent"):
        load_model(bad)


# ------------------------------------------------------------------------------------ older files
def test_older_files_load(trained: DoubleDQN, tmp_path: Path) -> None:
    obs = observations(CFG)
    # An earlier reqiba-sb3 saved with model.save: the scenario in SB3's data, under reqiba_variant.
    trained.reqiba_variant = "ipnn"
    del trained.reqiba_interference
    try:
        trained.save(tmp_path / "earlier.zip")
    finally:
        trained.reqiba_interference = trained.__dict__.pop("reqiba_variant")
    info = read_model_info(tmp_path / "earlier.zip")
    assert (info.config, info.interference, info.origin) == (CFG, "ipnn", "data")
    loaded = load_model(tmp_path / "earlier.zip")
    np.testing.assert_array_equal(q_values(loaded, obs), q_values(trained, obs))
    assert ModelScheme.from_file(tmp_path / "earlier.zip").config == CFG
    # Plain SB3 DQN as zoo_configs/dqn.yml trains it, no scenario at all: spaces rebuilt from the
    # file's JSON description, the classes in policy_kwargs from the allow-list.
    from stable_baselines3 import DQN

    from reqiba_sb3.policies import ReqibaExtractor

    plain = DQN(
        "MultiInputPolicy",
        make_env(CFG),
        learning_starts=5,
        buffer_size=64,
        seed=0,
        batch_size=4,
        policy_kwargs={"net_arch": [16], "activation_fn": torch.nn.Tanh, "features_extractor_class": ReqibaExtractor},
    )
    plain.learn(20)
    plain.save(tmp_path / "dqn.zip")
    loaded = load_model(tmp_path / "dqn.zip")
    assert loaded.reqiba_config is None and loaded.observation_space == plain.observation_space
    assert loaded.policy_kwargs["activation_fn"] is torch.nn.Tanh
    assert isinstance(loaded.q_net.features_extractor, ReqibaExtractor)
    np.testing.assert_array_equal(q_values(loaded, obs), q_values(plain, obs))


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
