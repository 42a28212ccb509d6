"""ReqibaPolicy + DoubleDQN on Reqiba-v0: frozen IPNN, trainable-only optimizer, feature cache,
save/load round trip, plain SB3 DQN compatibility."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import DictReplayBuffer

from reqiba_sb3 import DoubleDQN
from reqiba_sb3.algorithms import FrozenFeatureReplayBuffer, TrimmedReplayBuffer
from reqiba_sb3.policies.dqn_policy import ReqibaPolicy
from reqiba_sb3.policies.extractors import PRECOMPUTED_KEY, ReqibaExtractor


def ipnn_state(model) -> dict[str, th.Tensor]:
    ipnn = model.q_net.features_extractor.ipnn
    return {k: v.clone() for k, v in ipnn.state_dict().items()}


def test_default_uses_the_frozen_feature_cache_and_small_transitions(
    make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    model = DoubleDQN("ReqibaPolicy", make_small_env(), **small_dqn_kwargs)
    buffer = model.replay_buffer
    assert isinstance(buffer, FrozenFeatureReplayBuffer)
    assert PRECOMPUTED_KEY in buffer.observations and "interferer_distance_m" not in buffer.observations
    assert buffer.bytes_per_transition() < 1024
    raw = DoubleDQN("ReqibaPolicy", make_small_env(), cache_frozen_features=False, **small_dqn_kwargs).replay_buffer
    assert type(raw) is DictReplayBuffer and "interferer_distance_m" in raw.observations


def test_optimizer_holds_only_trainable_parameters(
    make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    model = DoubleDQN("ReqibaPolicy", make_small_env(), **small_dqn_kwargs)
    in_optimizer = {id(p) for group in model.policy.optimizer.param_groups for p in group["params"]}
    ipnn_params = {id(p) for p in model.q_net.features_extractor.ipnn.parameters()}
    assert ipnn_params and not (in_optimizer & ipnn_params)
    assert in_optimizer == {id(p) for p in model.q_net.parameters() if p.requires_grad}


def test_ipnn_frozen_through_training_and_save_load(
    tmp_path, make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    model = DoubleDQN("ReqibaPolicy", make_small_env(), seed=0, **small_dqn_kwargs)
    before = ipnn_state(model)
    head_before = [p.clone() for p in model.q_net.parameters() if p.requires_grad]
    model.learn(200)
    extractor = model.q_net.features_extractor
    assert not extractor.ipnn.training
    model.policy.set_training_mode(True)
    assert not extractor.ipnn.training  # stays in eval mode even in training mode
    after = ipnn_state(model)
    for key in before:
        assert th.equal(before[key], after[key]), key
    head_after = [p for p in model.q_net.parameters() if p.requires_grad]
    assert any(not th.equal(a, b) for a, b in zip(head_before, head_after, strict=True))  # the head learned

    path = tmp_path / "model.zip"
    model.save(path)
    loaded = DoubleDQN.load(path, env=make_small_env())
    assert isinstance(loaded.policy, ReqibaPolicy)
    assert loaded.double_q and loaded.replay_buffer_class is FrozenFeatureReplayBuffer
    for p in loaded.q_net.features_extractor.ipnn.parameters():
        assert not p.requires_grad
    for key, value in ipnn_state(loaded).items():
        assert th.equal(value, before[key])
    env = make_small_env()
    obs, _ = env.reset(seed=123)
    q1 = model.q_net(model.policy.obs_to_tensor(obs)[0])
    q2 = loaded.q_net(loaded.policy.obs_to_tensor(obs)[0])
    th.testing.assert_close(q1, q2, rtol=0, atol=0)
    for seed in range(5):
        obs, _ = env.reset(seed=1000 + seed)
        a1, _ = model.predict(obs, deterministic=True)
        a2, _ = loaded.predict(obs, deterministic=True)
        assert a1 == a2


@pytest.mark.integration
def test_cached_and_raw_buffers_train_the_same(
    make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    models = []
    for cache in (True, False):
        model = DoubleDQN("ReqibaPolicy", make_small_env(), seed=3, cache_frozen_features=cache, **small_dqn_kwargs)
        model.learn(160)
        models.append(model)
    cached, raw = models
    for a, b in zip(cached.q_net.parameters(), raw.q_net.parameters(), strict=True):
        # the raw buffer runs the IPNN on replayed batches, the cache on each observation as it arrived:
        # float32 sums in another order (and, after other tests, other torch kernels), which 160 Adam steps
        # amplify to ~3e-5 in a few weights; a wrong cache moves the weights by orders of magnitude more
        th.testing.assert_close(a, b, rtol=1e-4, atol=1e-4)
    env = make_small_env()
    for seed in range(10):
        obs, _ = env.reset(seed=500 + seed)
        assert cached.predict(obs, deterministic=True)[0] == raw.predict(obs, deterministic=True)[0]


def test_precomputed_key_gives_the_same_q_values(
    make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    model = DoubleDQN("ReqibaPolicy", make_small_env(), **small_dqn_kwargs)
    env = make_small_env()
    obs, _ = env.reset(seed=9)
    tensors, _ = model.policy.obs_to_tensor(obs)
    extractor = model.q_net.features_extractor
    cached = {k: v for k, v in tensors.items() if k not in extractor.frozen_keys}
    cached[PRECOMPUTED_KEY] = extractor.interference_dbm(tensors)
    th.testing.assert_close(model.q_net(tensors), model.q_net(cached), rtol=0, atol=0)


@pytest.mark.parametrize("variant", ["none", "raw"])
def test_ablation_variants_store_raw_observations(
    variant: str, make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    model = DoubleDQN(
        "ReqibaPolicy",
        make_small_env(),
        policy_kwargs={"features_extractor_kwargs": {"interference": variant}},
        **small_dqn_kwargs,
    )
    # raw observations (no frozen stage), only the keys the extractor reads, the padding trimmed
    assert isinstance(model.replay_buffer, TrimmedReplayBuffer)
    assert set(model.replay_buffer.observations) == set(model.q_net.features_extractor.used_keys)
    assert model.q_net.features_extractor.ipnn is None
    model.learn(60)


def test_plain_sb3_dqn_accepts_the_policy_class(
    make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    model = DQN(ReqibaPolicy, make_small_env(), seed=0, **small_dqn_kwargs)
    model.learn(60)
    obs, _ = make_small_env().reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert 0 <= int(action) < 10


def test_buffer_rejects_a_foreign_space(make_small_env: Callable[[], gym.Env]) -> None:
    stage = ReqibaExtractor(make_small_env().observation_space)
    space = gym.spaces.Dict({"x": gym.spaces.Box(0, 1, (3,))})
    with pytest.raises(ValueError, match="lacks the frozen-stage keys"):
        FrozenFeatureReplayBuffer(10, space, gym.spaces.Discrete(2), frozen_stage=stage)


def test_buffer_stores_the_frozen_stage_of_every_observation(
    make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    env = make_small_env()
    extractor = DoubleDQN("ReqibaPolicy", env, **small_dqn_kwargs).q_net.features_extractor
    buffer = FrozenFeatureReplayBuffer(100, env.observation_space, env.action_space, frozen_stage=extractor)
    raw_obs, raw_next = [], []
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=4)
    for _ in range(45):  # crosses two episode ends (20 steps each)
        nxt, reward, terminated, _, info = env.step(int(rng.integers(10)))
        batch = {k: v[None] for k, v in obs.items()}
        next_batch = {k: v[None] for k, v in nxt.items()}
        buffer.add(batch, next_batch, np.array([0]), np.array([reward]), np.array([terminated]), [info])
        raw_obs.append(batch)
        raw_next.append(next_batch)
        obs = env.reset()[0] if terminated else nxt

    def stage(batch: dict[str, np.ndarray]) -> np.ndarray:
        return extractor.interference_dbm({k: th.as_tensor(v) for k, v in batch.items()}).numpy()

    for i in range(45):
        np.testing.assert_array_equal(buffer.observations[PRECOMPUTED_KEY][i], stage(raw_obs[i]))
        np.testing.assert_array_equal(buffer.next_observations[PRECOMPUTED_KEY][i], stage(raw_next[i]))
