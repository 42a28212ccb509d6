"""Scenario: a 3-BS, 1-building world worked out by hand, and invariants on random scenarios."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.envs import Scenario

# One 200 m building on [-100, 100]^2 (beta = 1/km^2, delta = 0.04 in a 1 km square), 60 m tall.
HAND = ReqibaConfig(
    area_m=1000.0,
    building_density_per_km2=1.0,
    building_coverage=0.04,
    episode_steps=1,
    n_candidates=2,
    n_interferers=2,
    uav_height_m=100.0,
    bs_height_m=30.0,
    beamwidth_deg=45.0,
)
BS = np.array([[300.0, 0.0], [-150.0, 0.0], [450.0, 50.0]])


def hand_power(r: float, los: bool) -> float:
    dg = 70.0
    s = math.sin(math.atan(dg / r))
    mu = math.sin(4 * math.pi * s) ** 2 / (8 * math.sin(math.pi / 2 * s) ** 2)
    alpha = 2.1 if los else 4.0
    return 40.0 * mu * 10 ** (-3.84) * (r * r + dg * dg) ** (-alpha / 2)


@pytest.fixture
def hand() -> Scenario:
    return Scenario.from_arrays(HAND, BS, np.array([[60.0]]), np.array([[0.0, 0.0]]))


def test_hand_line_of_sight(hand: Scenario) -> None:
    # BS0: enters the footprint at x = 100, ray height 30 + 70*200/300 = 76.7 m > 60 m -> LoS
    # BS1: enters at x = -100, ray height 30 + 70*50/150 = 53.3 m < 60 m -> NLoS
    # BS2: enters at (100, 11.1), 350/450 of the way: 30 + 70*0.778 = 84.4 m -> LoS
    assert hand.los[0].tolist() == [True, False, True]


def test_hand_powers_and_candidates(hand: Scenario) -> None:
    r = [300.0, 150.0, math.hypot(450.0, 50.0)]
    expected = [hand_power(r[0], True), hand_power(r[1], False), hand_power(r[2], True)]
    np.testing.assert_allclose(hand.omni_power_w[0], expected, rtol=1e-12)
    np.testing.assert_allclose(hand.horizontal_m[0], r)
    # slot 0 = the closest BS (BS1), slot 1 = the strongest by omni power
    assert hand.candidates(0).tolist() == [1, int(np.argmax(expected))]


def test_hand_illuminated_sets(hand: Scenario) -> None:
    # pointing at BS0: phi = atan(70/300) = 13.1 deg < 22.5 -> v = inf, u = 70/tan(35.6 deg) = 97.7 m;
    # BS2 at 452.8 m and bearing 6.3 deg is inside, BS1 (bearing 180 deg) is not.
    assert hand.illuminated(0, 0).tolist() == [False, False, True]
    # pointing at BS1: phi = 25.0 deg -> u = 64.1 m, v = 70/tan(2.5 deg) = 1590 m, bearing 180: nobody else
    assert hand.illuminated(0, 1).tolist() == [False, False, False]
    # pointing at BS2: phi = 8.8 deg -> u = 70/tan(31.3 deg) = 115 m, v = inf; BS0 at 300 m, 6.3 deg away
    assert hand.illuminated(0, 2).tolist() == [True, False, False]


def test_hand_directional_sinr(hand: Scenario) -> None:
    r = [300.0, 150.0, math.hypot(450.0, 50.0)]
    p = [hand_power(r[0], True), hand_power(r[1], False), hand_power(r[2], True)]
    eta, noise = 256 / math.pi, 8e-13
    expected = [eta * p[0] / (eta * p[2] + noise), eta * p[1] / noise, eta * p[2] / (eta * p[0] + noise)]
    np.testing.assert_allclose(hand.directional_sinr()[0], expected, rtol=1e-12)
    ids = hand.candidates(0)
    np.testing.assert_allclose(hand.candidate_sinr[0], np.array(expected)[ids], rtol=1e-12)
    np.testing.assert_allclose(hand.candidate_interference_w[0], [0.0, p[2] if ids[1] == 0 else p[0]], rtol=1e-12)


def test_hand_interferer_lists(hand: Scenario) -> None:
    ids, mask = hand.interferer_ids
    slot_bs = hand.candidates(0)
    assert mask[0, 0].tolist() == [False, False]  # BS1 has no interferers
    other = 2 if slot_bs[1] == 0 else 0
    assert mask[0, 1].tolist() == [True, False]
    assert ids[0, 1, 0] == other and ids[0, 1, 1] == 0


# ---------------------------------------------------------------- invariants on random scenarios
@pytest.fixture(scope="module")
def random_scenarios() -> list[Scenario]:
    rng = np.random.default_rng(11)
    configs = [
        ReqibaConfig(),
        ReqibaConfig(uav_height_m=20.0, bs_density_per_km2=10.0, turn_probability=0.5),
        ReqibaConfig(uav_height_m=200.0, beamwidth_deg=90.0, building_density_per_km2=1000.0),
    ]
    return [Scenario.generate(cfg, rng) for cfg in configs]


def test_sinr_never_exceeds_snr(random_scenarios: list[Scenario]) -> None:
    for sc in random_scenarios:
        eta = 16 * math.pi / sc.config.beamwidth_rad**2
        snr = eta * sc.omni_power_w / sc.config.noise_w
        assert np.all(sc.directional_sinr() <= snr * (1 + 1e-12))
        assert np.any(sc.directional_sinr() < 0.5 * snr)  # interference matters somewhere


def test_candidate_slots_are_sorted(random_scenarios: list[Scenario]) -> None:
    for sc in random_scenarios:
        half = sc.config.n_candidates // 2
        cand = sc.candidate_ids
        d = np.take_along_axis(sc.horizontal_m, cand[:, :half], axis=1)
        p = np.take_along_axis(sc.omni_power_w, cand[:, half:], axis=1)
        assert np.all(np.diff(d, axis=1) >= 0) and np.all(np.diff(p, axis=1) <= 0)
        # they are the closest / strongest: nothing outside beats the last slot
        assert np.all(d[:, -1] <= np.sort(sc.horizontal_m, axis=1)[:, half - 1])
        assert np.all(p[:, -1] >= -np.sort(-sc.omni_power_w, axis=1)[:, half - 1])


def test_candidate_sinr_matches_full_directional_sinr(random_scenarios: list[Scenario]) -> None:
    for sc in random_scenarios:
        full = np.take_along_axis(sc.directional_sinr(), sc.candidate_ids, axis=1)
        np.testing.assert_allclose(sc.candidate_sinr, full, rtol=1e-12)


def test_interferer_lists_are_the_closest_illuminated(random_scenarios: list[Scenario]) -> None:
    for sc in random_scenarios:
        ids, mask = sc.interferer_ids
        xi = sc.config.n_interferers
        for t in (0, sc.n_steps // 2, sc.n_steps - 1):
            for k, s in enumerate(sc.candidates(t)):
                inside = np.flatnonzero(sc.illuminated(t, int(s)))
                order = inside[np.argsort(sc.horizontal_m[t, inside], kind="stable")][:xi]
                assert mask[t, k].sum() == len(order)
                np.testing.assert_array_equal(ids[t, k, : len(order)], order)
                assert np.all(ids[t, k, len(order) :] == 0)


def test_interferer_entries_are_the_lists_non_empty_entries(random_scenarios: list[Scenario]) -> None:
    for sc in random_scenarios:
        ids, mask = sc.interferer_ids
        slot, link = sc.interferer_entries
        per_step = sc.config.n_candidates * sc.config.n_interferers
        np.testing.assert_array_equal(slot, np.flatnonzero(mask))
        np.testing.assert_array_equal(link, (slot // per_step) * sc.n_bs + ids.reshape(-1)[slot])
        assert slot.size > sc.n_steps  # some candidate has interferers at most steps


def test_no_buildings_makes_every_link_los(random_scenarios: list[Scenario]) -> None:
    sc = random_scenarios[0]
    flat = Scenario.from_arrays(sc.config, sc.bs_xy, np.zeros_like(sc.grid.heights_m), sc.trajectory)
    assert flat.los.all()
    assert not sc.los.all()


def test_interference_is_monotone_in_beamwidth(random_scenarios: list[Scenario]) -> None:
    sc = random_scenarios[0]
    previous = None
    for width in (30.0, 45.0, 60.0, 75.0, 90.0):
        cfg = sc.config.replace(beamwidth_deg=width)
        other = Scenario.from_arrays(cfg, sc.bs_xy, sc.grid.heights_m, sc.trajectory)
        n_illuminated = np.stack([other.illuminated(t, s) for t in (0, 50, 99) for s in range(sc.n_bs)])
        interference = np.einsum(
            "tkn,tn->tk", n_illuminated.reshape(3, sc.n_bs, sc.n_bs), other.omni_power_w[[0, 50, 99]]
        )
        if previous is not None:
            assert np.all(n_illuminated >= previous[0])  # sets only grow
            assert np.all(interference >= previous[1])
        previous = (n_illuminated, interference)


def test_generated_scenario_has_enough_bs_and_follows_the_straight_path() -> None:
    cfg = ReqibaConfig(bs_density_per_km2=2.5, area_m=2000.0, episode_steps=10)  # mean 10 BSs: often redrawn
    counts = [Scenario.generate(cfg, np.random.default_rng(seed)).n_bs for seed in range(40)]
    assert min(counts) >= cfg.n_candidates
    sc = Scenario.generate(cfg, np.random.default_rng(0))
    t = np.arange(10) - 4.5
    direction = sc.trajectory[-1] - sc.trajectory[0]
    theta = math.atan2(direction[1], direction[0])
    np.testing.assert_allclose(sc.trajectory, np.outer(t * 10.0, [math.cos(theta), math.sin(theta)]), atol=1e-9)
    fixed = Scenario.generate(cfg.replace(fixed_heading=True), np.random.default_rng(0))
    np.testing.assert_allclose(fixed.trajectory[:, 1], 0.0)


def test_turning_trajectory_turns_by_30_degrees() -> None:
    cfg = ReqibaConfig(turn_probability=1.0)
    sc = Scenario.generate(cfg, np.random.default_rng(5))
    moves = np.diff(sc.trajectory, axis=0)
    np.testing.assert_allclose(np.hypot(moves[:, 0], moves[:, 1]), 10.0)
    turn = np.degrees(np.abs(np.angle(np.exp(1j * np.diff(np.arctan2(moves[:, 1], moves[:, 0]))))))
    np.testing.assert_allclose(turn, 30.0, atol=1e-9)
    np.testing.assert_allclose(
        sc.trajectory[0], -49.5 * 10.0 * np.array([math.cos(sc.headings[0]), math.sin(sc.headings[0])])
    )


def test_from_arrays_rejects_bad_shapes() -> None:
    heights = np.array([[60.0]])
    traj = np.array([[0.0, 0.0]])
    with pytest.raises(ValueError, match=r"bs_xy must be a finite \(N, 2\) array"):
        Scenario.from_arrays(HAND, np.zeros((3, 3)), heights, traj)
    with pytest.raises(ValueError, match="at least n_candidates/2 = 1"):
        Scenario.from_arrays(HAND, np.zeros((0, 2)), heights, traj)
    with pytest.raises(ValueError, match=r"trajectory must be a finite \(1, 2\) array"):
        Scenario.from_arrays(HAND, BS, heights, np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"building_heights has shape \(2, 2\), expected \(1, 1\)"):
        Scenario.from_arrays(HAND, BS, np.zeros((2, 2)), traj)
    with pytest.raises(ValueError, match="outside the area"):
        Scenario.from_arrays(HAND, BS + 1000.0, heights, traj)
    with pytest.raises(ValueError, match="step t=1 is out of range"):
        Scenario.from_arrays(HAND, BS, heights, traj).candidates(1)
