"""The IPNN Monte-Carlo dataset: channel target, floor, tiled trials, determinism, files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import channel, los_reference
from reqiba_sb3.envs.buildings import BuildingGrid
from reqiba_sb3.training.ipnn_dataset import (
    TILES_PER_SIDE,
    draw_trial_batch,
    floor_fraction,
    generate_dataset,
    load_dataset,
    offsets_at_distance,
    received_power_w,
    save_dataset,
    target_dbm,
)

CFG = ReqibaConfig()


def test_received_power_matches_env_channel_at_the_config_height() -> None:
    cfg = CFG.replace(uav_height_m=120.0)
    r = np.array([0.0, 5.0, 80.0, 400.0, 2500.0])
    los = np.array([True, False, True, False, True])
    expected = channel.omni_power_w(r, los, cfg)
    np.testing.assert_allclose(received_power_w(r, los, np.full(r.shape, 120.0), cfg), expected, rtol=1e-12)


def test_received_power_hand_computed_main_lobe() -> None:
    # UAV at the BS height: phi = 0, mu = N_t = 8; LoS at 1000 m: 40 W * 8 * 10^-3.84 * 1000^-2.1
    p = received_power_w(np.array([1000.0]), np.array([True]), np.array([30.0]), CFG)[0]
    assert p == pytest.approx(40.0 * 8 * 10 ** (-3.84) * 1000.0**-2.1, rel=1e-12)
    dbm = target_dbm(np.array([1000.0]), np.array([True]), np.array([30.0]), CFG)[0]
    assert dbm == pytest.approx(10 * math.log10(40.0 * 8) - 38.4 - 21.0 * 3 + 30.0, abs=1e-9)


def test_gain_floor_applies_at_the_array_null_only() -> None:
    # First null: sin(phi) = 1/4 -> r = dgamma * sqrt(15); height 130 m -> dgamma = 100 m.
    dg = 100.0
    r_null = dg * math.sqrt(15.0)
    r = np.array([r_null, 3000.0])
    h = np.full(2, 30.0 + dg)
    los = np.array([False, False])
    true_dbm = channel.to_dbm(received_power_w(r, los, h, CFG))
    tgt = target_dbm(r, los, h, CFG, gain_floor_db=-30.0)
    d2 = r_null**2 + dg**2
    floor_dbm = 10 * math.log10(40.0 * 8 * 1e-3) - 38.4 - 10 * 4.0 * math.log10(math.sqrt(d2)) + 30.0
    assert true_dbm[0] < floor_dbm - 100  # a numerical null: hundreds of dB down
    assert tgt[0] == pytest.approx(floor_dbm, abs=1e-9)
    assert tgt[1] == pytest.approx(true_dbm[1], abs=1e-12)  # main lobe untouched


def test_tiled_trials_see_only_their_own_buildings() -> None:
    """LoS of every tiled trial equals the LoS in a stand-alone grid of its tile (exact check of
    the vectorised layout), and the shapely reference agrees on a subset."""
    rng = np.random.default_rng(7)
    batch = draw_trial_batch(CFG, rng, 40, (0.0, 300.0), tiles_per_side=7)
    tiled = batch.los(CFG)
    single = np.empty_like(tiled)
    for i in range(40):
        grid = BuildingGrid.from_config(CFG, batch.tile_heights(i))
        single[i] = grid.los(batch.offset_xy[i : i + 1], CFG.bs_height_m, np.zeros((1, 2)), batch.height_m[i])[0]
        if i < 6:
            ref = los_reference(grid, batch.offset_xy[i : i + 1], CFG.bs_height_m, np.zeros((1, 2)), batch.height_m[i])
            assert ref[0] == single[i]
    np.testing.assert_array_equal(tiled, single)
    assert 0 < tiled.sum() < 40  # both outcomes occur, so the comparison is not vacuous


def test_generation_is_seeded_and_covers_the_ranges() -> None:
    n = TILES_PER_SIDE**2 + 17  # more than one batch
    a = generate_dataset(n, seed=3)
    b = generate_dataset(n, seed=3)
    c = generate_dataset(n, seed=4)
    for name in ("distance_m", "los", "height_m", "target_dbm"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.distance_m, c.distance_m)
    assert len(a) == n
    assert np.all((a.height_m >= 0) & (a.height_m <= 300))
    assert np.all(a.distance_m <= CFG.area_m / math.sqrt(2))
    np.testing.assert_allclose(a.target_dbm, target_dbm(a.distance_m, a.los, a.height_m, CFG), rtol=0, atol=1e-9)
    assert np.all(a.target_dbm >= a.power_dbm - 1e-9)  # the floor only raises the target


def test_los_becomes_more_likely_with_height() -> None:
    ds = generate_dataset(3000, seed=11)
    low = ds.los[ds.height_m < 40].mean()
    high = ds.los[ds.height_m > 200].mean()
    assert high > low + 0.3


def test_floor_fraction_is_small_and_counts_changed_samples() -> None:
    """On the paper's trials (BS uniform over the area) the floor changes few targets; with half the
    trials near the UAV, many more BSs sit close to the overhead null (sin phi -> 1), all floored."""
    ds = generate_dataset(3000, seed=5, log_fraction=0.0)
    frac = floor_fraction(ds)
    assert 0.0 < frac < 0.03
    assert frac == pytest.approx(np.mean(np.abs(ds.target_dbm - ds.power_dbm) > 0.01))
    near = generate_dataset(3000, seed=5)
    floored = np.abs(near.target_dbm - near.power_dbm) > 0.01
    assert 0.05 < floor_fraction(near) < 0.3
    gain = channel.bs_antenna_gain(np.arctan2(near.height_m - 30.0, near.distance_m), 8)
    assert np.all(gain[floored] < 8 * 1e-3)  # only where the exact gain is below the floor


def test_save_load_roundtrip_and_bad_files(tmp_path) -> None:
    ds = generate_dataset(200, seed=1, config=CFG.replace(building_density_per_km2=500.0), height_range_m=(10, 50))
    path = save_dataset(ds, tmp_path / "sub" / "d.npz")
    back = load_dataset(path)
    np.testing.assert_array_equal(back.target_dbm, ds.target_dbm)
    np.testing.assert_array_equal(back.los, ds.los)
    assert back.config == ds.config and back.seed == 1 and back.height_range_m == (10.0, 50.0)
    assert not list((tmp_path / "sub").glob("*.tmp"))

    with pytest.raises(ValueError, match="does not exist"):
        load_dataset(tmp_path / "missing.npz")
    cut = tmp_path / "cut.npz"
    cut.write_bytes(path.read_bytes()[:300])
    with pytest.raises(ValueError, match=r"cut\.npz.*unreadable"):
        load_dataset(cut)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_trials": 0}, "n_trials"),
        ({"n_trials": 10, "height_range_m": (50.0, 20.0)}, "height_range_m"),
        ({"n_trials": 10, "gain_floor_db": 3.0}, "gain_floor_db"),
    ],
)
def test_bad_arguments_raise(kwargs, field) -> None:
    with pytest.raises(ValueError, match=field):
        generate_dataset(**kwargs)


# ---------------------------------------------------------------------- where the BS is (ours)
def test_log_fraction_zero_is_the_paper_dataset() -> None:
    """log_fraction=0: every BS uniform over the area, so P(r < 300 m) = pi 300^2 / 25 km^2 = 1.1 %."""
    ds = generate_dataset(20_000, seed=21, log_fraction=0.0)
    assert ds.log_fraction == 0.0 and ds.metadata()["log_fraction"] == 0.0
    near = np.mean(ds.distance_m < 300.0)
    assert abs(near - math.pi * 300.0**2 / 25e6) < 0.003
    # The first batch makes the same draws as the default dataset up to the distances (the log-uniform
    # ones come after the paper's, so log_fraction=0 draws exactly what the paper's generator drew).
    mixed = generate_dataset(20_000, seed=21)
    first = slice(0, TILES_PER_SIDE**2)
    np.testing.assert_array_equal(ds.height_m[first], mixed.height_m[first])
    assert 0 < np.sum(ds.distance_m[first] == mixed.distance_m[first]) < TILES_PER_SIDE**2


def test_log_uniform_distances_and_bearings_inside_the_area() -> None:
    rng = np.random.default_rng(4)
    half = CFG.area_m / 2
    batch = draw_trial_batch(CFG, rng, 144, (0.0, 300.0), TILES_PER_SIDE, log_fraction=1.0)
    assert np.all(np.abs(batch.offset_xy) <= half + 1e-9)  # every BS inside its scenario's area
    ds = generate_dataset(40_000, seed=3, log_fraction=1.0)
    log_r = np.log(ds.distance_m)
    top = math.log(CFG.area_m / math.sqrt(2))
    assert log_r.min() >= 0.0 - 1e-12 and log_r.max() <= top + 1e-9
    # log r uniform on [0, log(area/sqrt 2)]: each fifth of the range holds a fifth of the samples
    counts = np.histogram(log_r, bins=5, range=(0.0, top))[0] / log_r.size
    np.testing.assert_allclose(counts, 0.2, atol=0.01)
    # Half of the default trials are log-uniform: ~36 % of them below 300 m (vs 1 % for the paper's).
    mixed = generate_dataset(20_000, seed=3)
    frac = np.mean(mixed.distance_m < 300.0)
    expected = 0.5 * math.log(300.0) / top + 0.5 * math.pi * 300.0**2 / 25e6
    assert abs(frac - expected) < 0.015


def test_bearings_are_uniform_on_the_arc_inside_the_area() -> None:
    rng = np.random.default_rng(9)
    half = 2500.0
    near = offsets_at_distance(np.full(40_000, 1000.0), half, rng)  # r < half: every bearing
    bearing = np.arctan2(near[:, 1], near[:, 0])
    np.testing.assert_allclose(np.histogram(bearing, bins=8, range=(-np.pi, np.pi))[0] / 40_000, 1 / 8, atol=0.01)
    np.testing.assert_allclose(np.hypot(near[:, 0], near[:, 1]), 1000.0, rtol=1e-12)
    far = offsets_at_distance(np.full(1000, 3400.0), half, rng)  # r > half: only near the diagonals
    assert np.all(np.abs(far) <= half + 1e-9)
    theta = np.mod(np.arctan2(far[:, 1], far[:, 0]), np.pi / 2)
    lo = math.acos(half / 3400.0)
    assert theta.min() >= lo - 1e-9 and theta.max() <= np.pi / 2 - lo + 1e-9
    assert offsets_at_distance(np.zeros(3), half, rng).tolist() == [[0.0, 0.0]] * 3


def test_tiled_trials_with_near_bss_see_only_their_own_buildings() -> None:
    """The tile-by-tile LoS check of the layout, with the BS at log-uniform distances (many near the UAV)."""
    rng = np.random.default_rng(17)
    batch = draw_trial_batch(CFG, rng, 30, (0.0, 300.0), tiles_per_side=6, log_fraction=1.0)
    tiled = batch.los(CFG)
    single = np.array(
        [
            BuildingGrid.from_config(CFG, batch.tile_heights(i)).los(
                batch.offset_xy[i : i + 1], CFG.bs_height_m, np.zeros((1, 2)), batch.height_m[i]
            )[0]
            for i in range(30)
        ]
    )
    np.testing.assert_array_equal(tiled, single)
    assert 0 < tiled.sum() < 30


def test_held_out_style_uniform_distances() -> None:
    ds = generate_dataset(5000, seed=6, distance_range_m=(5.0, 3500.0))
    assert ds.distance_range_m == (5.0, 3500.0) and ds.log_fraction == 0.0
    assert ds.distance_m.min() >= 5.0 and ds.distance_m.max() <= 3500.0
    counts = np.histogram(ds.distance_m, bins=5, range=(5.0, 3500.0))[0] / 5000
    np.testing.assert_allclose(counts, 0.2, atol=0.025)


def test_dataset_files_keep_the_sampling_and_version_1_files_load(tmp_path) -> None:
    ds = generate_dataset(150, seed=2, distance_range_m=(5.0, 300.0))
    back = load_dataset(save_dataset(ds, tmp_path / "d.npz"))
    assert back.distance_range_m == (5.0, 300.0) and back.log_fraction == 0.0
    mixed = load_dataset(save_dataset(generate_dataset(150, seed=2, log_fraction=0.25), tmp_path / "m.npz"))
    assert mixed.log_fraction == 0.25 and mixed.distance_range_m is None
    # A version-1 file (written before the log-uniform trials) reads as log_fraction = 0.
    meta = {**ds.metadata(), "version": 1}
    for key in ("log_fraction", "distance_range_m"):
        meta.pop(key)
    arrays = {name: getattr(ds, name) for name in ("distance_m", "los", "height_m", "power_dbm", "target_dbm")}
    old = tmp_path / "v1.npz"
    np.savez(old, metadata=np.array(json.dumps(meta)), **arrays)
    v1 = load_dataset(old)
    assert v1.log_fraction == 0.0 and v1.distance_range_m is None and len(v1) == 150


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"log_fraction": -0.1}, "log_fraction"),
        ({"log_fraction": True}, "log_fraction"),
        ({"distance_range_m": (5.0, 4000.0)}, "distance_range_m"),
        ({"distance_range_m": (300.0, 5.0)}, "distance_range_m"),
    ],
)
def test_bad_sampling_arguments_raise(kwargs, field) -> None:
    with pytest.raises(ValueError, match=field):
        generate_dataset(10, **kwargs)
