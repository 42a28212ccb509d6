"""The IPNN Monte-Carlo dataset: channel target, floor, tiled trials, determinism, files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import channel, los_reference
from reqiba_sb3.envs.buildings import BuildingGrid
from reqiba_sb3.ipnn.dataset import (
    TILES_PER_SIDE,
    draw_trial_batch,
    floor_fraction,
    generate_dataset,
    load_dataset,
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
    ds = generate_dataset(3000, seed=5)
    frac = floor_fraction(ds)
    assert 0.0 < frac < 0.03
    assert frac == pytest.approx(np.mean(np.abs(ds.target_dbm - ds.power_dbm) > 0.01))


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
