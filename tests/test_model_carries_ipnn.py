"""A saved model carries its IPNN: it loads and predicts the same after its weights file is gone."""

from __future__ import annotations

import json
import shutil
import zipfile
from collections.abc import Callable

import gymnasium as gym
import pytest
import torch as th

from reqiba_sb3 import DoubleDQN
from reqiba_sb3.policies import ReqibaExtractor, ReqibaPolicy, default_weights_path
from reqiba_sb3.policies.extractors import ipnn_digest


def q_values(model: DoubleDQN, seeds: range, make_env: Callable[[], gym.Env]) -> list[th.Tensor]:
    """The online Q-values of ``model`` on the first observation of each seed's episode of ``make_env()``."""
    env = make_env()
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        with th.no_grad():
            out.append(model.q_net(model.policy.obs_to_tensor(obs)[0]))
    return out


@pytest.fixture
def trained(tmp_path, make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]) -> tuple[DoubleDQN, str]:
    weights = tmp_path / "custom_ipnn.safetensors"
    shutil.copy(default_weights_path(), weights)
    kwargs = {"features_extractor_kwargs": {"ipnn_weights": str(weights)}}
    model = DoubleDQN("ReqibaPolicy", make_small_env(), seed=0, policy_kwargs=kwargs, **small_dqn_kwargs)
    # make this IPNN unlike the shipped one, so that a load falling back to the shipped file would show
    for net in (model.q_net, model.q_net_target):
        with th.no_grad():
            net.features_extractor.ipnn.net[0].weight.mul_(1.25)
    model.learn(80)
    path = tmp_path / "model.zip"
    model.save(path)
    weights.unlink()
    return model, str(path)


def test_a_saved_model_loads_and_predicts_the_same_without_its_weights_file(
    trained, make_small_env: Callable[[], gym.Env]
) -> None:
    model, path = trained
    loaded = DoubleDQN.load(path, env=make_small_env())
    ipnn, loaded_ipnn = model.q_net.features_extractor.ipnn, loaded.q_net.features_extractor.ipnn
    assert ipnn_digest(loaded_ipnn) == ipnn_digest(ipnn)
    shipped = ReqibaExtractor(make_small_env().observation_space).ipnn
    assert ipnn_digest(loaded_ipnn) != ipnn_digest(shipped)
    assert loaded_ipnn.metadata == json.loads(json.dumps(ipnn.metadata))
    assert not loaded_ipnn.training and not any(p.requires_grad for p in loaded_ipnn.parameters())
    seeds = range(100, 106)
    for a, b in zip(q_values(model, seeds, make_small_env), q_values(loaded, seeds, make_small_env), strict=True):
        th.testing.assert_close(a, b, rtol=0, atol=0)
    env = make_small_env()
    for seed in range(200, 205):
        obs, _ = env.reset(seed=seed)
        assert model.predict(obs, deterministic=True)[0] == loaded.predict(obs, deterministic=True)[0]
    loaded.learn(30)  # and keeps training
    assert ipnn_digest(loaded.q_net.features_extractor.ipnn) == ipnn_digest(ipnn)


def test_the_record_is_plain_json_in_the_zip(trained) -> None:
    model, path = trained
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    policy_kwargs = data["policy_kwargs"]
    assert ":serialized:" not in policy_kwargs  # JSON, nothing to unpickle
    record = policy_kwargs["features_extractor_kwargs"]["saved_ipnn"]
    assert record["sha256"] == ipnn_digest(model.q_net.features_extractor.ipnn)
    assert record["architecture"] == model.q_net.features_extractor.ipnn.architecture


def test_a_record_without_its_state_dict_is_refused(
    trained, make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    _, path = trained
    loaded = DoubleDQN.load(path, env=make_small_env())
    fresh = DoubleDQN("ReqibaPolicy", make_small_env(), policy_kwargs=loaded.policy_kwargs, **small_dqn_kwargs)
    obs, _ = make_small_env().reset(seed=0)
    with pytest.raises(ValueError, match="rebuilt from saved_ipnn .* holds other tensors"):
        fresh.predict(obs, deterministic=True)


def test_a_saved_policy_loads_without_its_weights_file(tmp_path, make_small_env: Callable[[], gym.Env]) -> None:
    weights = tmp_path / "w.safetensors"
    shutil.copy(default_weights_path(), weights)
    env = make_small_env()
    policy = ReqibaPolicy(
        env.observation_space,
        env.action_space,
        lambda _: 1e-3,
        features_extractor_kwargs={"ipnn_weights": str(weights)},
    )
    policy.save(tmp_path / "policy.pt")
    weights.unlink()
    loaded = ReqibaPolicy.load(tmp_path / "policy.pt")
    obs, _ = env.reset(seed=3)
    th.testing.assert_close(
        loaded.q_net(loaded.obs_to_tensor(obs)[0]), policy.q_net(policy.obs_to_tensor(obs)[0]), rtol=0, atol=0
    )


@pytest.mark.parametrize("record", [{}, {"architecture": {"hidden_sizes": [10]}, "sha256": "x"}, {"sha256": "x"}])
def test_an_invalid_record_is_refused(record: dict, make_small_env: Callable[[], gym.Env]) -> None:
    with pytest.raises(ValueError, match="saved_ipnn="):
        ReqibaExtractor(make_small_env().observation_space, saved_ipnn=record)
