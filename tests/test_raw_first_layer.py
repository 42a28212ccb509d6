"""The "raw" ablation (DDQN With Int.) computes the dense first layer's function from the nonzero
feature columns only; its replay buffer stores the read keys and samples trimmed interferer matrices."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.preprocessing import preprocess_obs

from reqiba_sb3 import DoubleDQN
from reqiba_sb3.algorithms import TrimmedReplayBuffer
from reqiba_sb3.policies import FROZEN_KEYS, ReqibaExtractor, ReqibaPolicy
from reqiba_sb3.policies.q_networks import first_layer_on_columns, shares_features

RAW = {"features_extractor_kwargs": {"interference": "raw"}}


def observations(make_env: Callable[[], gym.Env], n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """The first ``n`` observations of ``make_env()`` reset with ``seed`` (episodes chained), under uniformly
    random actions drawn from ``seed``, stacked per key."""
    env = make_env()
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = []
    while len(out) < n:
        out.append(obs)
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(10)))
        if terminated or truncated:
            obs, _ = env.reset()
    return {k: np.stack([o[k] for o in out]) for k in out[0]}


def tensors(batch: dict[str, np.ndarray]) -> dict[str, th.Tensor]:
    return {k: th.as_tensor(v) for k, v in batch.items()}


def test_compact_features_are_the_nonzero_columns_exactly(make_small_env: Callable[[], gym.Env]) -> None:
    extractor = ReqibaExtractor(make_small_env().observation_space, interference="raw")
    batch = observations(make_small_env, 64)
    # an input that breaks the env's convention (LoS and a negative distance on an empty entry) is still exact
    odd = {k: v[:2].copy() for k, v in batch.items()}
    odd["interferer_los"][0, 3, 120] = 1.0
    odd["interferer_distance_m"][1, 9, 124] = -5.0
    for case in (batch, odd, {k: v[:1] for k, v in batch.items()}):
        obs = tensors(case)
        full = extractor(obs)
        values, columns = extractor.compact_features(obs)
        assert th.equal(full[:, columns], values)
        rest = th.ones(full.shape[1], dtype=th.bool)
        rest[columns] = False
        assert not full[:, rest].any()
        assert columns.numel() < full.shape[1] / 2  # most of the 3 x zeta x xi entries are empty
    odd_columns = extractor.compact_features(tensors(odd))[1]
    zeta_xi = 10 * 125
    assert 22 + zeta_xi + 3 * 125 + 120 in odd_columns  # the LoS entry of (row 3, slot 120)
    assert 22 + 9 * 125 + 124 in odd_columns  # the negative distance of (row 9, slot 124)


def test_trimmed_interferer_matrices_give_the_same_features(make_small_env: Callable[[], gym.Env]) -> None:
    extractor = ReqibaExtractor(make_small_env().observation_space, interference="raw")
    obs = tensors(observations(make_small_env, 32))
    used = max(int(np.flatnonzero(obs[k].numpy().any(axis=(0, 1)))[-1]) for k in FROZEN_KEYS) + 1
    trimmed = {k: v[..., :used] if k in FROZEN_KEYS else v for k, v in obs.items()}
    assert used < 125
    assert th.equal(extractor(trimmed), extractor(obs))
    for a, b in zip(extractor.compact_features(trimmed), extractor.compact_features(obs), strict=True):
        assert th.equal(a, b)
    with pytest.raises(ValueError, match="more than the space's xi=125"):
        extractor({k: th.cat([v, v], -1) if k in FROZEN_KEYS else v for k, v in obs.items()})


@pytest.mark.parametrize("dueling", [True, False])
def test_the_first_layer_on_columns_is_the_dense_layer(dueling: bool, make_small_env: Callable[[], gym.Env]) -> None:
    env = make_small_env()
    th.manual_seed(0)
    policy = ReqibaPolicy(env.observation_space, env.action_space, lambda _: 1e-3, dueling=dueling, **RAW)
    net = policy.q_net
    first = net.first_mlp[0]
    assert isinstance(first, th.nn.Linear) and first.in_features == 2 * 10 + 2 + 3 * 10 * 125
    obs = tensors(observations(make_small_env, 256))
    preprocessed = preprocess_obs(obs, net.observation_space)
    assert isinstance(net.features(obs), tuple)  # the compact path is the one used

    def run(features: object) -> tuple[th.Tensor, list[th.Tensor]]:
        net.zero_grad()
        q = net.q_values(features)
        (q * th.linspace(-1.0, 1.0, q.shape[1])).square().sum().backward()
        return q.detach(), [p.grad.clone() for p in net.parameters() if p.requires_grad]

    q_compact, grads_compact = run(net.features(obs))
    q_dense, grads_dense = run(net.features_extractor(preprocessed))  # the full, mostly zero vector
    th.testing.assert_close(q_compact, q_dense, rtol=1e-5, atol=1e-5)
    for a, b in zip(grads_compact, grads_dense, strict=True):
        th.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)
    values, columns = net.features(obs)
    dense_columns = th.ones(first.in_features, dtype=th.bool)
    dense_columns[columns] = False
    assert not grads_compact[0][:, dense_columns].any()  # no gradient where the inputs are all zero
    th.testing.assert_close(first_layer_on_columns(first, values, columns), first(net.features_extractor(preprocessed)))


def test_the_target_shares_the_ablations_features_only(
    make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    for interference, shared in (("raw", True), ("none", True), ("ipnn", False)):
        kwargs = {"features_extractor_kwargs": {"interference": interference}}
        model = DoubleDQN("ReqibaPolicy", make_small_env(), policy_kwargs=kwargs, **small_dqn_kwargs)
        assert shares_features(model.q_net, model.q_net_target) is shared
    # the shared path gives exactly the targets of two separate forward passes
    raw_model = DoubleDQN("ReqibaPolicy", make_small_env(), policy_kwargs=RAW, seed=1, **small_dqn_kwargs)
    raw_model.learn(60)
    batch = raw_model.replay_buffer.sample(64)
    with th.no_grad():
        online = raw_model.q_net(batch.next_observations)
        target = raw_model.q_net_target(batch.next_observations)
        picked = target.gather(1, online.argmax(dim=1, keepdim=True))
    expected = batch.rewards + (1 - batch.dones) * raw_model.gamma * picked
    assert th.equal(raw_model.td_targets(batch), expected)


def fill(buffer: DictReplayBuffer, batch: dict[str, np.ndarray]) -> None:
    n = len(batch["height_m"])
    for i in range(n - 1):
        obs = {k: v[i : i + 1] for k, v in batch.items()}
        nxt = {k: v[i + 1 : i + 2] for k, v in batch.items()}
        buffer.add(obs, nxt, np.array([i % 10]), np.array([float(i)]), np.array([i % 20 == 19]), [{}])


def test_trimmed_buffer_samples_the_stored_observations(make_small_env: Callable[[], gym.Env]) -> None:
    env = make_small_env()
    keys = ReqibaExtractor(env.observation_space, interference="raw").used_keys
    trimmed = TrimmedReplayBuffer(200, env.observation_space, env.action_space, keys=keys)
    plain = DictReplayBuffer(200, env.observation_space, env.action_space)
    batch = observations(make_small_env, 100)
    fill(trimmed, batch)
    fill(plain, batch)
    used = max(int(np.flatnonzero(batch[k].any(axis=(0, 1)))[-1]) for k in FROZEN_KEYS) + 1
    assert trimmed.width == -(-used // 8) * 8 < 125
    assert set(trimmed.observations) == set(keys) and "candidate_distance_m" not in trimmed.observations
    np.random.seed(7)  # noqa: NPY002  (SB3 samples from NumPy's global RNG)
    a = trimmed.sample(50)
    np.random.seed(7)  # noqa: NPY002
    b = plain.sample(50)
    for got, want in ((a.observations, b.observations), (a.next_observations, b.next_observations)):
        for key in keys:
            pad = 125 - got[key].shape[-1] if key in FROZEN_KEYS else 0
            assert th.equal(th.nn.functional.pad(got[key], (0, pad)), want[key])
    for field in ("actions", "rewards", "dones"):
        assert th.equal(getattr(a, field), getattr(b, field))
    assert trimmed.bytes_per_transition() < plain.observations["interferer_mask"][0].nbytes * 6
    # a later observation that needs more slots widens the store and keeps what was stored
    late = {k: v[:2].copy() for k, v in batch.items()}
    late["interferer_mask"][1, 0, 100] = 1.0
    late["interferer_distance_m"][1, 0, 100] = 2500.0
    before = trimmed.observations["interferer_distance_m"][:99].copy()
    fill(trimmed, late)
    assert trimmed.width == 104
    np.testing.assert_array_equal(trimmed.observations["interferer_distance_m"][:99, ..., : before.shape[-1]], before)
    assert not trimmed.observations["interferer_distance_m"][:99, ..., before.shape[-1] :].any()
    assert trimmed.next_observations["interferer_distance_m"][99, 0, 0, 100] == 2500.0


@pytest.mark.integration
@pytest.mark.parametrize("interference", ["none", "raw"])
def test_the_ablations_train_exactly_as_with_sb3s_buffer(
    interference: str, make_small_env: Callable[[], gym.Env], small_dqn_kwargs: dict[str, int]
) -> None:
    kwargs = {"features_extractor_kwargs": {"interference": interference}}
    models = []
    for buffer_class in (None, DictReplayBuffer):  # each built and trained in turn: the global RNGs are seeded
        model = DoubleDQN(
            "ReqibaPolicy",
            make_small_env(),
            seed=2,
            policy_kwargs=kwargs,
            replay_buffer_class=buffer_class,
            **small_dqn_kwargs,
        )
        model.learn(100)
        models.append(model)
    trimmed, plain = models
    assert isinstance(trimmed.replay_buffer, TrimmedReplayBuffer) and type(plain.replay_buffer) is DictReplayBuffer
    assert trimmed._n_updates == 60
    for a, b in zip(trimmed.policy.state_dict().values(), plain.policy.state_dict().values(), strict=True):
        assert th.equal(a, b)
