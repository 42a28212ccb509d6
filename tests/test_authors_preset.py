"""The authors' published code as options: their Q-network (``architecture="authors"``), their state
scaling (``scaling="authors"``), the MSE loss and the ``authors`` preset, whose values reach the model."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch as th
from torch import nn
from torch.nn import functional as F

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.algorithms.hyperparams import check_hyperparams, check_policy_kwargs
from reqiba_sb3.policies.frozen_stage import PRECOMPUTED_KEY
from reqiba_sb3.training import make_model, train
from reqiba_sb3.training.presets import AUTHORS_SCENARIO, PRESETS, preset_policy_kwargs

TINY = ReqibaConfig(episode_steps=20, n_interferers=20)


def layer_kinds(seq: nn.Sequential) -> list[tuple[str, int, int] | str]:
    return [
        (type(m).__name__, m.in_features, m.out_features) if isinstance(m, nn.Linear) else type(m).__name__ for m in seq
    ]


@pytest.mark.parametrize(("interference", "zeta", "features"), [("ipnn", 10, 32), ("none", 10, 22), ("ipnn", 6, 20)])
def test_the_authors_network_layers_and_activations(interference: str, zeta: int, features: int) -> None:
    model = make_model(TINY.replace(n_candidates=zeta), preset_name="authors", interference=interference)
    width = 3 * zeta + 2  # their inputNum, whatever the interference input
    for net in (model.policy.q_net, model.policy.q_net_target):
        assert layer_kinds(net.shared) == [("Linear", features, width), "Identity"]
        assert layer_kinds(net.value_stream) == [("Linear", width, width), "Identity", ("Linear", width, 1), "ReLU"]
        assert layer_kinds(net.advantage_stream) == [
            ("Linear", width, width),
            "Identity",
            ("Linear", width, zeta),
            "ReLU",
        ]
    # linear layers, then ReLU: each stream is relu(affine(features)); V, A >= 0 and Q = V + A - mean(A)
    net = model.policy.q_net
    x = th.randn(64, features) * 3.0
    with th.no_grad():
        value, advantage = net.value_stream(net.shared(x)), net.advantage_stream(net.shared(x))
        w = net.value_stream[2].weight @ net.value_stream[0].weight @ net.shared[0].weight
        b = net.value_stream[2](net.value_stream[0](net.shared[0].bias[None]))
        assert th.allclose(value, (x @ w.T + b).clamp_min(0.0), atol=1e-5)
        assert (value >= 0).all() and (advantage >= 0).all() and (advantage > 0).any()
        q = net.q_values(x)
    assert th.allclose(q, value + advantage - advantage.mean(dim=1, keepdim=True))


def test_the_authors_architecture_refuses_other_layer_settings() -> None:
    with pytest.raises(ValueError, match=r"architecture='authors' sets \['net_arch'\] itself"):
        make_model(TINY, preset_name="fast", policy_kwargs={"architecture": "authors", "net_arch": [64]})
    with pytest.raises(ValueError, match=r"policy_kwargs architecture='keras' is invalid: allowed one of"):
        check_policy_kwargs({"architecture": "keras"})
    with pytest.raises(ValueError, match=r"hyperparameter loss='l1' is invalid: allowed one of \['huber', 'mse'\]"):
        check_hyperparams({"loss": "l1"})


def test_the_authors_preset_reaches_the_model() -> None:
    config = TINY.replace(noise_w=1e-12)
    model = make_model(config, preset_name="authors")
    episodes, kwargs = PRESETS["authors"].episodes, PRESETS["authors"].hyperparams
    assert episodes == 1000
    got = {
        "learning_starts": model.learning_starts,
        "gradient_steps": model.gradient_steps,
        "batch_size": model.batch_size,
        "loss": model.loss,
        "gamma": model.gamma,
        "buffer_size": model.buffer_size,
        "target_update_episodes": model.target_update_episodes,
        "exploration_decay": model.exploration_decay,
        "train_freq": model.train_freq.frequency,
    }
    assert got == {
        "learning_starts": 10_000,
        "gradient_steps": 20,
        "batch_size": 2048,
        "loss": "mse",
        "gamma": 0.1,
        "buffer_size": 10_000,
        "target_update_episodes": 5,
        "exploration_decay": 0.995,
        "train_freq": 1,
    }
    assert {k: kwargs[k] for k in got if k != "train_freq"} == {k: v for k, v in got.items() if k != "train_freq"}
    extractor = model.policy.q_net.features_extractor
    assert (model.policy.architecture, extractor.scaling, extractor.noise_w) == ("authors", "authors", 1e-12)
    # the caller's policy kwargs go over the preset's, key by key inside features_extractor_kwargs
    mixed = preset_policy_kwargs("authors", {"features_extractor_kwargs": {"scaling": "ours"}})
    assert mixed == {"architecture": "authors", "features_extractor_kwargs": {"scaling": "ours"}}
    assert preset_policy_kwargs("fast") == {}
    assert ReqibaConfig(**AUTHORS_SCENARIO).episode_steps == 99


def test_the_authors_state_scaling_hand_computed() -> None:
    model = make_model(TINY.replace(noise_w=1e-12), preset_name="authors")
    extractor = model.policy.q_net.features_extractor
    zeta = 10
    obs = {
        "height_m": th.tensor([[150.0]]),
        "signal_power_dbm": th.full((1, zeta), -60.0),
        "serving": th.eye(zeta)[[3]],
        "final_step": th.tensor([[1.0]]),
        PRECOMPUTED_KEY: th.full((1, zeta), -90.0),  # 1e-12 W of interference
    }
    features = extractor(obs)[0]
    assert features[0].item() == pytest.approx(0.5)  # 150 m / 300 m
    assert features[1 : 1 + zeta].numpy() == pytest.approx(np.full(zeta, (math.log10(2e-12)) / 10), rel=1e-6)
    assert features[1 + zeta].item() == 1.0  # the final-step flag
    assert features[2 + zeta : 2 + 2 * zeta].numpy() == pytest.approx(np.full(zeta, -0.9), rel=1e-6)  # log10(1e-9)/10
    assert features[2 + 2 * zeta :].tolist() == th.eye(zeta)[3].tolist()


@pytest.mark.parametrize(("loss", "reference"), [("mse", F.mse_loss), ("huber", F.smooth_l1_loss)])
def test_the_loss_option_is_the_loss_minimised(loss: str, reference) -> None:
    model = make_model(
        TINY,
        preset_name="fast",
        overrides={"loss": loss, "learning_starts": 60, "batch_size": 32, "train_freq": 4},
    )
    model.learn(total_timesteps=120)
    np.random.seed(7)  # noqa: NPY002  (SB3 samples the replay buffer with the legacy global generator)
    batch = model.replay_buffer.sample(32)
    with th.no_grad():
        target = model.td_targets(batch)
        current = th.gather(model.q_net(batch.observations), dim=1, index=batch.actions.long())
        expected = reference(current, target).item()
        assert abs(F.mse_loss(current, target).item() - F.smooth_l1_loss(current, target).item()) > 1e-3
    np.random.seed(7)  # noqa: NPY002  (SB3 samples the replay buffer with the legacy global generator)
    model.train(gradient_steps=1, batch_size=32)
    assert model.logger.name_to_value["train/loss"] == pytest.approx(expected, rel=1e-5)


@pytest.mark.slow
def test_the_authors_network_learns_above_random_and_closest() -> None:
    """Their network, state scaling and MSE loss at the CI-sized budget of tests/test_learning.py (one
    gradient step every 2 env steps on batches of 64, not their 20 per step on 2048: that budget is
    hours), on fixed seeds: the greedy policy beats random and closest BS on held-out episodes."""
    from tests.test_learning import HELD_OUT, greedy_summaries, random_summaries

    config = ReqibaConfig()
    result = train(
        config,
        episodes=25,
        preset_name="authors",
        seed=0,
        overrides={
            "learning_starts": 500,
            "batch_size": 64,
            "train_freq": 2,
            "gradient_steps": 1,
            "exploration_decay": 0.85,
        },
    )
    trained = greedy_summaries(result.model, config, HELD_OUT)
    t = np.array([s["throughput"] for s in trained])
    closest = np.array([s["closest_throughput"] for s in trained])
    r = np.array([s["throughput"] for s in random_summaries(config, HELD_OUT)])
    assert t.mean() > 2.0 * r.mean(), (t.mean(), r.mean())
    assert t.sum() / closest.sum() > 1.0, t.sum() / closest.sum()


def test_a_model_of_the_authors_preset_saves_and_loads(tmp_path) -> None:
    from reqiba_sb3.model_files import load_model
    from reqiba_sb3.training import save_model

    model = make_model(TINY, preset_name="authors")
    loaded = load_model(save_model(model, tmp_path / "authors.zip"))
    assert (loaded.policy.architecture, loaded.loss, loaded.learning_starts) == ("authors", "mse", 10_000)
    assert loaded.policy.q_net.features_extractor.scaling == "authors"
    obs = {k: th.as_tensor(v) for k, v in model.env.reset().items()}
    with th.no_grad():
        assert th.equal(model.policy.q_net(obs), loaded.policy.q_net(obs))
