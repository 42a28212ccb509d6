"""The fleet's PettingZoo env: the API and seed tests, N = 1 and sharing="none" against Reqiba-v0 bit for bit,
loads and shared rates on a world worked out by hand, and the fields' errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.envs import ReqibaEnv, Scenario
from reqiba_sb3.fleet import LOAD_KEY, FleetConfig, FleetWorld, env, parallel_env
from reqiba_sb3.fleet.sharing import fleet_rewards

SHORT = {"episode_steps": 12}
#: PettingZoo's API test resets with options={"options": 1}, which the env ignores with a warning.
IGNORED_OPTION = pytest.mark.filterwarnings("ignore:.*reset options")


@IGNORED_OPTION
def test_parallel_api_and_seed_tests_pass() -> None:
    parallel_api_test(parallel_env(3, **SHORT), num_cycles=30)
    parallel_seed_test(lambda: parallel_env(3, **SHORT), num_cycles=30)


@IGNORED_OPTION
def test_aec_env_passes_the_api_test() -> None:
    api_test(env(2, **SHORT), num_cycles=30)


def _same_obs(fleet_obs: dict, single_obs: dict) -> bool:
    assert set(fleet_obs) == set(single_obs) | {LOAD_KEY}
    return all(np.array_equal(fleet_obs[k], single_obs[k]) for k in single_obs)


@pytest.mark.parametrize(
    "fields",
    [
        {},
        {"candidate_rule": "predicted_sinr", "turn_probability": 0.3, "episode_steps": 30},
        {"lookahead_steps": 3, "fading": "nakagami", "episode_steps": 30},
    ],
)
def test_one_uav_is_reqiba_v0_bit_for_bit(fields: dict) -> None:
    fleet, single = parallel_env(1, **fields), ReqibaEnv(**fields)
    rng = np.random.default_rng(3)
    for seed in (0, 11):
        obs, info = fleet.reset(seed=seed)
        ref, ref_info = single.reset(seed=seed)
        assert _same_obs(obs["uav_0"], ref)
        assert np.array_equal(info["uav_0"]["candidate_sinr"], ref_info["candidate_sinr"])
        while fleet.agents:
            a = int(rng.integers(single.config.n_candidates))
            obs, rew, term, _, info = fleet.step({"uav_0": a})
            ref, ref_rew, ref_term, _, ref_info = single.step(a)
            assert _same_obs(obs["uav_0"], ref) and rew["uav_0"] == ref_rew and term["uav_0"] == ref_term
            assert not obs["uav_0"][LOAD_KEY].any()
        assert info["uav_0"]["reqiba_episode"] == ref_info["reqiba_episode"]


@pytest.mark.parametrize("turns", ["formation", "per_uav"])
def test_no_sharing_gives_every_uav_reqiba_v0_on_its_own_flight(turns: str) -> None:
    fields = {"initial_association": "closest", "turn_probability": 0.2, "episode_steps": 40}
    fleet = parallel_env(3, sharing="none", turns=turns, formation_spread_m=200.0, **fields)
    fleet.reset(seed=7)
    world = fleet.world
    rng = np.random.default_rng(0)
    actions = rng.integers(10, size=(world.n_steps, 3))
    fleet_rewards_seen, fleet_obs = [], []
    while fleet.agents:
        obs, rew, *_ = fleet.step({f"uav_{i}": int(actions[fleet.t, i]) for i in range(3)})
        fleet_rewards_seen.append([rew[f"uav_{i}"] for i in range(3)])
        fleet_obs.append(obs)
    leader = world.scenarios[0]
    for i in range(3):
        own = world.scenarios[i]
        # The UAV's world built on its own (not in the fleet's batch): the same BSs, buildings and flight.
        alone = Scenario(own.config, leader.bs_xy, leader.grid, own.trajectory, own.headings)
        single = ReqibaEnv(**fields)
        single.reset(seed=0, options={"scenario": alone})
        assert single.initial_bs == world.initial_bs[i]
        for t in range(world.n_steps):
            ref, ref_rew, *_ = single.step(int(actions[t, i]))
            assert ref_rew == fleet_rewards_seen[t][i]
            assert _same_obs(fleet_obs[t][f"uav_{i}"], ref)
    offsets = [world.scenarios[i].trajectory - leader.trajectory for i in (1, 2)]
    radii = [float(np.hypot(*o[0])) for o in offsets]
    assert max(radii) <= 200.0 and min(radii) > 0.0
    rigid = [np.allclose(o, o[0]) for o in offsets]
    assert all(rigid) if turns == "formation" else not all(rigid)


# A world worked out by hand: no buildings (every link LoS), 4 BSs at bearings 0, 90, 180 and 270 deg seen from
# the three UAVs, so no BS is in another's 45-deg sector: every SINR is eta * p / sigma^2.
HAND = ReqibaConfig(
    area_m=1000.0,
    building_density_per_km2=1.0,
    building_coverage=0.04,
    episode_steps=3,
    n_candidates=4,
    n_interferers=4,
    uav_speed_mps=1.0,
    handover_penalty=0.5,
)
BS = np.array([[200.0, 0.0], [0.0, 300.0], [-400.0, 0.0], [0.0, -450.0]])
STARTS = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]])
TRAJ = STARTS[:, None, :] + np.arange(3)[None, :, None] * np.array([1.0, 0.0])


def hand_rate(uav_xy: np.ndarray, bs_xy: np.ndarray) -> float:
    r = float(np.hypot(*(bs_xy - uav_xy)))
    dg = 70.0
    s = math.sin(math.atan(dg / r))
    mu = math.sin(4 * math.pi * s) ** 2 / (8 * math.sin(math.pi / 2 * s) ** 2)
    p = 40.0 * mu * 10 ** (-3.84) * (r * r + dg * dg) ** (-2.1 / 2)
    eta = 16 * math.pi / (math.pi / 4) ** 2
    return math.log2(1 + eta * p / 8e-13)


def test_loads_and_shared_rates_by_hand() -> None:
    fleet_cfg = FleetConfig(n_uavs=3)
    world = FleetWorld.from_arrays(HAND, fleet_cfg, BS, np.zeros((1, 1)), TRAJ, [0, 0, 1])
    e = parallel_env(3, **HAND.to_dict())
    obs, _ = e.reset(options={"world": world})
    # t = 0: the others' initial associations: uav_0 sees uav_1 on BS 0 and uav_2 on BS 1.
    ids0 = [e.candidates()[i].ids for i in range(3)]
    np.testing.assert_array_equal(obs["uav_0"][LOAD_KEY], (ids0[0] == 0) + (ids0[0] == 1))
    np.testing.assert_array_equal(obs["uav_2"][LOAD_KEY], 2 * (ids0[2] == 0))
    plan = [[0, 0, 0], [0, 1, 0], [1, 1, 0]]  # the BS of each UAV at each step (the two closest BSs)
    expected = np.zeros((3, 3))
    previous = [0, 0, 1]
    for t, row in enumerate(plan):
        slots = {f"uav_{i}": int(np.flatnonzero(e.candidates()[i].ids == b)[0]) for i, b in enumerate(row)}
        obs, rew, _, _, info = e.step(slots)
        for i, b in enumerate(row):
            n_b = row.count(b)
            expected[i, t] = hand_rate(TRAJ[i, t], BS[b]) / n_b * (0.5 if b != previous[i] else 1.0)
            assert rew[f"uav_{i}"] == pytest.approx(expected[i, t], rel=1e-12)
            assert info[f"uav_{i}"]["share"] == n_b
            assert info[f"uav_{i}"]["rate"] == pytest.approx(hand_rate(TRAJ[i, t], BS[b]), rel=1e-12)
        assert info["uav_0"]["fleet_sum"] == pytest.approx(expected[:, t].sum(), rel=1e-12)
        if t < 2:  # the loads the next decision sees: the others' BSs of this step
            for i in range(3):
                ids = e.candidates()[i].ids
                want = sum((ids == b) for j, b in enumerate(row) if j != i)
                np.testing.assert_array_equal(obs[f"uav_{i}"][LOAD_KEY], want)
        previous = row
    assert info["uav_0"]["fleet_episode"]["fleet_throughput"] == pytest.approx(expected.sum(), rel=1e-12)
    # the episode's rewards from the BS sequences alone (what the schemes are scored with)
    bs = np.array(plan).T
    rewards = fleet_rewards(world.rates_of(bs), bs, world.initial_bs, 0.5, "equal")
    np.testing.assert_allclose(rewards, expected, rtol=1e-12)


def test_bad_fields_raise_naming_field_value_and_allowed() -> None:
    with pytest.raises(ValueError, match=r"n_uavs=0 is invalid: allowed an integer in 1\.\.16"):
        parallel_env(0)
    with pytest.raises(ValueError, match=r"sharing='half' is invalid: allowed \['equal', 'none'\]"):
        parallel_env(2, sharing="half")
    with pytest.raises(ValueError, match=r"turns='x' is invalid"):
        parallel_env(2, turns="x")
    with pytest.raises(ValueError, match=r"formation_spread_m=-1\.0 is out of range"):
        parallel_env(2, formation_spread_m=-1.0)
    with pytest.raises(ValueError, match=r"formation_spread_m=4000\.0 is out of range for area_m=5000"):
        parallel_env(2, formation_spread_m=4000.0)
    with pytest.raises(ValueError, match="handover_penalty"):
        parallel_env(2, handover_penalty=2.0)
    with pytest.raises(ValueError, match="unknown"):
        parallel_env(2, no_such_field=1)
    e = parallel_env(2, **SHORT)
    e.reset(seed=0)
    with pytest.raises(ValueError, match=r"action of uav_1=10 is out of range: allowed 0\.\.9"):
        e.step({"uav_0": 0, "uav_1": 10})
    with pytest.raises(ValueError, match=r"missing \['uav_1'\]"):
        e.step({"uav_0": 0})
