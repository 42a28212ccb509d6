"""Nakagami-m fading in Reqiba-v0 (the paper's Appendix; reqiba_sb3.envs.fading)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import reqiba_sb3  # noqa: F401  (registers Reqiba-v0)
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import EpisodeObservations, Scenario
from reqiba_sb3.envs.fading import FadingGains, fading_generator, sample_gains
from reqiba_sb3.evaluation import episode_metrics

SMALL = {"area_m": 2000.0, "episode_steps": 30, "bs_density_per_km2": 8.0, "n_interferers": 40}


def _play(seed: int, episodes: int = 2, **fields: object) -> tuple[list[dict], np.ndarray, list[dict]]:
    """Observations, rewards and final infos of a fixed action sequence over a few episodes."""
    env = gym.make("Reqiba-v0", **SMALL, **fields)
    obs, _ = env.reset(seed=seed)
    observations, rewards, finals = [obs], [], []
    for _ in range(episodes):
        for t in range(SMALL["episode_steps"]):
            obs, reward, _, _, info = env.step((3 * t) % 10)
            observations.append(obs)
            rewards.append(reward)
        finals.append(info["reqiba_episode"])
        obs, _ = env.reset()
        observations.append(obs)
    return observations, np.array(rewards), finals


def _same_observations(a: list[dict], b: list[dict]) -> bool:
    return len(a) == len(b) and all(all(np.array_equal(x[k], y[k]) for k in x) for x, y in zip(a, b, strict=True))


def test_config_fields_are_validated() -> None:
    assert ReqibaConfig().fading == "none"
    assert (ReqibaConfig().nakagami_m_los, ReqibaConfig().nakagami_m_nlos) == (10.0, 1.0)
    with pytest.raises(ValueError, match=r"fading='rician' is invalid: allowed values are \['none', 'nakagami'\]"):
        ReqibaConfig(fading="rician")
    for name in ("nakagami_m_los", "nakagami_m_nlos"):
        with pytest.raises(ValueError, match=rf"{name}=0.0 is out of range: allowed \(0, inf\)"):
            ReqibaConfig(**{name: 0.0})
        with pytest.raises(ValueError, match=name):
            ReqibaConfig(**{name: float("nan")})


def test_without_fading_the_sinr_uses_the_fade_free_power() -> None:
    sc = Scenario.generate(ReqibaConfig(**SMALL), np.random.default_rng(0))
    assert sc.fading is None
    assert sc.link_power_w is sc.omni_power_w  # the very array: no-fading episodes are unchanged


def test_fading_does_not_touch_the_episode_generator() -> None:
    """The world, and the generator's state after it, are the same with and without fading."""
    cfg = ReqibaConfig(**SMALL)
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    a = Scenario.generate(cfg, rng_a)
    b = Scenario.generate(cfg.replace(fading="nakagami"), rng_b)
    assert np.array_equal(a.bs_xy, b.bs_xy) and np.array_equal(a.trajectory, b.trajectory)
    assert np.array_equal(a.grid.heights_m, b.grid.heights_m)
    assert rng_a.bit_generator.state == rng_b.bit_generator.state
    assert b.fading is not None and b.fading.shape == (cfg.episode_steps, b.n_bs)


def test_gains_have_the_nakagami_moments() -> None:
    """Gamma(m, 1/m): mean 1, variance 1/m, for each channel type."""
    cfg = ReqibaConfig(fading="nakagami", nakagami_m_los=4.0, nakagami_m_nlos=1.0)
    g = sample_gains(cfg, (400, 500), np.random.default_rng(1))
    assert g is not None
    for gains, m in ((g.los, 4.0), (g.nlos, 1.0)):
        assert gains.mean() == pytest.approx(1.0, abs=0.01)
        assert gains.var() == pytest.approx(1.0 / m, rel=0.03)
    assert abs(np.corrcoef(g.los.ravel(), g.nlos.ravel())[0, 1]) < 0.01
    assert sample_gains(ReqibaConfig(), (3, 4), np.random.default_rng(1)) is None


def test_fading_generator_reads_the_state_without_advancing_it() -> None:
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    first = fading_generator(rng).random(5)
    assert rng.bit_generator.state == before
    assert np.array_equal(fading_generator(rng).random(5), first)  # a function of the state
    rng.random()
    assert not np.array_equal(fading_generator(rng).random(5), first)
    mt = np.random.Generator(np.random.MT19937(5))  # a state holding an array
    assert fading_generator(mt).random() == fading_generator(np.random.Generator(np.random.MT19937(5))).random()


def test_scenario_sinrs_are_faded_link_by_link() -> None:
    """Every SINR of the scenario is eta h_s p_s / (eta sum_j h_j p_j + sigma^2), recomputed here by brute force."""
    cfg = ReqibaConfig(**SMALL, fading="nakagami", nakagami_m_los=2.0)
    sc = Scenario.generate(cfg, np.random.default_rng(11))
    assert sc.fading is not None
    gains = np.where(sc.los, sc.fading.los, sc.fading.nlos)
    power = sc.omni_power_w * gains
    eta = 16.0 * np.pi / cfg.beamwidth_rad**2
    t, s = 5, int(sc.candidate_ids[5, 3])
    mask = sc.illuminated(t, s)
    expected = eta * power[t, s] / (eta * power[t, mask].sum() + cfg.noise_w)
    assert sc.directional_sinr()[t, s] == pytest.approx(expected, rel=1e-12)
    assert sc.candidate_sinr[t, 3] == pytest.approx(expected, rel=1e-12)
    ids = sc.closest_ids
    np.testing.assert_allclose(sc.served_sinr(ids), sc.directional_sinr()[np.arange(sc.n_steps), ids], rtol=1e-12)
    np.testing.assert_allclose(sc.closest_sinr, sc.served_sinr(ids), rtol=1e-12)
    # the observation side stays fade-free
    fade_free = Scenario.generate(cfg.replace(fading="none"), np.random.default_rng(11))
    np.testing.assert_array_equal(sc.omni_power_w, fade_free.omni_power_w)
    assert not np.allclose(sc.directional_sinr(), fade_free.directional_sinr())


def test_observations_are_identical_with_and_without_fading() -> None:
    plain, plain_rewards, _ = _play(seed=5)
    faded, faded_rewards, _ = _play(seed=5, fading="nakagami")
    assert _same_observations(plain, faded)
    assert not np.allclose(plain_rewards, faded_rewards)


def test_rayleigh_fading_differs_and_repeats_under_the_seed() -> None:
    _, plain, _ = _play(seed=9)
    obs_a, faded, faded_final = _play(seed=9, fading="nakagami", nakagami_m_los=1.0, nakagami_m_nlos=1.0)
    obs_b, again, again_final = _play(seed=9, fading="nakagami", nakagami_m_los=1.0, nakagami_m_nlos=1.0)
    np.testing.assert_array_equal(faded, again)
    assert faded_final == again_final and _same_observations(obs_a, obs_b)
    assert abs(faded.sum() / plain.sum() - 1.0) > 0.01
    assert np.mean(np.abs(faded - plain) > 1e-3) > 0.5  # most steps' rewards move


def test_nearly_deterministic_gains_give_the_fade_free_episode() -> None:
    """m = 1e5: gains within ~0.3% of 1, so the episode equals the fade-free one within 0.5%."""
    _, plain, plain_final = _play(seed=4)
    _, faded, faded_final = _play(seed=4, fading="nakagami", nakagami_m_los=1e5, nakagami_m_nlos=1e5)
    assert faded.sum() == pytest.approx(plain.sum(), rel=0.005)
    for a, b in zip(plain_final, faded_final, strict=True):
        assert b["throughput"] == pytest.approx(a["throughput"], rel=0.005)
        assert b["closest_throughput"] == pytest.approx(a["closest_throughput"], rel=0.005)
    np.testing.assert_allclose(faded, plain, rtol=0.02, atol=1e-9)


def test_the_reward_is_the_rate_of_the_faded_sinr_and_metrics_agree() -> None:
    """The env's reward, its episode summary and evaluation.episode_metrics see the same faded SINR."""
    cfg = ReqibaConfig(**SMALL, fading="nakagami", handover_penalty=0.5)
    env = gym.make("Reqiba-v0", config=cfg)
    env.reset(seed=2)
    sc = env.unwrapped.scenario
    initial = env.unwrapped.initial_bs
    bs, rewards = [], []
    for t in range(cfg.episode_steps):
        _, reward, _, _, info = env.step(t % cfg.n_candidates)
        bs.append(info["bs_id"])
        rewards.append(reward)
    ids = np.array(bs)
    rate = np.log2(1.0 + sc.served_sinr(ids))
    handover = ids != np.concatenate([[initial], ids[:-1]])
    np.testing.assert_allclose(rewards, np.where(handover, 0.5 * rate, rate), rtol=1e-12)
    metrics = episode_metrics(sc, ids, initial)
    assert metrics.throughput == pytest.approx(info["reqiba_episode"]["throughput"], rel=1e-12)


def test_from_arrays_takes_the_gains() -> None:
    cfg = ReqibaConfig(**SMALL)
    base = Scenario.generate(cfg, np.random.default_rng(0))
    args = (base.bs_xy, base.grid.heights_m, base.trajectory)
    faded_cfg = cfg.replace(fading="nakagami")
    ones = np.ones((cfg.episode_steps, base.n_bs))
    unit = Scenario.from_arrays(faded_cfg, *args, fading_gains=ones)
    np.testing.assert_allclose(unit.directional_sinr(), base.directional_sinr(), rtol=1e-12)
    s = int(base.closest_ids[0])
    doubled = ones.copy()
    doubled[:, s] = 2.0  # BS s's links gain 3 dB at every step
    twice = Scenario.from_arrays(faded_cfg, *args, fading_gains=doubled)
    assert twice.directional_sinr()[0, s] == pytest.approx(2.0 * base.directional_sinr()[0, s], rel=1e-12)
    with pytest.raises(ReqibaValueError, match="needs the fading gains"):
        Scenario.from_arrays(faded_cfg, *args)
    with pytest.raises(ReqibaValueError, match="config.fading='none'"):
        Scenario.from_arrays(cfg, *args, fading_gains=ones)
    with pytest.raises(ReqibaValueError, match="fading_gains must be a finite"):
        Scenario.from_arrays(faded_cfg, *args, fading_gains=ones[:, :-1])
    with pytest.raises(ReqibaValueError, match="fading_gains must be a finite"):
        Scenario.from_arrays(faded_cfg, *args, fading_gains=-ones)


def test_fading_gains_checks() -> None:
    with pytest.raises(ReqibaValueError, match="shapes differ"):
        FadingGains(np.ones((2, 3)), np.ones((2, 4)))
    with pytest.raises(ReqibaValueError, match=r"fading gains \(nlos\)"):
        FadingGains(np.ones((2, 3)), np.full((2, 3), np.nan))
    g = FadingGains(np.arange(6.0).reshape(3, 2), np.zeros((3, 2)))
    np.testing.assert_array_equal(g.at_steps([2, 0]).los, [[4.0, 5.0], [0.0, 1.0]])
    np.testing.assert_array_equal(g.for_links([[True, False]] * 3), [[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]])


def test_observation_builder_is_fade_free_but_reports_faded_sinr() -> None:
    cfg = ReqibaConfig(**SMALL)
    plain = EpisodeObservations.build(Scenario.generate(cfg, np.random.default_rng(6)))
    faded = EpisodeObservations.build(Scenario.generate(cfg.replace(fading="nakagami"), np.random.default_rng(6)))
    for key, value in plain.arrays.items():
        np.testing.assert_array_equal(value, faded.arrays[key])
    np.testing.assert_array_equal(plain.info["candidate_omni_sinr"], faded.info["candidate_omni_sinr"])
    assert not np.allclose(plain.info["candidate_sinr"], faded.info["candidate_sinr"])


def test_prior_dataset_with_fading_keeps_the_features_and_fades_the_labels() -> None:
    """The prior classifier's dataset (sub-scenarios of sampled positions) carries the positions' gains."""
    from reqiba_sb3.baselines.prior.dataset import generate_prior_dataset

    cfg = ReqibaConfig(**SMALL)
    plain = generate_prior_dataset(cfg, 4, 5, seed=1)
    faded = generate_prior_dataset(cfg.replace(fading="nakagami"), 4, 5, seed=1)
    np.testing.assert_array_equal(plain.features, faded.features)  # observations: fade-free
    assert not np.allclose(plain.candidate_sinr, faded.candidate_sinr)
    np.testing.assert_array_equal(faded.labels, np.argmax(faded.candidate_sinr, axis=1))
