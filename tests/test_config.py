"""ReqibaConfig: defaults (paper Tables I/II), dict round trip, validation errors."""

from __future__ import annotations

import math

import pytest

from reqiba_sb3 import ReqibaConfig


def test_defaults_are_the_paper_tables() -> None:
    cfg = ReqibaConfig.paper()
    expected = {
        "area_m": 5000.0,
        "carrier_hz": 2e9,
        "building_density_per_km2": 300.0,
        "building_coverage": 0.5,
        "building_height_scale_m": 20.0,
        "uav_speed_mps": 10.0,
        "alpha_los": 2.1,
        "alpha_nlos": 4.0,
        "bs_power_w": 40.0,
        "near_field_loss_db": -38.4,
        "bs_antenna_elements": 8,
        "noise_w": 8e-13,
        "handover_penalty": 0.5,
        "bs_height_m": 30.0,
        "bs_density_per_km2": 5.0,
        "uav_height_m": 100.0,
        "beamwidth_deg": 45.0,
        "episode_steps": 100,
        "step_s": 1.0,
        "n_candidates": 10,
        "n_interferers": 125,
        "turn_probability": 0.0,
    }
    got = cfg.to_dict()
    for key, value in expected.items():
        assert got[key] == value, key
    assert math.isclose(cfg.beamwidth_rad, math.pi / 4)
    assert math.isclose(cfg.near_field_loss, 10**-3.84)


def test_dict_round_trip_and_replace() -> None:
    cfg = ReqibaConfig(uav_height_m=50, beamwidth_deg=60, fixed_heading=True)
    assert ReqibaConfig.from_dict(cfg.to_dict()) == cfg
    assert isinstance(cfg.uav_height_m, float)  # ints are normalised to the field's kind
    other = cfg.replace(handover_penalty=1.0)
    assert other.handover_penalty == 1.0 and other.uav_height_m == 50.0
    assert ReqibaConfig(episode_steps=20.0).episode_steps == 20  # YAML may give integral floats


def test_frozen() -> None:
    cfg = ReqibaConfig()
    with pytest.raises(AttributeError):
        cfg.uav_height_m = 3.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("field", "value", "fragment"),
    [
        ("handover_penalty", 1.5, "[0, 1]"),
        ("handover_penalty", -0.1, "[0, 1]"),
        ("beamwidth_deg", 0.0, "(0, 90]"),
        ("beamwidth_deg", 91.0, "(0, 90]"),
        ("bs_density_per_km2", 0.0, "(0, inf)"),
        ("building_density_per_km2", -3.0, "(0, inf)"),
        ("n_candidates", 7, "even"),
        ("n_candidates", 4.5, "integer"),
        ("n_interferers", 0, "[1, inf)"),
        ("episode_steps", 0, "[1, inf)"),
        ("uav_height_m", 0.0, "(0, inf)"),
        ("bs_height_m", -5.0, "(0, inf)"),
        ("uav_height_m", float("nan"), "NaN"),
        ("noise_w", float("nan"), "NaN"),
        ("turn_probability", 2.0, "[0, 1]"),
        ("building_coverage", 1.0, "(0, 1)"),
        ("initial_association", "best", "allowed values"),
        ("fixed_heading", "yes", "True or False"),
        ("uav_height_m", "high", "expected a number"),
        ("episode_steps", True, "expected an integer"),
    ],
)
def test_invalid_values_name_field_value_and_range(field: str, value: object, fragment: str) -> None:
    with pytest.raises(ValueError) as err:
        ReqibaConfig(**{field: value})
    msg = str(err.value)
    assert field in msg and repr(value) in msg and fragment in msg


def test_unknown_field_is_a_value_error() -> None:
    with pytest.raises(ValueError, match=r"unknown ReqibaConfig field\(s\) \['uav_hieght_m'\]"):
        ReqibaConfig.from_dict({"uav_hieght_m": 3})


def test_density_must_give_enough_candidates_on_average() -> None:
    with pytest.raises(ValueError, match=r"bs_density_per_km2=0.2 gives 0.8 base stations on average"):
        ReqibaConfig(bs_density_per_km2=0.2, area_m=2000.0, episode_steps=10)


def test_path_must_fit_in_area() -> None:
    with pytest.raises(ValueError, match="does not fit"):
        ReqibaConfig(area_m=500.0, bs_density_per_km2=100.0)  # 990 m path in a 500 m square
