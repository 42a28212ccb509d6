"""Baselines: each heuristic on hand-built worlds whose right answer is known by construction,
plus invariants on random episodes (observations, env rollouts, seeding, registry)."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.baselines import (
    BASELINES,
    AngleAlignment,
    Closest,
    Episode,
    GenieGreedy,
    MeanDistance,
    OmniSinr,
    RandomAssociation,
    SlotScheme,
    available_baselines,
    make_baseline,
    make_env,
    rollout_slots,
)
from reqiba_sb3.envs import Scenario

# A 2 km world with no building height (every link LoS); UAV at 100 m, BSs at 30 m (dgamma = 70 m).
FLAT = dict(
    area_m=2000.0,
    building_density_per_km2=1.0,
    building_coverage=0.01,
    uav_height_m=100.0,
    bs_height_m=30.0,
    beamwidth_deg=45.0,
    initial_association="closest",
)
NO_BUILDINGS = np.zeros((2, 2))  # round(2000 / 1000) = 2 cells per side

# ---- one step, UAV at the origin, zeta = 2 (slot 0 closest, slot 1 strongest) -------------------
# A at 60 m: elevation 49.4 deg, right next to a null of the 8-element pattern -> weak (8.4e-10 W).
# B at 170 m: near the pattern's peak -> the strongest BS (4.0e-8 W).
# C at 400 m, straight behind B: inside B's sector (bearing 90 deg, u = 70 m, v = inf since B's
#   elevation 22.4 deg < omega/2), so pointing at B collects C's 2.2e-8 W: SINR(B) ~ 1.8.
# A's sector (bearing 0 +- 22.5 deg, 23-138 m) is empty: SINR(A) = eta p_A / sigma^2 ~ 8.6e4.
STATIC = ReqibaConfig(**FLAT, episode_steps=1, n_candidates=2, n_interferers=2)
STATIC_BS = np.array([[60.0, 0.0], [0.0, 170.0], [0.0, 400.0]])
A, B, C = 0, 1, 2

# ---- five steps along +x: x = -200, -100, 0, 100, 200 (y = 0), zeta = 4 -------------------------
MOVING = ReqibaConfig(**FLAT, episode_steps=5, uav_speed_mps=100.0, n_candidates=4, n_interferers=3)
MOVING_TRAJ = np.stack([np.arange(-200.0, 201.0, 100.0), np.zeros(5)], axis=1)
MOVING_BS = np.array(
    [
        [-150.0, 0.0],  # 0: 50 m ahead at t=0, behind from t=1 on; distances 50, 50, 150, 250, 350
        [-250.0, 10.0],  # 1: just behind the start
        [0.0, 30.0],  # 2: by the middle of the path; distances 202, 104, 30, 104, 202 (mean 128.7 m)
        [900.0, 0.0],  # 3: far ahead on the flight line: bearing 0 = heading at every step
        [-260.0, 40.0],  # 4, 5: behind the start
        [-260.0, -40.0],
    ]
)


@pytest.fixture
def static_episode() -> Episode:
    sc = Scenario.from_arrays(STATIC, STATIC_BS, NO_BUILDINGS, np.zeros((1, 2)))
    return Episode.from_scenario(sc)


@pytest.fixture
def moving_episode() -> Episode:
    # the UAV starts flying along +x (its initial heading, an input: never taken from the first move)
    return Episode.from_scenario(
        Scenario.from_arrays(MOVING, MOVING_BS, NO_BUILDINGS, MOVING_TRAJ, initial_heading_rad=0.0)
    )


@pytest.fixture(scope="module")
def random_episodes() -> list[Episode]:
    cfg = ReqibaConfig(area_m=3000.0, episode_steps=30, n_interferers=40)
    env = make_env(cfg)
    return [Episode.from_seed(cfg, seed, env) for seed in range(3)]


def test_static_world_is_as_constructed(static_episode: Episode) -> None:
    sc = static_episode.scenario
    assert sc.candidate_ids[0].tolist() == [A, B]  # closest, strongest
    p = sc.omni_power_w[0]
    assert p[B] > p[C] > p[A]
    assert sc.illuminated(0, A).tolist() == [False, False, False]
    assert sc.illuminated(0, B).tolist() == [False, False, True]
    eta = 16 * math.pi / math.radians(45.0) ** 2
    assert sc.candidate_sinr[0, 0] == pytest.approx(eta * p[A] / 8e-13, rel=1e-12)
    assert sc.candidate_sinr[0, 1] == pytest.approx(eta * p[B] / (eta * p[C] + 8e-13), rel=1e-12)
    assert sc.candidate_sinr[0, 0] > 1e4 > 2.0 > sc.candidate_sinr[0, 1]


def test_closest_omni_and_genie_on_the_static_world(static_episode: Episode) -> None:
    assert Closest().associate(static_episode).tolist() == [A]
    assert OmniSinr().associate(static_episode).tolist() == [B]  # strongest, although its sector holds C
    assert GenieGreedy().associate(static_episode).tolist() == [A]  # true directional SINR: A's empty sector


def test_closest_follows_the_nearest_bs(moving_episode: Episode) -> None:
    assert Closest().associate(moving_episode).tolist() == [0, 0, 2, 2, 2]


def test_mean_distance_keeps_the_bs_nearest_on_average(moving_episode: Episode) -> None:
    # BS 2: mean of 202.2, 104.4, 30, 104.4, 202.2 = 128.7 m; BS 0: mean 170 m; the rest are farther
    assert MeanDistance().associate(moving_episode).tolist() == [2] * 5


def test_angle_alignment_pools(moving_episode: Episode) -> None:
    sc = moving_episode.scenario
    assert set(sc.candidate_ids[0].tolist()) == {0, 1}  # the pool of the default scheme
    mis = AngleAlignment().misalignment_rad(moving_episode)
    assert mis[3] == pytest.approx(0.0, abs=1e-12)  # always straight ahead
    assert mis[0] == pytest.approx(0.8 * math.pi, abs=1e-12)  # ahead at t=0, straight behind afterwards
    assert mis[1] > mis[0]
    assert AngleAlignment().associate(moving_episode).tolist() == [0] * 5
    assert AngleAlignment(pool="all").associate(moving_episode).tolist() == [3] * 5
    with pytest.raises(ValueError, match="pool='ahead'.*initial_candidates"):
        AngleAlignment(pool="ahead")


def test_angle_follows_the_heading_of_a_turning_path() -> None:
    # Path heads +x, then turns to +y: the BS up the +y leg is aligned for most of the episode.
    cfg = MOVING.replace(episode_steps=5, n_candidates=2)
    traj = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [100.0, 200.0], [100.0, 300.0]])
    bs = np.array([[900.0, 0.0], [100.0, 900.0], [-50.0, 0.0]])
    ep = Episode.from_scenario(Scenario.from_arrays(cfg, bs, NO_BUILDINGS, traj))
    assert math.isnan(ep.scenario.headings[0])  # unknown: no initial heading given (not the first move's)
    assert ep.scenario.headings[1:].tolist() == pytest.approx([0.0, math.pi / 2, math.pi / 2, math.pi / 2])
    assert AngleAlignment(pool="all").associate(ep).tolist() == [1] * 5


def test_random_is_seeded_per_scheme_and_episode(random_episodes: list[Episode]) -> None:
    ep0, ep1 = random_episodes[:2]
    a, b = RandomAssociation(seed=3).select_slots(ep0), RandomAssociation(seed=3).select_slots(ep0)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, RandomAssociation(seed=4).select_slots(ep0))
    assert not np.array_equal(a, RandomAssociation(seed=3).select_slots(ep1))
    slots = np.concatenate([RandomAssociation(seed=s).select_slots(ep0) for s in range(40)])  # 1200 draws
    freq = np.bincount(slots, minlength=10) / slots.size
    assert np.all(np.abs(freq - 0.1) < 0.04)
    with pytest.raises(ValueError, match="seed=-1"):
        RandomAssociation(seed=-1)


def test_slot_schemes_agree_with_the_env_when_stepped(random_episodes: list[Episode]) -> None:
    for ep in random_episodes:
        for scheme in (GenieGreedy(), RandomAssociation(seed=1)):
            slots = scheme.select_slots(ep)
            rollout = rollout_slots(ep, slots)
            assert np.array_equal(rollout.bs_ids, scheme.associate(ep))
        # Under the paper's candidate rule, closest and strongest BS are the slots 0 and zeta/2.
        half = ep.config.n_candidates // 2
        for scheme, slot in ((Closest(), 0), (OmniSinr(), half)):
            rollout = rollout_slots(ep, np.full(ep.n_steps, slot))
            assert np.array_equal(rollout.bs_ids, scheme.associate(ep))


def test_omni_sinr_is_the_strongest_bs_overall(random_episodes: list[Episode]) -> None:
    for ep in random_episodes:
        sc = ep.scenario
        assert np.array_equal(OmniSinr().associate(ep), np.argmax(sc.omni_sinr, axis=1))
        assert np.array_equal(OmniSinr().associate(ep), np.argmax(sc.omni_power_w, axis=1))


def test_genie_greedy_has_the_best_candidate_sinr(random_episodes: list[Episode]) -> None:
    for ep in random_episodes:
        sc = ep.scenario
        chosen = GenieGreedy().associate(ep)
        best = sc.directional_sinr()[np.arange(sc.n_steps), chosen]
        for k in range(sc.config.n_candidates):
            assert np.all(best >= sc.directional_sinr()[np.arange(sc.n_steps), sc.candidate_ids[:, k]] * (1 - 1e-12))


def test_observation_batch_equals_the_env_observations(random_episodes: list[Episode]) -> None:
    ep = random_episodes[0]
    batch = ep.observations
    obs, _ = ep.reset()
    for t in range(ep.n_steps):
        for key, value in batch.items():
            assert obs[key].dtype == value.dtype
            assert np.array_equal(obs[key], value[t]), (t, key)
        obs, *_ = ep.env.step(0)


def test_episode_reset_reproduces_the_world() -> None:
    cfg = ReqibaConfig(episode_steps=10)
    env = make_env(cfg)
    ep = Episode.from_seed(cfg, 7, env)
    env.reset(seed=8)
    ep.reset()
    assert np.array_equal(env.unwrapped.scenario.bs_xy, ep.scenario.bs_xy)
    assert env.unwrapped.initial_bs == ep.initial_bs
    with pytest.raises(ValueError, match="seed=-3"):
        Episode.from_seed(cfg, -3, env)
    with pytest.raises(ValueError, match="different ReqibaConfig"):
        Episode.from_seed(cfg.replace(uav_height_m=50.0), 1, env)


def test_registry() -> None:
    assert list(BASELINES) == [
        "closest",
        "omni_sinr",
        "mean_distance",
        "angle",
        "ipnn_only",
        "ipnn_sinr",
        "lookahead_planner",
        "prior_supervised",
        "random",
        "genie_greedy",
        "optimum_candidates",
        "optimum",
    ]
    for name, cls in BASELINES.items():
        assert cls.name == name
        assert make_baseline(name).label == name
    assert make_baseline("random", seed=5).seed == 5
    with pytest.raises(ValueError, match="unknown baseline 'nearest'"):
        make_baseline("nearest")
    slot_based = {n for n, c in BASELINES.items() if c.uses_candidates}
    assert slot_based == {"ipnn_only", "prior_supervised", "random", "genie_greedy", "optimum_candidates"}
    assert all(issubclass(BASELINES[n], SlotScheme) for n in slot_based - {"optimum_candidates"})
    assert set(available_baselines()) <= set(BASELINES)


HAS_IPNN = importlib.util.find_spec("reqiba_sb3.policies") is not None


@pytest.mark.skipif(not HAS_IPNN, reason="reqiba_sb3.policies (IPNN) not available")
def test_ipnn_only_picks_the_candidate_without_interferers(static_episode: Episode) -> None:
    from reqiba_sb3.baselines import IpnnOnly

    scheme = IpnnOnly()
    est = scheme.interference_w(static_episode.observations)
    assert est.shape == (1, 2)
    assert est[0, 0] == 0.0 and est[0, 1] > 0.0  # A's sector is empty, B's holds C
    assert scheme.associate(static_episode).tolist() == [A]


@pytest.mark.skipif(not HAS_IPNN, reason="reqiba_sb3.policies (IPNN) not available")
def test_ipnn_only_batched_equals_per_observation(random_episodes: list[Episode]) -> None:
    from reqiba_sb3.baselines import IpnnOnly
    from reqiba_sb3.policies import IPNN

    ipnn = IPNN.pretrained()
    scheme = IpnnOnly(ipnn)
    ep = random_episodes[1]
    batched = scheme.select_slots(ep)
    obs, _ = ep.reset()
    for t in range(ep.n_steps):
        assert int(scheme.slots_from_observation(obs)) == batched[t]
        obs, *_ = ep.env.step(int(batched[t]))
    # the choice is the arg-min of the IPNN estimate, not of the true interference
    true_best = np.argmin(ep.scenario.candidate_interference_w, axis=1)
    est = scheme.interference_w(ep.observations)
    assert np.array_equal(batched, np.argmin(est, axis=1))
    assert np.mean(batched == true_best) > 0.5


def test_importing_the_baselines_and_evaluation_does_not_import_torch() -> None:
    import subprocess
    import sys

    code = "import sys, reqiba_sb3.baselines, reqiba_sb3.evaluation; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.skipif(not HAS_IPNN, reason="reqiba_sb3.policies (IPNN) not available")
def test_ipnn_only_refuses_a_channel_the_ipnn_was_not_trained_on() -> None:
    from reqiba_sb3.baselines import IpnnOnly

    cfg = ReqibaConfig(episode_steps=5, alpha_los=2.5)
    with pytest.raises(ValueError, match="alpha_los"):
        IpnnOnly().associate(Episode.from_seed(cfg, 0))
