"""The frozen stage has one owner: the built extractor says whether it has one, the policy exposes it,
DoubleDQN hands it to the buffer and reduces each observation once; stock SB3 DQN gets it through
``replay_buffer_kwargs``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from reqiba_sb3 import DoubleDQN
from reqiba_sb3.algorithms import FrozenFeatureReplayBuffer
from reqiba_sb3.policies import FROZEN_KEYS, PRECOMPUTED_KEY, ReqibaExtractor, ReqibaPolicy, reduce_observations
from reqiba_sb3.policies.frozen_stage import FEATURES_KEY, is_reduced, reduced_space


class DelegatingExtractor(BaseFeaturesExtractor):
    """Not a ReqibaExtractor subclass, but it has a frozen stage: only the built object can say so."""

    def __init__(self, observation_space: gym.spaces.Dict) -> None:
        inner = ReqibaExtractor(observation_space)
        super().__init__(observation_space, features_dim=inner.features_dim)
        self.inner = inner
        self.frozen_keys = inner.frozen_keys

    @property
    def has_frozen_stage(self) -> bool:
        return True

    def interference_dbm(self, observations: dict[str, th.Tensor]) -> th.Tensor | None:
        return self.inner.interference_dbm(observations)

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        return self.inner(observations)


def count_ipnn_runs(extractor: ReqibaExtractor) -> list[int]:
    calls = [0]
    extractor.ipnn.register_forward_hook(lambda *_: calls.__setitem__(0, calls[0] + 1))
    return calls


@pytest.mark.parametrize(("interference", "has_stage"), [("ipnn", True), ("none", False), ("raw", False)])
def test_the_policy_asks_its_built_extractor(
    interference: str, has_stage: bool, make_small_env: Callable[[], gym.Env]
) -> None:
    env = make_small_env()
    policy = ReqibaPolicy(
        env.observation_space,
        env.action_space,
        lambda _: 1e-3,
        features_extractor_kwargs={"interference": interference},
    )
    assert policy.q_net.features_extractor.has_frozen_stage is has_stage
    assert (policy.frozen_stage is policy.q_net.features_extractor) is has_stage
    for space in (policy.observation_space, policy.q_net.observation_space, policy.q_net_target.observation_space):
        assert (PRECOMPUTED_KEY in space.spaces) is has_stage


def test_a_duck_typed_extractor_gets_the_cache_and_a_plain_one_does_not(
    make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    duck = DoubleDQN(
        "ReqibaPolicy",
        make_small_env(),
        policy_kwargs={"features_extractor_class": DelegatingExtractor},
        **small_dqn_kwargs,
    )
    assert isinstance(duck.replay_buffer, FrozenFeatureReplayBuffer)
    assert duck.replay_buffer.frozen_stage is duck.policy.frozen_stage is duck.q_net.features_extractor
    duck.learn(60)
    assert is_reduced(duck._last_obs)
    plain = DoubleDQN("MultiInputPolicy", make_small_env(), policy_kwargs={"features_extractor_class": ReqibaExtractor})
    assert type(plain.replay_buffer) is DictReplayBuffer  # SB3's own policy exposes no frozen stage


def test_double_dqn_hands_the_stage_without_saving_it(
    make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    model = DoubleDQN("ReqibaPolicy", make_small_env(), **small_dqn_kwargs)
    assert model.replay_buffer.frozen_stage is model.policy.frozen_stage
    assert "frozen_stage" not in model.replay_buffer_kwargs  # a local copy, as SB3 does with HER's env


@pytest.mark.parametrize("per_episode", [True, False])
def test_ipnn_runs_once_per_episode_or_env_step_and_never_on_replayed_samples(
    per_episode: bool, make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    model = DoubleDQN(
        "ReqibaPolicy", make_small_env(), seed=0, frozen_stage_per_episode=per_episode, **small_dqn_kwargs
    )
    model.exploration_initial_eps = model.exploration_final_eps = 0.0  # act greedily: the policy runs every step
    model._setup_model()
    online = count_ipnn_runs(model.q_net.features_extractor)
    target = count_ipnn_runs(model.q_net_target.features_extractor)
    model.learn(100)
    assert model._n_updates == 100 - small_dqn_kwargs["learning_starts"]
    if per_episode:  # once per episode begun: the 5 episodes of 20 steps and the one begun by the last reset
        assert online[0] == 5 + 1
        assert model._stage_cache.hits == 1 + 100 + 5 and model._stage_cache.misses == 0
    else:  # the first observation, one new observation per step, one terminal observation per episode (5)
        assert online[0] == 1 + 100 + 5
    assert target[0] == 0


def test_cached_and_raw_buffers_hold_the_same_transitions_with_several_envs(
    small_env_kwargs: dict[str, Any], small_dqn_kwargs: dict[str, int]
) -> None:
    models = []
    for cache in (True, False):
        env = make_vec_env("reqiba_sb3:Reqiba-v0", n_envs=2, seed=5, env_kwargs=small_env_kwargs)
        kwargs = {**small_dqn_kwargs, "learning_starts": 1000}  # no training: the same actions in both
        model = DoubleDQN("ReqibaPolicy", env, seed=5, cache_frozen_features=cache, **kwargs)
        model.learn(45 * 2)  # 45 steps of each env, two episode ends
        models.append(model)
    cached, raw = (m.replay_buffer for m in models)
    extractor = models[1].q_net.features_extractor
    n = cached.pos
    assert n == 45 and raw.pos == 45
    for stored, raw_stored in (
        (cached.observations, raw.observations),
        (cached.next_observations, raw.next_observations),
    ):
        assert cached.stores_features and set(stored) == {*raw_stored, FEATURES_KEY} - set(FROZEN_KEYS) | {
            PRECOMPUTED_KEY
        }
        for key in stored:
            if key not in (PRECOMPUTED_KEY, FEATURES_KEY):
                np.testing.assert_array_equal(stored[key][:n], raw_stored[key][:n])
        flat = {k: th.as_tensor(v[:n].reshape(2 * n, *v.shape[2:])) for k, v in raw_stored.items()}
        expected = extractor.interference_dbm(flat).numpy().reshape(n, 2, -1)
        np.testing.assert_allclose(stored[PRECOMPUTED_KEY][:n], expected, rtol=1e-6, atol=1e-5)
        # the stored features are the extractor's output on the stored reduced observation, bit for bit
        reduced = {k: th.as_tensor(v[:n].reshape(2 * n, *v.shape[2:])) for k, v in stored.items() if k != FEATURES_KEY}
        with th.no_grad():
            features = extractor(reduced).numpy().reshape(n, 2, -1)
        np.testing.assert_array_equal(stored[FEATURES_KEY][:n], features)
    # the next observation of a finished episode is its last one, not the next episode's first
    assert cached.dones[19].all() and not np.array_equal(
        cached.next_observations[PRECOMPUTED_KEY][19], cached.observations[PRECOMPUTED_KEY][20]
    )


class RefusingStage:
    frozen_keys = FROZEN_KEYS

    def interference_dbm(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        raise AssertionError("reduced observations must not be reduced again")


def test_reduced_observations_are_stored_as_given(make_small_env: Callable[[], gym.Env]) -> None:
    env = make_small_env()
    buffer = FrozenFeatureReplayBuffer(10, env.observation_space, env.action_space, frozen_stage=RefusingStage())
    obs, _ = env.reset(seed=0)
    reduced = {k: v[None] for k, v in obs.items() if k not in FROZEN_KEYS}
    reduced[PRECOMPUTED_KEY] = np.full((1, 10), -90.0, dtype=np.float32)
    buffer.add(reduced, reduced, np.array([1]), np.array([2.0]), np.array([False]), [{}])
    np.testing.assert_array_equal(buffer.observations[PRECOMPUTED_KEY][0], reduced[PRECOMPUTED_KEY])
    assert set(buffer.observations) == set(reduced_space(env.observation_space).spaces) == set(reduced)


def test_buffer_needs_a_frozen_stage(make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]) -> None:
    env = make_small_env()
    args = (10, env.observation_space, env.action_space)
    with pytest.raises(TypeError, match="frozen_stage"):
        FrozenFeatureReplayBuffer(*args)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="has no frozen stage"):
        FrozenFeatureReplayBuffer(*args, frozen_stage=ReqibaExtractor(env.observation_space, interference="none"))
    with pytest.raises(ValueError, match="frozen_stage=3 is invalid"):
        FrozenFeatureReplayBuffer(*args, frozen_stage=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="needs a policy with a frozen stage"):
        DoubleDQN(
            "ReqibaPolicy",
            make_small_env(),
            replay_buffer_class=FrozenFeatureReplayBuffer,
            policy_kwargs={"features_extractor_kwargs": {"interference": "none"}},
            **small_dqn_kwargs,
        )


def test_a_stage_factory_leaves_torch_rng_alone(make_small_env: Callable[[], gym.Env]) -> None:
    env = make_small_env()
    th.manual_seed(0)
    before = th.random.get_rng_state()
    buffer = FrozenFeatureReplayBuffer(10, env.observation_space, env.action_space, frozen_stage=ReqibaExtractor)
    assert isinstance(buffer.frozen_stage, ReqibaExtractor)
    assert th.equal(th.random.get_rng_state(), before)


def test_stock_dqn_with_the_buffer_trains_like_stock_dqn_without_it(
    make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    def run(**kwargs: Any) -> DQN:
        model = DQN(ReqibaPolicy, make_small_env(), seed=3, **small_dqn_kwargs, **kwargs)
        initial = [p.detach().clone() for p in model.q_net.parameters()]
        model.learn(120)
        return model, initial

    cached, cached_init = run(
        replay_buffer_class=FrozenFeatureReplayBuffer, replay_buffer_kwargs={"frozen_stage": ReqibaExtractor}
    )
    raw, raw_init = run()
    assert isinstance(cached.replay_buffer, FrozenFeatureReplayBuffer) and type(raw.replay_buffer) is DictReplayBuffer
    for a, b in zip(cached_init, raw_init, strict=True):
        assert th.equal(a, b)  # same initial network: the buffer's own extractor drew no random numbers
    for a, b in zip(cached.q_net.parameters(), raw.q_net.parameters(), strict=True):
        th.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)


def test_a_saved_replay_buffer_is_handed_the_stage_again(
    tmp_path, make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    model = DoubleDQN("ReqibaPolicy", make_small_env(), seed=0, **small_dqn_kwargs)
    model.learn(50)
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    other = DoubleDQN("ReqibaPolicy", make_small_env(), seed=1, **small_dqn_kwargs)
    other.load_replay_buffer(tmp_path / "buffer.pkl")
    assert other.replay_buffer.frozen_stage is other.policy.frozen_stage
    np.testing.assert_array_equal(
        other.replay_buffer.observations[PRECOMPUTED_KEY][:50], model.replay_buffer.observations[PRECOMPUTED_KEY][:50]
    )
    obs, _ = make_small_env().reset(seed=2)
    raw = {k: v[None] for k, v in obs.items()}
    np.testing.assert_array_equal(
        other.replay_buffer.reduce(raw)[PRECOMPUTED_KEY],
        reduce_observations(model.policy.frozen_stage, raw)[PRECOMPUTED_KEY],
    )


class Reduced(gym.ObservationWrapper):
    """Observations that carry i_zeta already, without the interferer matrices."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.stage = ReqibaExtractor(env.observation_space)
        self.observation_space = reduced_space(env.observation_space)

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        reduced = reduce_observations(self.stage, {k: v[None] for k, v in observation.items()})
        return {k: v[0] for k, v in reduced.items()}


def test_an_extractor_fed_reduced_observations_has_no_stage_to_run(
    make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    env = Reduced(make_small_env())
    extractor = ReqibaExtractor(env.observation_space)
    assert extractor.ipnn is not None and not extractor.has_frozen_stage and extractor.frozen_keys == ()
    assert PRECOMPUTED_KEY in extractor.used_keys and not set(FROZEN_KEYS) & set(extractor.used_keys)
    model = DoubleDQN("ReqibaPolicy", env, **small_dqn_kwargs)
    assert model.policy.frozen_stage is None and not isinstance(model.replay_buffer, FrozenFeatureReplayBuffer)
    assert set(model.replay_buffer.observations) == set(extractor.used_keys)
    model.learn(60)


@pytest.mark.parametrize(
    ("policy_kwargs", "buffer_kwargs", "stores"),
    [
        ({}, None, True),  # REQIBA's own scaling: the features are stored
        ({"features_extractor_kwargs": {"scaling": "authors"}}, None, False),  # logarithms: computed every step
        ({}, {"store_features": False}, False),  # asked not to
    ],
)
def test_features_are_stored_only_when_they_are_the_same_bit_for_bit(
    make_small_env: Callable[[], gym.Env],
    small_dqn_kwargs: dict[str, int],
    policy_kwargs: dict[str, Any],
    buffer_kwargs: dict[str, Any] | None,
    stores: bool,
) -> None:
    kwargs = {**small_dqn_kwargs, "learning_starts": 30}
    model = DoubleDQN(
        "ReqibaPolicy",
        make_small_env(),
        seed=3,
        policy_kwargs=policy_kwargs,
        replay_buffer_kwargs=buffer_kwargs,
        **kwargs,
    )
    model.learn(60)
    buffer = model.replay_buffer
    assert buffer.stores_features is stores and (FEATURES_KEY in buffer.observations) is stores
    assert (FEATURES_KEY in model._last_obs) is stores  # attached on arrival, for the next action
    sample = buffer.sample(8)
    assert set(sample.observations) == ({FEATURES_KEY} if stores else set(buffer.observations))
    with th.no_grad():  # what the Q-network computes from a sample is what it computes from the full observations
        full = {k: th.as_tensor(v[:30, 0]) for k, v in buffer.observations.items() if k != FEATURES_KEY}
        q_full = model.q_net(full)
        if stores:
            q_stored = model.q_net({FEATURES_KEY: th.as_tensor(buffer.observations[FEATURES_KEY][:30, 0])})
            assert th.equal(q_stored, q_full)


def test_features_in_numpy_are_the_extractors_bit_for_bit(make_small_env: Callable[[], gym.Env]) -> None:
    env = make_small_env()
    extractor = ReqibaExtractor(env.observation_space)
    rows = []
    obs, _ = env.reset(seed=5)
    for _ in range(40):  # real observations of two episodes (resets included)
        rows.append(obs)
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            obs, _ = env.reset()
    batch = {k: np.stack([row[k] for row in rows]) for k in rows[0]}
    reduced = reduce_observations(extractor, batch)
    rng = np.random.default_rng(0)  # and values anywhere in float32's range, float64 inputs included
    wild = {k: v.copy() for k, v in reduced.items()}
    for key in ("height_m", "signal_power_dbm", PRECOMPUTED_KEY):
        wild[key] = (rng.standard_normal(wild[key].shape) * 10.0 ** rng.uniform(-40, 30, wild[key].shape)).astype(
            np.float64 if key == "signal_power_dbm" else wild[key].dtype
        )
    for observations in (reduced, wild):
        in_numpy = extractor.features_numpy(observations)
        with th.no_grad():
            in_torch = extractor({k: th.as_tensor(v, dtype=th.float32) for k, v in observations.items()}).numpy()
        assert in_numpy is not None and in_numpy.dtype == np.float32
        assert in_numpy.tobytes() == in_torch.tobytes()
    assert ReqibaExtractor(env.observation_space, scaling="authors").features_numpy(reduced) is None
    assert ReqibaExtractor(env.observation_space, interference="none").features_numpy(reduced) is None
    assert extractor.features_numpy(batch) is None  # raw observations: the stage must run first


def test_episode_rows_match_only_bit_for_bit() -> None:
    from reqiba_sb3.algorithms.episode_stage import _Episode

    rng = np.random.default_rng(0)
    inputs = {"a": rng.normal(size=(3, 4, 2)).astype(np.float32), "b": np.zeros((3, 2), dtype=np.float32)}
    episode = _Episode(inputs, output=np.arange(6, dtype=np.float32).reshape(3, 2))
    obs = {key: value[[1, 2]].copy() for key, value in inputs.items()}  # env 0 at row 1, env 1 at row 2
    np.testing.assert_array_equal(episode.row(obs, 0, 1), [2.0, 3.0])
    assert episode.row(obs, 0, 2) is None  # another row
    assert episode.row(obs, 1, 3) is None  # past the episode
    signed = {key: value.copy() for key, value in obs.items()}
    signed["b"][0, 1] = -0.0  # equal in value, not in bits: computed by the stage, not taken from the cache
    assert episode.row(signed, 0, 1) is None
    wide = {key: value.astype(np.float64) for key, value in obs.items()}
    assert episode.row(wide, 0, 1) is None
    assert episode.hits == 1
