"""Exact line of sight through the ITU building grid: hand-built cases and fast == reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.envs import BuildingGrid, los_reference

# One 200 m x 200 m building centred on the origin: beta = 1/km^2 -> P = 1000 m, n = 1,
# W = 1000*sqrt(0.04) = 200 m, x0 = -500, footprint [-100, 100]^2.
ONE = ReqibaConfig(area_m=1000.0, building_density_per_km2=1.0, building_coverage=0.04, episode_steps=1, n_candidates=2)


def one_building(height: float) -> BuildingGrid:
    return BuildingGrid.from_config(ONE, np.array([[height]]))


def both(grid: BuildingGrid, a, ha, b, hb) -> bool:
    fast = grid.los(np.array([a]), ha, np.array([b]), hb)[0]
    ref = los_reference(grid, np.array([a]), ha, np.array([b]), hb)[0]
    assert fast == ref
    return bool(fast)


def test_grid_dimensions_follow_spec() -> None:
    pitch, width, n = BuildingGrid.dimensions(ReqibaConfig())
    assert pitch == pytest.approx(1000 / math.sqrt(300))
    assert width == pytest.approx(1000 * math.sqrt(0.5 / 300))
    assert n == round(5000 / pitch) == 87
    grid = one_building(10.0)
    np.testing.assert_allclose(grid.footprints()[0, 0], [-100, 100, -100, 100])
    assert grid.origin_m == -500.0


def test_building_index_i_is_along_x() -> None:
    cfg = ReqibaConfig(
        area_m=2000.0, building_density_per_km2=1.0, building_coverage=0.04, episode_steps=1, n_candidates=2
    )
    heights = np.zeros((2, 2))
    heights[1, 0] = 100.0  # x0 = -1000, P = 1000, gap 400: x in [400, 600] (i=1), y in [-600, -400] (j=0)
    grid = BuildingGrid.from_config(cfg, heights)
    assert not both(grid, (500.0, -990.0), 30.0, (500.0, -300.0), 50.0)  # crosses (1, 0) along y
    # x = -500 crosses (0, 0) and (0, 1), both of height 0; with i and j swapped (0, 1) would be 100 m
    assert both(grid, (-500.0, -990.0), 30.0, (-500.0, 990.0), 50.0)
    assert not both(grid, (-990.0, -500.0), 30.0, (990.0, -500.0), 50.0)  # along x through (1, 0)


def test_ray_over_a_low_roof_and_into_a_tall_one() -> None:
    # BS at (300, 0, 30) -> UAV at (0, 0, 100): the ray enters the footprint at x = 100, where it is at
    # 30 + 70 * 200/300 = 76.67 m, and stays above that.
    assert both(one_building(76.0), (300.0, 0.0), 30.0, (0.0, 0.0), 100.0)
    assert not both(one_building(77.0), (300.0, 0.0), 30.0, (0.0, 0.0), 100.0)
    # a roof exactly at the ray's lowest height over the building does not block (must exceed)
    # (500, 0, 30) -> (-300, 0, 110): at the entry x = 100 (half way) the ray is at exactly 70 m
    assert both(one_building(70.0), (500.0, 0.0), 30.0, (-300.0, 0.0), 110.0)
    assert not both(one_building(70.001), (500.0, 0.0), 30.0, (-300.0, 0.0), 110.0)


def test_ray_grazing_a_corner_keeps_line_of_sight() -> None:
    # x + y = 200 touches the footprint [-100, 100]^2 only at its corner (100, 100)
    grid = one_building(90.0)
    assert both(grid, (300.0, -100.0), 30.0, (-100.0, 300.0), 100.0)
    # one metre inside the corner it crosses the interior, where the ray is at ~65 m < 90 m
    assert not both(grid, (299.0, -100.0), 30.0, (-100.0, 299.0), 100.0)
    # running along a wall (y = 100) is not inside either
    assert both(grid, (400.0, 100.0), 30.0, (-400.0, 100.0), 100.0)


def test_bs_inside_a_building() -> None:
    # BS at (50, 50) inside the footprint: a 60 m building encloses the 30 m mast -> NLoS everywhere
    assert not both(one_building(60.0), (50.0, 50.0), 30.0, (-400.0, -400.0), 100.0)
    assert not both(one_building(60.0), (50.0, 50.0), 30.0, (50.0, 50.0), 100.0)  # straight up
    # a 25 m building under a 30 m mast does not block a rising ray
    assert both(one_building(25.0), (50.0, 50.0), 30.0, (-400.0, -400.0), 100.0)
    assert both(one_building(25.0), (50.0, 50.0), 30.0, (50.0, 50.0), 100.0)


def test_uav_below_the_bs_ray_falls_into_a_roof() -> None:
    # UAV at 20 m over the building (inside a 25 m box) -> blocked; at 26 m -> clear
    assert not both(one_building(25.0), (400.0, 0.0), 30.0, (0.0, 0.0), 20.0)
    assert both(one_building(25.0), (400.0, 0.0), 30.0, (0.0, 0.0), 26.0)


def test_no_buildings_means_line_of_sight() -> None:
    cfg = ReqibaConfig()
    _, _, n = BuildingGrid.dimensions(cfg)
    grid = BuildingGrid.from_config(cfg, np.zeros((n, n)))
    rng = np.random.default_rng(0)
    a = rng.uniform(-2500, 2500, (2000, 2))
    b = rng.uniform(-500, 500, (2000, 2))
    assert grid.los(a, 30.0, b, 100.0).all()


def _random_rays(rng: np.random.Generator, m: int, half: float) -> tuple[np.ndarray, ...]:
    a = rng.uniform(-half, half, (m, 2))
    b = rng.uniform(-half, half, (m, 2))
    # include axis-aligned, vertical and very short rays, and UAVs below the BS
    b[: m // 10, 1] = a[: m // 10, 1]
    b[m // 10 : m // 5, 0] = a[m // 10 : m // 5, 0]
    b[m // 5 : m // 5 + m // 20] = a[m // 5 : m // 5 + m // 20]
    b[m // 4 : m // 3] = a[m // 4 : m // 3] + rng.normal(0, 20, (m // 3 - m // 4, 2))
    ha = np.full(m, 30.0)
    hb = rng.uniform(5.0, 200.0, m)
    return a, ha, b, hb


@pytest.mark.parametrize("beta", [100.0, 300.0, 1000.0])
def test_fast_path_equals_reference_on_random_rays(beta: float) -> None:
    cfg = ReqibaConfig(building_density_per_km2=beta, area_m=2000.0, episode_steps=50)
    rng = np.random.default_rng(int(beta))
    grid = BuildingGrid.sample(cfg, rng)
    a, ha, b, hb = _random_rays(rng, 400, 1000.0)
    fast = grid.los(a, ha, b, hb)
    ref = los_reference(grid, a, ha, b, hb)
    np.testing.assert_array_equal(fast, ref)
    assert 0.05 < fast.mean() < 0.95  # both outcomes are exercised


def test_fast_path_equals_reference_on_rays_from_far_beside_the_grid() -> None:
    # Ends kilometres off a small grid (beyond the screen table's padding of rows): across it, along it
    # and past it, rising and falling.
    cfg = ReqibaConfig(building_density_per_km2=1000.0, area_m=1000.0, episode_steps=50, bs_density_per_km2=20.0)
    rng = np.random.default_rng(9)
    grid = BuildingGrid.sample(cfg, rng)
    m = 300
    a = rng.uniform(-400, 400, (m, 2))
    b = rng.uniform(-400, 400, (m, 2))
    a[: m // 3] += rng.choice([-20_000.0, 20_000.0], (m // 3, 2))  # far away, through the grid or past it
    b[m // 3 : 2 * m // 3, 1] = a[m // 3 : 2 * m // 3, 1] + rng.uniform(-5000, 5000, m // 3)
    a[m // 3 : 2 * m // 3, 0] -= 30_000.0  # far beside along the major axis
    ha = rng.uniform(0.0, 60.0, m)
    hb = rng.uniform(0.0, 60.0, m)
    fast = grid.los(a, ha, b, hb)
    np.testing.assert_array_equal(fast, los_reference(grid, a, ha, b, hb))
    assert 0.05 < fast.mean() < 0.95


def test_fast_path_equals_reference_on_a_paper_scenario() -> None:
    from reqiba_sb3.envs import Scenario

    sc = Scenario.generate(ReqibaConfig(), np.random.default_rng(3))
    rng = np.random.default_rng(4)
    pairs = rng.choice(sc.n_steps * sc.n_bs, 300, replace=False)
    t, i = np.divmod(pairs, sc.n_bs)
    ref = los_reference(sc.grid, sc.bs_xy[i], 30.0, sc.trajectory[t], 100.0)
    np.testing.assert_array_equal(sc.los[t, i], ref)


def test_heights_must_match_the_grid() -> None:
    with pytest.raises(ValueError, match=r"building_heights has shape \(2, 2\), expected \(87, 87\)"):
        BuildingGrid.from_config(ReqibaConfig(), np.zeros((2, 2)))
    with pytest.raises(ValueError, match=">= 0"):
        BuildingGrid.from_config(ONE, np.array([[-1.0]]))


@pytest.mark.parametrize(("ha", "hb"), [(30.0, 100.0), (100.0, 30.0), (45.0, 45.0), (0.0, 60.0)])
def test_heights_given_as_numbers_equal_the_same_heights_as_arrays(ha: float, hb: float) -> None:
    # the env passes two numbers (one path), the IPNN dataset per-ray arrays (the other): the same rays agree,
    # rays starting at the higher end (swapped to the lower) and vertical ones included
    cfg = ReqibaConfig(building_density_per_km2=300.0, area_m=2000.0, episode_steps=50)
    rng = np.random.default_rng(11)
    grid = BuildingGrid.sample(cfg, rng)
    a, _, b, _ = _random_rays(rng, 3000, 1000.0)
    numbers = grid.los(a, ha, b, hb)
    arrays = grid.los(a, np.full(len(a), ha), b, np.full(len(a), hb))
    np.testing.assert_array_equal(numbers, arrays)
    np.testing.assert_array_equal(numbers[:300], los_reference(grid, a[:300], ha, b[:300], hb))
    assert 0.02 < numbers.mean() < 0.98


def test_buried_points_hand_placed() -> None:
    cfg = ReqibaConfig(building_density_per_km2=300.0, area_m=2000.0, episode_steps=50)
    heights = np.full(BuildingGrid.dimensions(cfg)[2:] * 2, 10.0)
    heights[3, 4] = 50.0
    grid = BuildingGrid.from_config(cfg, heights)
    x_lo = grid.origin_m + 3 * grid.pitch_m + grid.gap_m  # building (3, 4): x in (x_lo, x_lo + W)
    y_lo = grid.origin_m + 4 * grid.pitch_m + grid.gap_m
    w = grid.width_m
    points = np.array(
        [
            [x_lo + w / 2, y_lo + w / 2],  # the middle of the tall building
            [x_lo + 1e-3, y_lo + w / 2],  # 1 mm inside its wall
            [x_lo + 1e-9, y_lo + w / 2],  # within the tolerance of the wall: not counted
            [x_lo - 1.0, y_lo + w / 2],  # in the street
            [x_lo + w / 2 + grid.pitch_m, y_lo + w / 2],  # in the 10 m building next door
        ]
    )
    assert grid.buried(points, 30.0).tolist() == [True, True, False, False, False]
    assert grid.buried(points, 50.0).tolist() == [False] * 5  # at the roof's height: not below it
    assert grid.buried(points, 5.0).tolist() == [True, True, False, False, True]


def test_scenario_los_leaves_out_only_links_the_traversal_finds_blocked() -> None:
    from reqiba_sb3.envs import Scenario

    buried = 0
    for seed in range(6):
        sc = Scenario.generate(ReqibaConfig(), np.random.default_rng(seed))
        t, n = sc.n_steps, sc.n_bs
        a = np.broadcast_to(sc.bs_xy[None], (t, n, 2)).reshape(-1, 2)
        b = np.broadcast_to(sc.trajectory[:, None], (t, n, 2)).reshape(-1, 2)
        every = sc.grid.los(a, sc.config.bs_height_m, b, sc.config.uav_height_m).reshape(t, n)
        np.testing.assert_array_equal(sc.los, every)
        buried += int(sc.grid.buried(sc.bs_xy, sc.config.bs_height_m).sum())
    assert buried > 20  # about a sixth of the BSs: the shortcut is exercised
