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


# ------------------------------------------------------------------------------ the lean forward (ours)
def _module_call_q(net: DuelingQNetwork, obs: th.Tensor) -> th.Tensor:
    """Q-values through nn.Module.__call__ at every layer (what the lean forward must equal)."""
    latent = net.shared(net.features_extractor(obs))
    value, advantage = net.value_stream(latent), net.advantage_stream(latent)
    return value + advantage - advantage.mean(dim=1, keepdim=True)


@pytest.mark.parametrize("batch", [1, 5, 256])
def test_the_lean_forward_is_the_module_calls_bit_for_bit_with_the_same_gradients(batch: int) -> None:
    net = make(net_arch=[32], stream_arch=[16])
    obs = th.as_tensor(np.random.default_rng(batch).uniform(-1, 1, (batch, 6)), dtype=th.float32)
    lean, called = net(obs), _module_call_q(net, obs)
    assert th.equal(lean, called)
    grads = []
    for q in (lean, called):
        net.zero_grad()
        (q * th.arange(10.0)).sum().backward()
        grads.append([p.grad.clone() for p in net.parameters()])
    assert all(th.equal(a, b) for a, b in zip(*grads, strict=True))


def test_a_hook_on_any_layer_is_called_and_can_change_the_output() -> None:
    from reqiba_sb3.policies.q_networks import run_sequential

    net = make(net_arch=[32], stream_arch=[16])
    obs = th.ones((3, 6))
    before = net(obs)
    calls = []

    def hook(module: th.nn.Module, args: tuple, output: th.Tensor) -> th.Tensor:
        calls.append(type(module).__name__)
        return output * 2.0

    handle = net.advantage_stream[0].register_forward_hook(hook)
    after = net(obs)
    assert calls == ["Linear"] and not th.equal(after, before)
    assert th.equal(after, _module_call_q(net, obs))
    handle.remove()
    extractor_handle = net.features_extractor.register_forward_pre_hook(lambda module, args: (args[0] * 0.0,))
    assert th.equal(net(obs), _module_call_q(net, th.zeros((3, 6))))
    extractor_handle.remove()
    assert th.equal(net(obs), before) and th.equal(run_sequential(net.shared, obs[:, :6] @ th.eye(6)), net.shared(obs))


def test_preprocessing_is_skipped_only_when_it_changes_nothing() -> None:
    space = gym.spaces.Dict({"x": gym.spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32), "d": gym.spaces.Discrete(3)})
    net = DuelingQNetwork.__new__(DuelingQNetwork)
    th.nn.Module.__init__(net)
    net.observation_space = space
    assert net._preprocess_is_identity({"x": th.zeros((2, 6))})
    assert not net._preprocess_is_identity({"x": th.zeros((2, 6), dtype=th.float64)})  # .float() would cast
    assert not net._preprocess_is_identity({"x": th.zeros((2, 6)), "d": th.zeros(2)})  # one-hot encoded
    net.observation_space = gym.spaces.Dict({"x": gym.spaces.Box(0, 255, shape=(3, 8, 8), dtype=np.uint8)})
    assert not net._preprocess_is_identity({"x": th.zeros((2, 3, 8, 8))})  # an image: divided by 255


@pytest.mark.parametrize("kwargs", [{}, {"head_activation_fn": th.nn.ReLU}])
def test_the_layers_operations_give_the_module_calls_and_step_aside_for_hooks_and_other_layers(kwargs: dict) -> None:
    net = make(net_arch=[32], stream_arch=[16], **kwargs)
    features = th.as_tensor(np.random.default_rng(1).normal(0, 3, (9, 6)), dtype=th.float32)
    with th.no_grad():
        assert th.equal(net.q_values(features), _module_call_q(net, features))
    calls = []
    handle = net.value_stream[2].register_forward_hook(lambda module, args, output: calls.append(1) or output + 1.0)
    with th.no_grad():  # a hook: the module calls run, and the hook with them
        assert th.equal(net.q_values(features), _module_call_q(net, features)) and len(calls) == 2
    handle.remove()
    tanh = make(net_arch=[32], stream_arch=[16], activation_fn=th.nn.Tanh)  # other layers through their forward
    with th.no_grad():
        assert th.equal(tanh.q_values(features), _module_call_q(tanh, features))


def test_greedy_actions_on_stored_features_are_sb3s_predict() -> None:
    from stable_baselines3 import DQN

    import reqiba_sb3
    from reqiba_sb3.policies.frozen_stage import FEATURES_KEY

    model = reqiba_sb3.DoubleDQN("ReqibaPolicy", gym.make("Reqiba-v0", episode_steps=20), learning_starts=30, seed=2)
    model.learn(80)  # trained a little: the Q-values are not the initial ones
    obs = model._last_obs
    assert FEATURES_KEY in obs
    rng = np.random.default_rng(0)
    batch = {key: np.repeat(value, 16, axis=0) for key, value in obs.items()}
    batch[FEATURES_KEY] = (batch[FEATURES_KEY] + rng.normal(0, 1, batch[FEATURES_KEY].shape)).astype(np.float32)
    greedy = model.policy.greedy_actions(batch)
    assert len(set(greedy.tolist())) > 1  # the batch's actions differ: the comparison below is not one value
    model.exploration_rate = 0.0
    expected, _ = DQN.predict(model, batch, deterministic=True)
    assert np.array_equal(greedy, expected)
    with th.no_grad():
        q_plain = model.q_net.q_values(th.as_tensor(batch[FEATURES_KEY]))
        q_module = model.q_net({FEATURES_KEY: th.as_tensor(batch[FEATURES_KEY])})
    assert th.equal(q_plain, q_module)
