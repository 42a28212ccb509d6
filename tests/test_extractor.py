"""ReqibaExtractor: feature layout, ablations, the frozen stage contract, and frozen-ness under SB3."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import DQN

import reqiba_sb3  # registers Reqiba-v0
from reqiba_sb3.envs.reqiba_env import _observation_space
from reqiba_sb3.policies import INTERFERENCE_FLOOR_DBM, PRECOMPUTED_KEY, ReqibaExtractor
from reqiba_sb3.policies.extractors import FROZEN_KEYS

SMALL = {"n_candidates": 4, "n_interferers": 6}


def _space(**fields) -> gym.spaces.Dict:
    return _observation_space(reqiba_sb3.ReqibaConfig(**fields))


def _hand_obs() -> dict[str, torch.Tensor]:
    """Two observations, zeta = 4, xi = 6, with hand-chosen values."""
    z, xi = 4, 6
    dist = torch.zeros(2, z, xi)
    los = torch.zeros(2, z, xi)
    mask = torch.zeros(2, z, xi)
    dist[0, 0, :2] = torch.tensor([300.0, 1200.0])
    los[0, 0, 0] = 1.0
    mask[0, 0, :2] = 1.0
    dist[0, 2, :3] = torch.tensor([50.0, 800.0, 2500.0])
    mask[0, 2, :3] = 1.0
    dist[1, 1, 0] = 2000.0
    los[1, 1, 0] = 1.0
    mask[1, 1, 0] = 1.0
    return {
        "height_m": torch.tensor([[100.0], [250.0]]),
        "signal_power_dbm": torch.tensor([[-50.0, -75.0, -100.0, -250.0], [-60.0, -60.0, -90.0, -40.0]]),
        "serving": torch.tensor([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]),
        "candidate_distance_m": torch.ones(2, z),
        "candidate_los": torch.zeros(2, z),
        "interferer_distance_m": dist,
        "interferer_los": los,
        "interferer_mask": mask,
        "final_step": torch.tensor([[0.0], [1.0]]),
    }


@pytest.fixture(scope="module")
def extractor() -> ReqibaExtractor:
    return ReqibaExtractor(_space(**SMALL))


def test_feature_layout_is_the_documented_normalisation(extractor: ReqibaExtractor) -> None:
    obs = _hand_obs()
    feats = extractor(obs)
    assert extractor.features_dim == 3 * 4 + 2 == feats.shape[1]
    ipnn = extractor.ipnn
    w = ipnn.interference_w(
        obs["interferer_distance_m"], obs["interferer_los"], obs["interferer_mask"], obs["height_m"][:, :, None]
    )
    i_dbm = 10 * torch.log10(w.clamp_min(1e-18)) + 30
    expected = torch.cat(
        [
            torch.tensor([[-50.0 / 150.0], [100.0 / 150.0]]),  # (100 - 150) / 150, (250 - 150) / 150
            (i_dbm + 75.0) / 25.0,
            obs["final_step"],
            torch.tensor([[1.0, 0.0, -1.0, -7.0], [0.6, 0.6, -0.6, 1.4]]),  # (p + 75) / 25
            obs["serving"],
        ],
        dim=1,
    )
    torch.testing.assert_close(feats, expected, rtol=1e-6, atol=1e-6)
    # Rows without interferers sit exactly at the documented floor: -150 dBm -> feature -3.
    empty = obs["interferer_mask"].sum(-1) == 0
    assert int(empty.sum()) == 5
    i_part = feats[:, 1:5]
    assert torch.all(i_part[empty] == (INTERFERENCE_FLOOR_DBM + 75.0) / 25.0)
    assert torch.all(torch.isfinite(feats))
    # A real row is above the floor, and a LoS interferer at 300 m dominates one at 2000 m.
    assert torch.all(i_part[~empty] > -3.0 + 1.0)


def test_frozen_stage_and_precomputed_key_are_bit_identical(extractor: ReqibaExtractor) -> None:
    obs = _hand_obs()
    stage = extractor.interference_dbm(obs)
    assert stage.shape == (2, 4) and stage.dtype == torch.float32 and not stage.requires_grad
    reduced = {k: v for k, v in obs.items() if k not in extractor.frozen_keys}
    reduced[PRECOMPUTED_KEY] = stage
    assert torch.equal(extractor(obs), extractor(reduced))
    assert extractor.frozen_keys == FROZEN_KEYS
    # Per observation, another batch composition changes at most the last float32 bits (GEMM blocking).
    alone = extractor.interference_dbm({k: v[1:] for k, v in obs.items()})
    torch.testing.assert_close(alone, stage[1:], rtol=1e-6, atol=1e-4)


def test_ablation_variants() -> None:
    space = _space(**SMALL)
    obs = _hand_obs()
    none = ReqibaExtractor(space, interference="none")
    raw = ReqibaExtractor(space, interference="raw")
    assert none.ipnn is None and raw.ipnn is None
    assert none.interference_dbm(obs) is None and raw.interference_dbm(obs) is None
    assert none.frozen_keys == () == raw.frozen_keys
    assert none.features_dim == 2 * 4 + 2 and raw.features_dim == 2 * 4 + 2 + 3 * 4 * 6
    full = ReqibaExtractor(space)(obs)
    f_none = none(obs)
    torch.testing.assert_close(f_none, torch.cat([full[:, :1], full[:, 5:]], dim=1))  # i_zeta dropped
    f_raw = raw(obs)
    torch.testing.assert_close(f_raw[:, : none.features_dim], f_none)
    tail = f_raw[:, none.features_dim :].reshape(2, 3, 4 * 6)
    torch.testing.assert_close(tail[:, 0], obs["interferer_distance_m"].flatten(1) / 1000.0)
    torch.testing.assert_close(tail[:, 1], obs["interferer_los"].flatten(1))
    torch.testing.assert_close(tail[:, 2], obs["interferer_mask"].flatten(1))
    # "none" works on a space without the interferer keys at all.
    reduced = gym.spaces.Dict({k: v for k, v in space.spaces.items() if k not in FROZEN_KEYS})
    assert ReqibaExtractor(reduced, interference="none").features_dim == 10


def test_ipnn_stays_frozen_and_in_eval_mode(extractor: ReqibaExtractor) -> None:
    names = [n for n, _ in extractor.named_parameters()]
    assert names and all(n.startswith("ipnn.") for n in names)
    assert all(not p.requires_grad for p in extractor.parameters())
    extractor.train()
    assert extractor.training and not extractor.ipnn.training
    extractor.eval()
    assert not extractor.ipnn.training


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"interference": "both"}, "interference='both'"),
        ({"ipnn_weights": "/nonexistent/w.safetensors"}, "does not exist"),
    ],
)
def test_bad_arguments(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        ReqibaExtractor(_space(**SMALL), **kwargs)


def test_bad_observation_space() -> None:
    with pytest.raises(ValueError, match="spaces.Dict"):
        ReqibaExtractor(gym.spaces.Box(0, 1, (3,)))
    space = _space(**SMALL)
    no_mask = gym.spaces.Dict({k: v for k, v in space.spaces.items() if k != "interferer_mask"})
    with pytest.raises(ValueError, match="interferer_mask"):
        ReqibaExtractor(no_mask)


def test_config_check_rejects_weights_of_another_channel() -> None:
    cfg = reqiba_sb3.ReqibaConfig(**SMALL, alpha_los=2.4)
    with pytest.raises(ValueError, match="alpha_los"):
        ReqibaExtractor(_observation_space(cfg), config=cfg.to_dict())
    ok = reqiba_sb3.ReqibaConfig(**SMALL, uav_height_m=60.0)
    ReqibaExtractor(_observation_space(ok), config=ok.to_dict())


def test_frozen_through_sb3_dqn_training_and_save_load(tmp_path) -> None:
    env = gym.make("Reqiba-v0", episode_steps=20, n_interferers=20)
    model = DQN(
        "MultiInputPolicy",
        env,
        policy_kwargs={"features_extractor_class": ReqibaExtractor},
        learning_starts=20,
        buffer_size=200,
        batch_size=16,
        train_freq=2,
        target_update_interval=10,
        seed=0,
        device="cpu",
    )
    before = {k: v.clone() for k, v in model.q_net.features_extractor.ipnn.state_dict().items()}
    head_before = [p.clone() for n, p in model.q_net.named_parameters() if not n.startswith("features_extractor.")]
    model.learn(total_timesteps=120)
    assert model._n_updates > 10
    ext = model.q_net.features_extractor
    for k, v in ext.ipnn.state_dict().items():
        assert torch.equal(v, before[k]), k  # bit-identical
    for k, v in model.q_net_target.features_extractor.ipnn.state_dict().items():
        assert torch.equal(v, before[k]), k
    head_after = [p for n, p in model.q_net.named_parameters() if not n.startswith("features_extractor.")]
    assert any(not torch.equal(a, b) for a, b in zip(head_before, head_after, strict=True))  # the head did learn
    model.policy.set_training_mode(True)
    assert model.q_net.training and not ext.ipnn.training

    model.save(tmp_path / "dqn.zip")
    loaded = DQN.load(tmp_path / "dqn.zip", device="cpu")
    ipnn = loaded.q_net.features_extractor.ipnn
    assert all(not p.requires_grad for p in ipnn.parameters())
    loaded.policy.set_training_mode(True)
    assert not ipnn.training
    for k, v in ipnn.state_dict().items():
        assert torch.equal(v, before[k]), k
    obs, _ = env.reset(seed=3)
    assert loaded.predict(obs, deterministic=True)[0] == model.predict(obs, deterministic=True)[0]


def test_empty_rows_in_a_real_episode_give_the_floor_not_nan() -> None:
    """A high flight with a narrow beam over sparse BSs has empty interferer rows (the illuminated
    ring of a close BS is small); their i_zeta is the finite floor."""
    env = gym.make("Reqiba-v0", uav_height_m=200.0, beamwidth_deg=30.0, bs_density_per_km2=1.0)
    ext = ReqibaExtractor(env.observation_space)
    obs, _ = env.reset(seed=1)
    batch = []
    for _ in range(40):
        batch.append(obs)
        obs, *_ = env.step(0)
    tensors = {k: torch.as_tensor(np.stack([o[k] for o in batch])) for k in batch[0]}
    i_dbm = ext.interference_dbm(tensors)
    empty = tensors["interferer_mask"].sum(-1) == 0
    assert bool(empty.any()) and bool((~empty).any())
    assert torch.all(i_dbm[empty] == INTERFERENCE_FLOOR_DBM)
    assert torch.all(torch.isfinite(ext(tensors)))
    assert math.isfinite(float(i_dbm[~empty].min())) and float(i_dbm[~empty].min()) > INTERFERENCE_FLOOR_DBM
