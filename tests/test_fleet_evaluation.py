"""The fleet's metric rule, Jain's fairness and the held-out worlds."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from reqiba_sb3.fleet import FleetConfig, FleetWorld, parallel_env
from reqiba_sb3.fleet.evaluation import fraction_summary
from reqiba_sb3.fleet.metrics import fleet_metrics, jain_fairness


def test_jain_fairness_by_hand() -> None:
    assert jain_fairness([1.0, 1.0, 1.0]) == pytest.approx(1.0)
    assert jain_fairness([3.0, 0.0, 0.0]) == pytest.approx(1 / 3)
    assert jain_fairness([1.0, 2.0]) == pytest.approx(9 / 10)
    m = fleet_metrics([[1.0, 2.0], [0.5, 0.5]], [[True, False], [False, False]], step_s=1.0)
    assert m.fleet_throughput == 4.0 and m.per_uav == (3.0, 1.0) and m.handovers == 1
    assert m.handover_rate_per_min == pytest.approx(60.0 / 4) and m.jain == pytest.approx(16 / (2 * 10))


def test_fraction_is_the_ratio_of_means_per_seed_then_their_mean() -> None:
    seed0 = [(1.0, 2.0), (3.0, 4.0)]  # 4 / 6
    seed1 = [(2.0, 2.0), (2.0, 4.0)]  # 4 / 6 ... and the same episodes
    out = fraction_summary([seed0, seed1])
    assert out["per_seed"] == pytest.approx([4 / 6, 4 / 6])
    assert out["mean"] == pytest.approx(4 / 6)
    assert out["ci95"][0] <= out["mean"] <= out["ci95"][1]


def test_from_seed_is_the_world_reset_draws() -> None:
    env = parallel_env(3, episode_steps=10, formation_spread_m=80.0)
    env.reset(seed=2_000_003)
    world = FleetWorld.from_seed(env.config, FleetConfig(3, 80.0), 2_000_003)
    np.testing.assert_array_equal(world.initial_bs, env.world.initial_bs)
    for a, b in zip(world.scenarios, env.world.scenarios, strict=True):
        np.testing.assert_array_equal(a.trajectory, b.trajectory)
    with pytest.raises(ValueError, match="seed=-1 is invalid"):
        FleetWorld.from_seed(env.config, env.fleet, -1)
