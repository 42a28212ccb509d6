"""Look-ahead along the current velocity (docs/lookahead.md): extrapolation by hand, no future leak,
the candidate_lookahead_rate observation, the look-ahead candidate rule, NumPy = torch IPNN, memory."""

from __future__ import annotations

import itertools
import math
import tracemalloc

import numpy as np
import pytest
import torch

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.config.bounds import episode_memory_bytes
from reqiba_sb3.envs import BuildingGrid, ReqibaEnv, Scenario, channel
from reqiba_sb3.envs.lookahead import (
    BLOCK_POINTS,
    decision_velocities,
    extrapolated_points,
    line_starts,
    lookahead_points,
    plan_values,
    point_rates,
)
from reqiba_sb3.envs.observations import LOOKAHEAD_KEY
from reqiba_sb3.policies import IPNN
from reqiba_sb3.policies.lookahead_features import slot_plan_values

SMALL = {"episode_steps": 20, "area_m": 3000.0}
LOOKAHEAD = ReqibaConfig(**SMALL, lookahead_steps=6, candidate_rule="lookahead")


def hand_trajectory() -> np.ndarray:
    """10 steps: 5 moves of 10 m along +x from (-50, 0), then 4 moves of 10 m along +y (a 90 degree turn at t = 6)."""
    pts = [(-50.0 + 10.0 * t, 0.0) for t in range(6)]
    pts += [(0.0, 10.0 * t) for t in range(1, 5)]
    return np.array(pts)


@pytest.fixture(scope="module")
def hand_scenario() -> Scenario:
    cfg = ReqibaConfig(episode_steps=10, area_m=3000.0, lookahead_steps=4, candidate_rule="lookahead")
    rng = np.random.default_rng(0)
    n = BuildingGrid.dimensions(cfg)[2]
    bs = rng.uniform(-1400, 1400, size=(30, 2))
    return Scenario.from_arrays(cfg, bs, rng.rayleigh(20.0, size=(n, n)), hand_trajectory(), initial_heading_rad=0.0)


# ---------------------------------------------------------------------- extrapolation by hand
def test_extrapolation_by_hand_at_the_start_and_after_a_turn(hand_scenario: Scenario) -> None:
    sc = hand_scenario
    v = decision_velocities(sc)
    assert v[0] == pytest.approx([10.0, 0.0])  # t = 0: initial heading (+x) and uav_speed_mps
    assert v[5] == pytest.approx([10.0, 0.0])  # still flying along +x at (0, 0)
    assert v[6] == pytest.approx([0.0, 10.0])  # the first decision after the turn
    assert line_starts(sc).tolist() == [0, 6]
    ref = extrapolated_points(sc, 4)
    # t = 0: (-50, 0) + k * 10 m along +x
    assert ref[0] == pytest.approx(np.array([[-50.0, 0.0], [-40.0, 0.0], [-30.0, 0.0], [-20.0, 0.0]]))
    # t = 5: the UAV will turn, but it extrapolates straight on along +x (it cannot know)
    assert ref[5] == pytest.approx(np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]]))
    # t = 6: after the turn, along +y from (0, 10)
    assert ref[6] == pytest.approx(np.array([[0.0, 10.0], [0.0, 20.0], [0.0, 30.0], [0.0, 40.0]]))
    # the shared points are the same positions; -1 at k = 0 (the current position) and past the end
    pts = lookahead_points(sc, 4)
    for t, k in itertools.product(range(10), range(1, 4)):
        if t + k <= 9:
            assert pts.points[pts.index[t, k]] == pytest.approx(ref[t, k], abs=1e-9)
        else:
            assert pts.index[t, k] == -1
    assert np.all(pts.index[:, 0] == -1)
    # 6 straight decisions need points m = 1..8 (the last ones off the real path), the 4 after the turn 1..3:
    # one block of 8 each
    assert BLOCK_POINTS == 8
    assert pts.index[:6].max() == 7 and pts.index[6:].max() == 8 + 2
    assert pts.points.shape == (2 * BLOCK_POINTS, 2)


def test_rates_at_the_start_past_the_end_and_at_the_points(hand_scenario: Scenario) -> None:
    sc = hand_scenario
    rates = sc.lookahead_rates()
    assert rates.shape == (10, 4, sc.n_bs)
    np.testing.assert_array_equal(rates[:, 0], channel.rate(sc.predicted_sinr))  # k = 0: the measured signal
    assert np.all(rates[7, 3] == 0) and np.all(rates[9, 1:] == 0)  # t + k > T - 1: rate 0
    # t = 5, k = 2: the point (20, 0) the UAV never reaches (it turned), computed alone (the float32 IPNN
    # rounds differently in another batch: 1e-5); there the signal too is the IPNN's prediction
    world = Scenario(sc.config, sc.bs_xy, sc.grid, np.array([[20.0, 0.0]]))
    est = channel.directional_sinr(world.predicted_power_w, world.predicted_interference_w, sc.config)
    np.testing.assert_allclose(rates[5, 2], channel.rate(est)[0], rtol=1e-5, atol=1e-9)
    np.testing.assert_array_equal(point_rates(sc, np.array([[20.0, 0.0]])), channel.rate(est))


def test_shared_points_equal_the_direct_extrapolation_with_random_turns() -> None:
    cfg = ReqibaConfig(**SMALL, turn_probability=0.5, lookahead_steps=5)
    sc = Scenario.generate(cfg, np.random.default_rng(3))
    starts = line_starts(sc)
    assert 3 < starts.size < cfg.episode_steps  # turns, and straight stretches between them
    ref = extrapolated_points(sc, 5)
    pts = lookahead_points(sc, 5)
    used = pts.index >= 0
    np.testing.assert_allclose(pts.points[pts.index[used]], ref[used], atol=1e-9)
    assert np.unique(pts.index[used]).size < used.sum()  # points are shared


# ---------------------------------------------------------------------- no future leak
def split_worlds(cfg: ReqibaConfig, t_split: int) -> tuple[Scenario, Scenario]:
    """Two worlds with the same BSs, buildings and trajectory up to t_split; B turns 30 degrees at t_split + 1."""
    base = Scenario.generate(cfg.replace(turn_probability=0.0, fixed_heading=True), np.random.default_rng(7))
    a = base.trajectory
    step = a[1] - a[0]
    turn = np.array([[math.cos(0.5), -math.sin(0.5)], [math.sin(0.5), math.cos(0.5)]]) @ step
    b = a.copy()
    b[t_split + 1 :] = a[t_split] + np.arange(1, cfg.episode_steps - t_split)[:, None] * turn
    worlds = [Scenario.from_arrays(cfg, base.bs_xy, base.grid.heights_m, traj) for traj in (a, b)]
    return worlds[0], worlds[1]


def observations_of(cfg: ReqibaConfig, scenario: Scenario, steps: int) -> list[tuple[dict, np.ndarray]]:
    env = ReqibaEnv(cfg)
    obs, info = env.reset(seed=5, options={"scenario": scenario})
    out = [(obs, info["candidate_bs"])]
    for t in range(steps):
        obs, _, _, _, info = env.step(t % cfg.n_candidates)
        out.append((obs, info["candidate_bs"]))
    return out


@pytest.mark.parametrize("rule", ["lookahead", "predicted_sinr", "paper"])
def test_no_observation_depends_on_the_path_after_the_decision(rule: str) -> None:
    cfg = ReqibaConfig(**SMALL, lookahead_steps=6, candidate_rule=rule, initial_association="random")
    t_split = 8
    world_a, world_b = split_worlds(cfg, t_split)
    np.testing.assert_array_equal(world_a.trajectory[: t_split + 1], world_b.trajectory[: t_split + 1])
    assert np.all(world_a.trajectory[t_split + 1 :] != world_b.trajectory[t_split + 1 :])
    # the test has teeth: the rates at the positions actually flown after t_split differ
    ahead = slice(t_split + 1, t_split + 6)
    assert np.any(point_rates(world_a, world_a.trajectory[ahead]) != point_rates(world_b, world_b.trajectory[ahead]))
    run_a = observations_of(cfg, world_a, cfg.episode_steps - 1)
    run_b = observations_of(cfg, world_b, cfg.episode_steps - 1)
    for t in range(t_split + 1):  # decisions 0..t_split: identical, bit for bit
        (obs_a, ids_a), (obs_b, ids_b) = run_a[t], run_b[t]
        np.testing.assert_array_equal(ids_a, ids_b)
        assert obs_a.keys() == obs_b.keys()
        for key in obs_a:
            np.testing.assert_array_equal(obs_a[key], obs_b[key], err_msg=f"{key} at decision {t}")
    later = run_a[t_split + 1][0][LOOKAHEAD_KEY], run_b[t_split + 1][0][LOOKAHEAD_KEY]
    assert not np.array_equal(*later)  # after the split the worlds (and the UAV's knowledge) differ


def test_a_hand_built_world_without_an_initial_heading_extrapolates_no_motion_at_t0(hand_scenario: Scenario) -> None:
    sc = hand_scenario
    unknown = Scenario.from_arrays(sc.config, sc.bs_xy, sc.grid.heights_m, sc.trajectory)
    assert math.isnan(unknown.headings[0])  # not the direction of the first (future) move p_1 - p_0
    np.testing.assert_array_equal(unknown.headings[1:], sc.headings[1:])
    v = decision_velocities(unknown)
    assert v[0].tolist() == [0.0, 0.0] and v[1:] == pytest.approx(decision_velocities(sc)[1:])
    assert np.all(extrapolated_points(unknown, 4)[0] == sc.trajectory[0])  # every point of t = 0 is p_0
    with pytest.raises(ValueError, match="initial_heading_rad=nan is invalid"):
        Scenario.from_arrays(sc.config, sc.bs_xy, sc.grid.heights_m, sc.trajectory, initial_heading_rad=math.nan)


def split_at_start(cfg: ReqibaConfig, **heading: float) -> tuple[Scenario, Scenario]:
    """Two hand-built worlds with the same BSs, buildings and start p_0; from p_1 on, A flies along +x
    and B along +y (they share nothing of the path but its start)."""
    base = Scenario.generate(cfg.replace(turn_probability=0.0, fixed_heading=True), np.random.default_rng(7))
    p0 = base.trajectory[0]
    steps = np.arange(cfg.episode_steps)[:, None] * cfg.uav_speed_mps * cfg.step_s
    a, b = p0 + steps * np.array([1.0, 0.0]), p0 + steps * np.array([0.0, 1.0])
    worlds = [Scenario.from_arrays(cfg, base.bs_xy, base.grid.heights_m, t, **heading) for t in (a, b)]
    return worlds[0], worlds[1]


@pytest.mark.parametrize("rule", ["lookahead", "predicted_sinr", "paper"])
def test_worlds_split_at_t0_give_identical_first_observations(rule: str) -> None:
    cfg = ReqibaConfig(**SMALL, lookahead_steps=6, candidate_rule=rule, initial_association="random")
    for heading in ({}, {"initial_heading_rad": 1.0}):  # unknown, or the same explicit initial heading
        world_a, world_b = split_at_start(cfg, **heading)
        assert np.array_equal(world_a.trajectory[0], world_b.trajectory[0])
        assert np.all(world_a.trajectory[1:] != world_b.trajectory[1:])
        (obs_a, ids_a), (obs_b, ids_b) = (observations_of(cfg, w, 0)[0] for w in (world_a, world_b))
        np.testing.assert_array_equal(ids_a, ids_b)
        assert obs_a.keys() == obs_b.keys()
        for key in obs_a:
            np.testing.assert_array_equal(obs_a[key], obs_b[key], err_msg=f"{key} at t = 0, {heading or 'unknown'}")
    if rule == "lookahead":  # the test has teeth: a t = 0 heading taken from each world's first move leaks
        a, b = (
            Scenario.from_arrays(cfg, w.bs_xy, w.grid.heights_m, w.trajectory, initial_heading_rad=h)
            for w, h in zip(split_at_start(cfg), (0.0, math.pi / 2), strict=True)
        )
        leaked = [observations_of(cfg, w, 0)[0][0][LOOKAHEAD_KEY] for w in (a, b)]
        assert not np.array_equal(*leaked)


# ---------------------------------------------------------------------- the observation
def test_the_observation_holds_each_slots_rates_and_nothing_else_moves() -> None:
    plain_cfg = ReqibaConfig(**SMALL, candidate_rule="predicted_sinr")
    cfg = plain_cfg.replace(lookahead_steps=6)
    plain, env = ReqibaEnv(plain_cfg), ReqibaEnv(cfg)
    assert LOOKAHEAD_KEY not in plain.observation_space.spaces
    assert env.observation_space[LOOKAHEAD_KEY].shape == (cfg.n_candidates, 6)
    obs_p, _ = plain.reset(seed=11)
    obs, info = env.reset(seed=11)
    for t in range(cfg.episode_steps):
        assert list(obs) == [*obs_p, LOOKAHEAD_KEY]
        for key in obs_p:  # the look-ahead adds a key and changes no other
            np.testing.assert_array_equal(obs_p[key], obs[key])
        rates = env.scenario.lookahead_rates()[min(t, cfg.episode_steps - 1)]
        np.testing.assert_array_equal(obs[LOOKAHEAD_KEY], rates[:, info["candidate_bs"]].T.astype(np.float32))
        assert env.observation_space.contains(obs)
        action = (3 * t + 1) % cfg.n_candidates
        obs_p, r_p, *_ = plain.step(action)
        obs, r, *_, info = env.step(action)
        assert r == r_p


def test_with_fading_the_lookahead_observation_stays_fade_free_and_the_rewards_fade() -> None:
    # Fading (the paper's Appendix) multiplies the links' powers after the world is drawn: the same
    # worlds, the same look-ahead candidates and rates (predictions see no fading), other rewards.
    faded = ReqibaEnv(LOOKAHEAD.replace(fading="nakagami", turn_probability=0.3))
    plain = ReqibaEnv(LOOKAHEAD.replace(turn_probability=0.3))
    obs_f, _ = faded.reset(seed=5)
    obs_p, _ = plain.reset(seed=5)
    rewards_f, rewards_p = [], []
    for t in range(LOOKAHEAD.episode_steps):
        for key in obs_p:
            np.testing.assert_array_equal(obs_f[key], obs_p[key])
        obs_f, r_f, *_ = faded.step(t % 3)
        obs_p, r_p, *_ = plain.step(t % 3)
        rewards_f.append(r_f)
        rewards_p.append(r_p)
    np.testing.assert_array_equal(faded.scenario.lookahead_rates(), plain.scenario.lookahead_rates())
    assert faded.scenario.at_points(faded.scenario.trajectory[:3]).fading is None
    assert not np.allclose(rewards_f, rewards_p)


def test_lookahead_candidates_are_the_best_plans_and_keep_the_serving_slot() -> None:
    env = ReqibaEnv(LOOKAHEAD)
    obs, info = env.reset(seed=2)
    sc = env.scenario
    switch = plan_values(sc.lookahead_rates(), LOOKAHEAD.handover_penalty).switch
    expected = np.argsort(-switch, axis=1, kind="stable")[:, : LOOKAHEAD.n_candidates]
    np.testing.assert_array_equal(sc.candidate_ids, expected)
    assert np.all(np.diff(np.take_along_axis(switch, expected, axis=1), axis=1) <= 0)  # best first
    served_outside = 0
    for t in range(LOOKAHEAD.episode_steps - 1):
        obs, _, _, _, info = env.step(int(np.argmin(obs[LOOKAHEAD_KEY][:, 0])))  # a poor slot, to leave the set
        serving = env.serving_bs
        assert serving in info["candidate_bs"] and obs["serving"].sum() == 1
        if serving not in sc.candidate_ids[t + 1]:
            served_outside += 1
            assert info["candidate_bs"][-1] == serving
            expected = sc.lookahead_rates()[t + 1, :, serving].astype(np.float32)
            np.testing.assert_array_equal(obs[LOOKAHEAD_KEY][-1], expected)
    assert served_outside > 0


def test_config_checks_of_the_lookahead() -> None:
    with pytest.raises(ValueError, match=r"candidate_rule='lookahead' with lookahead_steps=0 is invalid"):
        ReqibaConfig(candidate_rule="lookahead")
    with pytest.raises(ValueError, match=r"lookahead_steps=101 is out of range: allowed 0..episode_steps=100"):
        ReqibaConfig(lookahead_steps=101)
    with pytest.raises(ValueError, match=r"lookahead_steps=-1 is out of range"):
        ReqibaConfig(lookahead_steps=-1)
    with pytest.raises(ValueError, match=r"lookahead_steps=2.5 is invalid: expected an integer"):
        ReqibaConfig(lookahead_steps=2.5)


def test_the_env_is_deterministic_under_its_seed() -> None:
    cfg = LOOKAHEAD.replace(turn_probability=0.3)
    a, b = ReqibaEnv(cfg), ReqibaEnv(cfg)
    obs_a, _ = a.reset(seed=9)
    obs_b, _ = b.reset(seed=9)
    for t in range(cfg.episode_steps):
        for key in obs_a:
            np.testing.assert_array_equal(obs_a[key], obs_b[key])
        obs_a, *_ = a.step(t % 4)
        obs_b, *_ = b.step(t % 4)


# ---------------------------------------------------------------------- plan values, NumPy = torch
def brute_force_first_values(rates: np.ndarray, tau: float, serving: int) -> np.ndarray:
    """Best value of every K-step sequence from ``serving``, per first BS (N,)."""
    steps, n = rates.shape
    best = np.full(n, -np.inf)
    for seq in itertools.product(range(n), repeat=steps):
        prev, value = serving, 0.0
        for k, j in enumerate(seq):
            value += rates[k, j] * (1.0 if j == prev else tau)
            prev = j
        best[seq[0]] = max(best[seq[0]], value)
    return best


@pytest.mark.parametrize("tau", [0.0, 0.25, 0.5, 1.0])
def test_plan_values_equal_brute_force(tau: float) -> None:
    rng = np.random.default_rng(int(tau * 100))
    for steps, n in [(1, 3), (2, 2), (3, 4), (4, 3), (5, 2)]:
        rates = rng.uniform(0, 5, size=(steps, n))
        rates[-1, 0] = rates[-1, 1] if n > 1 else rates[-1, 0]  # a tie
        values = plan_values(rates[None], tau)
        for serving in range(n):
            expected = brute_force_first_values(rates, tau, serving)
            np.testing.assert_allclose(values.for_serving(np.array([serving]))[0], expected, rtol=1e-12)


def test_torch_slot_plan_values_equal_numpy() -> None:
    rng = np.random.default_rng(1)
    rates = rng.uniform(0, 20, size=(64, 10, 8))
    rates[:, :, 5:] *= rng.random((64, 10, 1)) < 0.5  # some horizons end early (rate 0)
    serving = np.zeros((64, 10))
    slot = rng.integers(10, size=64)
    serving[np.arange(64), slot] = 1.0
    got = slot_plan_values(torch.as_tensor(rates), torch.as_tensor(serving), 0.5).numpy()
    expected = plan_values(rates.transpose(0, 2, 1), 0.5).for_serving(slot)
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_numpy_rates_equal_the_torch_ipnn_on_the_lookahead_points() -> None:
    """The env's look-ahead rates (NumPy IPNN) against the torch IPNN on each point's geometry: the slot's
    BS signal and the xi closest BSs of its sector (Scenario.interferer_row of the point)."""
    env = ReqibaEnv(LOOKAHEAD.replace(turn_probability=0.4))
    env.reset(seed=4)
    sc, cfg = env.scenario, env.config
    ipnn = IPNN.pretrained()
    pts = lookahead_points(sc, cfg.lookahead_steps)
    eta = channel.uav_antenna_gain(cfg.beamwidth_rad)
    checked = 0
    for t in (0, 5, 12):
        ids = sc.candidate_ids[t]
        for k in range(1, cfg.lookahead_steps):
            world = Scenario(cfg, sc.bs_xy, sc.grid, pts.points[pts.index[t, k]][None])
            r, los = world.horizontal_m[0], world.los[0].astype(np.float32)
            for j in ids[:4]:
                row, mask = world.interferer_row(0, int(j))
                with torch.no_grad():
                    i_w = ipnn.interference_w(
                        torch.tensor(r[row], dtype=torch.float32),
                        torch.tensor(los[row]),
                        torch.tensor(mask, dtype=torch.float32),
                        torch.tensor(cfg.uav_height_m),
                    ).item()
                    p_dbm = ipnn(torch.tensor(r[j]), torch.tensor(los[j]), torch.tensor(cfg.uav_height_m)).item()
                p_w = 10 ** ((p_dbm - 30) / 10)
                rate = math.log2(1 + eta * p_w / (eta * i_w + cfg.noise_w))
                assert sc.lookahead_rates()[t, k, j] == pytest.approx(rate, rel=2e-4, abs=1e-6)
                checked += 1
    assert checked == 3 * (cfg.lookahead_steps - 1) * 4


# ---------------------------------------------------------------------- memory
def test_the_memory_estimate_bounds_the_lookahead_episode() -> None:
    cfg = ReqibaConfig(episode_steps=30, turn_probability=0.5, lookahead_steps=10, candidate_rule="lookahead")
    tracemalloc.start()
    try:
        env = ReqibaEnv(cfg)
        env.reset(seed=0)
        for _ in range(cfg.episode_steps):
            env.step(0)
        env.scenario.directional_sinr()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    estimate = episode_memory_bytes(cfg)
    assert peak < estimate < 40 * peak, (peak, estimate)
    assert estimate > episode_memory_bytes(cfg.replace(lookahead_steps=0, candidate_rule="predicted_sinr"))
