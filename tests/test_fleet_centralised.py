"""The centralised controller's env: its observations against the parallel env's, the latency, the rewards."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.fleet import LOAD_KEY, FleetConfig, FleetParallelEnv, FleetWorld
from reqiba_sb3.fleet.schemes import score
from reqiba_sb3.fleet.sequential import CHOSEN_KEY, CentralisedFleetEnv

CFG = ReqibaConfig(episode_steps=15)
FLEET = FleetConfig(n_uavs=3, formation_spread_m=50.0)
CHANNEL_KEYS = ("signal_power_dbm", "candidate_distance_m", "candidate_los", "interferer_distance_m", "interferer_los")


def _world(seed: int = 4) -> FleetWorld:
    return FleetWorld.generate(CFG, FLEET, np.random.default_rng(seed))


def test_without_delay_each_decision_sees_the_parallel_observation_and_the_choices_made() -> None:
    world = _world()
    central, parallel = CentralisedFleetEnv(CFG, FLEET), FleetParallelEnv(CFG, FLEET)
    obs, _ = central.reset(options={"world": world})
    par, _ = parallel.reset(options={"world": world})
    rng = np.random.default_rng(1)
    total = 0.0
    played = []
    for _t in range(CFG.episode_steps):
        slots = rng.integers(10, size=3)
        chosen: list[int] = []
        for k in range(3):
            ref = par[f"uav_{k}"]
            assert all(np.array_equal(obs[key], ref[key]) for key in ref)
            ids = parallel.candidates()[k].ids
            np.testing.assert_array_equal(obs[CHOSEN_KEY], [sum(b == c for c in chosen) for b in ids])
            chosen.append(int(ids[slots[k]]))
            obs, reward, done, _, info = central.step(int(slots[k]))
            total += reward
        played.append(chosen)
        par, *_ = parallel.step({f"uav_{k}": int(slots[k]) for k in range(3)})
    assert done
    np.testing.assert_array_equal(central.played_bs, np.array(played).T)
    fleet_total = score(world, central.played_bs).fleet_throughput
    assert total == pytest.approx(fleet_total, rel=1e-9)  # the marginal rewards of a step sum to its reward
    assert info["fleet_episode"]["fleet_throughput"] == pytest.approx(fleet_total, rel=1e-9)


def test_marginal_reward_of_joining_a_busy_bs_pays_for_the_lost_share() -> None:
    world = _world()
    env = CentralisedFleetEnv(CFG, FLEET)
    env.reset(options={"world": world})
    first_slot = 0
    _, r0, *_ = env.step(first_slot)
    bs = env.world.scenarios[0].candidate_ids[0, first_slot]
    ids = env._current.ids  # the candidates uav_1 is deciding among
    same = np.flatnonzero(ids == bs)
    assert same.size > 0  # in formation (50 m) uav_0's closest BS is among uav_1's candidates
    rate1 = float(np.log2(1 + world.scenarios[1].directional_sinr_at(np.asarray(0), np.asarray(bs))))
    tau = CFG.handover_penalty
    p1 = 1.0 if bs == world.initial_bs[1] else tau
    _, r1, *_ = env.step(int(same[0]))
    # uav_0 drops from r0 to r0 / 2; uav_1 gets rate1 / 2 (both penalised by their own handover factors)
    assert r1 == pytest.approx(rate1 / 2 * p1 - r0 / 2, rel=1e-9)
    assert r0 > 0


def test_delayed_decisions_see_the_channel_of_d_steps_ago_only() -> None:
    world = _world()
    now, late = CentralisedFleetEnv(CFG, FLEET), CentralisedFleetEnv(CFG, FLEET, decision_delay_steps=2)
    seen_now, seen_late = [], []
    for env, seen in ((now, seen_now), (late, seen_late)):
        obs, _ = env.reset(options={"world": world})
        for _ in range(CFG.episode_steps * 3):
            seen.append(obs)
            obs, _, done, _, _ = env.step(0)
            if done:
                break
    for t in range(CFG.episode_steps):
        for k in range(3):
            old = seen_now[3 * max(0, t - 2) + k]
            got = seen_late[3 * t + k]
            assert all(np.array_equal(got[key], old[key]) for key in CHANNEL_KEYS)
            assert got["final_step"][0] == (t == CFG.episode_steps - 1)
    with pytest.raises(ValueError, match=r"decision_delay_steps=15 is invalid: allowed an integer in 0\.\.14"):
        CentralisedFleetEnv(CFG, FLEET, decision_delay_steps=15)
    assert LOAD_KEY in late.observation_space.spaces
