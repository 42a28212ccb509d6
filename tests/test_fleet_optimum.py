"""The fleet's joint optimum against brute force, its bounds, and the fleet schemes against it."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.baselines import make_baseline
from reqiba_sb3.fleet import FleetConfig, FleetWorld
from reqiba_sb3.fleet.joint_dp import joint_optimum
from reqiba_sb3.fleet.schemes import (
    FleetGreedy,
    FleetLookaheadPlanner,
    FleetOptimum,
    Independent,
    candidate_options,
    score,
)
from reqiba_sb3.fleet.sharing import fleet_rewards


def _brute_force(ids: np.ndarray, rate_of: np.ndarray, init: np.ndarray, tau: float, sharing: str) -> float:
    n, steps, _ = ids.shape
    per_uav = [list(itertools.product(*[[b for b in ids[i, t] if b >= 0] for t in range(steps)])) for i in range(n)]
    best = -np.inf
    for combo in itertools.product(*per_uav):
        bs = np.array(combo)
        rates = np.take_along_axis(rate_of, bs[:, :, None], axis=2)[:, :, 0]
        best = max(best, float(fleet_rewards(rates, bs, init, tau, sharing).sum()))
    return best


def test_joint_dp_equals_brute_force_on_random_problems() -> None:
    rng = np.random.default_rng(0)
    for _ in range(150):
        n, steps, k, n_bs = rng.integers(1, 4), rng.integers(1, 4), rng.integers(1, 4), rng.integers(2, 6)
        ids = np.full((n, steps, k), -1)
        for i, t in itertools.product(range(n), range(steps)):
            m = rng.integers(1, min(k, n_bs) + 1)
            ids[i, t, :m] = rng.choice(n_bs, m, replace=False)
        rate_of = rng.random((n, steps, n_bs)) * 3.0
        rates = np.where(ids >= 0, np.take_along_axis(rate_of, np.maximum(ids, 0), axis=2), 0.0)
        init = rng.integers(n_bs, size=n)
        tau = float(rng.choice([0.0, 0.3, 0.5, 1.0]))
        sharing = str(rng.choice(["equal", "none"]))
        plan = joint_optimum(ids, rates, init, tau, sharing)
        best = _brute_force(ids, rate_of, init, tau, sharing)
        played = np.take_along_axis(rate_of, plan.bs_ids[:, :, None], axis=2)[:, :, 0]
        assert plan.value == pytest.approx(best, rel=1e-12, abs=1e-12)
        assert fleet_rewards(played, plan.bs_ids, init, tau, sharing).sum() == pytest.approx(best, rel=1e-12)


TINY = ReqibaConfig(episode_steps=3, n_candidates=2, uav_height_m=60.0)


@pytest.mark.parametrize("sharing", ["equal", "none"])
def test_fleet_optimum_equals_brute_force_on_tiny_worlds(sharing: str) -> None:
    fleet = FleetConfig(n_uavs=3, formation_spread_m=30.0, sharing=sharing)
    for seed in range(4):
        world = FleetWorld.generate(TINY, fleet, np.random.default_rng(seed))
        best = -np.inf
        cands = [sc.candidate_ids for sc in world.scenarios]  # (T, 2) each: every slot sequence of every UAV
        for combo in itertools.product(*[itertools.product(*c) for c in cands]):
            best = max(best, score(world, np.array(combo)).fleet_throughput)
        scheme = FleetOptimum()
        plan = scheme.solve(world)
        assert plan.value == pytest.approx(best, rel=1e-9)
        assert score(world, scheme.associate(world)).fleet_throughput == pytest.approx(best, rel=1e-9)


SHORT = ReqibaConfig(episode_steps=30)


def test_fleet_optimum_beats_every_scheme_on_every_episode() -> None:
    fleet = FleetConfig(n_uavs=3, formation_spread_m=50.0)
    schemes = [
        FleetGreedy(),
        FleetLookaheadPlanner(horizon=4),
        *(Independent(make_baseline(n)) for n in ("closest", "omni_sinr", "genie_greedy", "optimum_candidates")),
        Independent(make_baseline("random", seed=1)),
    ]
    for seed in range(3):
        world = FleetWorld.generate(SHORT, fleet, np.random.default_rng(100 + seed))
        optimum = FleetOptimum().solve(world).value
        values = [score(world, s.associate(world)).fleet_throughput for s in schemes]
        assert max(values) <= optimum * (1 + 1e-9)
        assert min(values) < 0.9 * optimum  # the bound is not trivially met: blind schemes lose


def test_without_sharing_the_joint_optimum_is_the_sum_of_single_uav_optima() -> None:
    fleet = FleetConfig(n_uavs=3, formation_spread_m=50.0, sharing="none")
    world = FleetWorld.generate(SHORT, fleet, np.random.default_rng(5))
    independent = score(world, Independent(make_baseline("optimum_candidates")).associate(world)).fleet_throughput
    assert FleetOptimum().solve(world).value == pytest.approx(independent, rel=1e-9)
    shared = FleetWorld(FleetConfig(3, 50.0, sharing="equal"), world.scenarios, world.initial_bs)
    assert FleetOptimum().solve(shared).value < independent  # sharing costs something in formation


def test_group_bound_is_an_upper_bound_and_named_when_the_grid_is_too_large() -> None:
    world = FleetWorld.generate(SHORT, FleetConfig(n_uavs=3, formation_spread_m=50.0), np.random.default_rng(8))
    exact = FleetOptimum().solve(world).value
    small = FleetOptimum(max_states=100)  # groups of 2 UAVs (10^2 states), then 1
    bound, is_exact = small.value(world)
    assert not is_exact and bound >= exact * (1 - 1e-12)
    ids, rates = candidate_options(world)
    unshared = sum(
        joint_optimum(ids[i : i + 1], rates[i : i + 1], world.initial_bs[i : i + 1], 0.5, "equal").value
        for i in range(3)
    )
    assert bound <= unshared * (1 + 1e-12)  # tighter than ignoring the sharing altogether
    with pytest.raises(ValueError, match=r"K\^N = 10\^3 joint states exceed max_states=100"):
        small.associate(world)


def test_fleet_planner_beats_greedy_and_independent_planners_on_fixed_seeds() -> None:
    cfg = ReqibaConfig(episode_steps=40, candidate_rule="predicted_sinr")
    fleet = FleetConfig(n_uavs=3, formation_spread_m=50.0)
    totals = np.zeros(4)
    for seed in (1_000_000, 1_000_001):
        world = FleetWorld.generate(cfg, fleet, np.random.default_rng(seed))
        for j, s in enumerate(
            [FleetLookaheadPlanner(), FleetGreedy(), Independent(make_baseline("lookahead_planner"))]
        ):
            totals[j] += score(world, s.associate(world)).fleet_throughput
        totals[3] += FleetOptimum().solve(world).value
    planner, greedy, independent, optimum = totals
    assert planner > 0.97 * optimum
    assert planner > greedy and planner > 1.25 * independent
