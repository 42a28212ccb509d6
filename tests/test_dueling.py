"""DuelingQNetwork: Q = V + A - mean(A) on its own outputs; shapes; constructor round trip."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.torch_layers import FlattenExtractor

from reqiba_sb3.policies.q_networks import DuelingQNetwork

OBS = gym.spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
ACT = gym.spaces.Discrete(10)


def make(**kwargs) -> DuelingQNetwork:
    th.manual_seed(0)
    return DuelingQNetwork(OBS, ACT, FlattenExtractor(OBS), features_dim=6, **kwargs)


@pytest.mark.parametrize("batch", [1, 7])
def test_q_is_value_plus_centred_advantage(batch: int) -> None:
    net = make()
    obs = th.as_tensor(np.random.default_rng(batch).uniform(-1, 1, (batch, 6)), dtype=th.float32)
    value, advantage = net.streams(obs)
    q = net(obs)
    assert value.shape == (batch, 1) and advantage.shape == (batch, 10) and q.shape == (batch, 10)
    th.testing.assert_close(q, value + advantage - advantage.mean(dim=1, keepdim=True))
    assert net._predict(obs).shape == (batch,)


def test_architecture_is_configurable() -> None:
    net = make(net_arch=[32], stream_arch=[16, 8])
    linear = [m for m in net.modules() if isinstance(m, th.nn.Linear)]
    # shared 6->32, value 32->16->8->1, advantage 32->16->8->10
    assert [(m.in_features, m.out_features) for m in linear] == [
        (6, 32),
        (32, 16),
        (16, 8),
        (8, 1),
        (32, 16),
        (16, 8),
        (8, 10),
    ]
    params = net._get_constructor_parameters()
    assert params["stream_arch"] == [16, 8] and params["net_arch"] == [32]


def test_default_streams_have_two_dense_layers_each() -> None:
    net = make()
    assert sum(isinstance(m, th.nn.Linear) for m in net.value_stream) == 2
    assert sum(isinstance(m, th.nn.Linear) for m in net.advantage_stream) == 2
    assert sum(isinstance(m, th.nn.Linear) for m in net.shared) == 1


def test_parent_init_runs_and_leaves_the_initial_weights_alone() -> None:
    net = make(net_arch=[32], stream_arch=[16])
    # QNetwork.__init__ ran (its attributes are set) and its plain head was dropped
    assert net.features_dim == 6 and net.net_arch == [32] and net.activation_fn is th.nn.ReLU
    assert not hasattr(net, "q_net")
    assert {k.split(".")[0] for k in net.state_dict()} == {"shared", "value_stream", "advantage_stream"}
    # the dueling layers drew exactly the numbers they would draw if nothing had been built before them
    th.manual_seed(0)
    FlattenExtractor(OBS)
    expected = [
        th.nn.Linear(6, 32),
        th.nn.Linear(32, 16),
        th.nn.Linear(16, 1),
        th.nn.Linear(32, 16),
        th.nn.Linear(16, 10),
    ]
    linear = [m for m in net.modules() if isinstance(m, th.nn.Linear)]
    for got, want in zip(linear, expected, strict=True):
        assert th.equal(got.weight, want.weight) and th.equal(got.bias, want.bias)
