"""Channel formulas against hand-computed values (docs/model.md §5-7)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.envs import channel


def test_bs_gain_at_broadside_is_n_elements() -> None:
    assert channel.bs_antenna_gain(0.0, 8) == 8.0
    assert channel.bs_antenna_gain(1e-14, 8) == pytest.approx(8.0)
    # the limit is continuous: just off broadside the formula is close to N_t
    assert channel.bs_antenna_gain(1e-4, 8) == pytest.approx(8.0, rel=1e-6)


def test_bs_gain_nulls_and_a_sidelobe_value() -> None:
    # sin(phi) = 2k/N_t are exact nulls of an 8-element array
    for s in (0.25, 0.5, 0.75, 1.0):
        assert channel.bs_antenna_gain(math.asin(s), 8) == pytest.approx(0.0, abs=1e-25)
    # sin(phi) = 1/8: sin^2(pi/2) / (8 sin^2(pi/16))
    expected = 1.0 / (8.0 * math.sin(math.pi / 16) ** 2)
    assert channel.bs_antenna_gain(math.asin(1 / 8), 8) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(3.2843, rel=1e-4)


def test_uav_gain_at_45_degrees() -> None:
    assert channel.uav_antenna_gain(math.radians(45)) == pytest.approx(16 * math.pi / (math.pi / 4) ** 2)
    assert channel.uav_antenna_gain(math.radians(45)) == pytest.approx(256 / math.pi)


def test_omni_power_hand_computed() -> None:
    cfg = ReqibaConfig()
    r = 500.0
    dg = 70.0
    phi = math.atan(dg / r)
    s = math.sin(phi)
    mu = math.sin(8 * math.pi / 2 * s) ** 2 / (8 * math.sin(math.pi / 2 * s) ** 2)
    for los, alpha in ((True, 2.1), (False, 4.0)):
        expected = 40.0 * mu * 10 ** (-3.84) * (r**2 + dg**2) ** (-alpha / 2)
        assert channel.omni_power_w(r, los, cfg) == pytest.approx(expected, rel=1e-12)


W45 = math.radians(45)


@pytest.mark.parametrize(
    ("phi_deg", "u_expected", "v_expected"),
    [
        # omega/2 < |phi| < pi/2 - omega/2: both finite
        (40.0, 70 / math.tan(math.radians(62.5)), 70 / math.tan(math.radians(17.5))),
        # |phi| >= pi/2 - omega/2: u = 0, v = |dg| / tan(pi/2 - omega)
        (70.0, 0.0, 70 / math.tan(math.radians(45))),
        (67.5, 0.0, 70 / math.tan(math.radians(45))),
        # |phi| <= omega/2: v infinite
        (10.0, 70 / math.tan(math.radians(32.5)), math.inf),
        (-40.0, 70 / math.tan(math.radians(62.5)), 70 / math.tan(math.radians(17.5))),
    ],
)
def test_ring_radii_branches(phi_deg: float, u_expected: float, v_expected: float) -> None:
    u, v = channel.ring_radii(math.radians(phi_deg), 70.0, W45)
    assert float(u) == pytest.approx(u_expected, rel=1e-12)
    assert float(v) == pytest.approx(v_expected, rel=1e-12) if math.isfinite(v_expected) else math.isinf(v)


def test_ring_radii_negative_height_difference_uses_absolute_value() -> None:
    u1, v1 = channel.ring_radii(math.radians(-30.0), -10.0, W45)
    u2, v2 = channel.ring_radii(math.radians(30.0), 10.0, W45)
    assert (float(u1), float(v1)) == (float(u2), float(v2))


def test_ring_at_90_degree_beamwidth_has_no_outer_limit() -> None:
    u, v = channel.ring_radii(math.radians(60.0), 70.0, math.radians(90.0))
    assert float(u) == 0.0 and math.isinf(float(v))


def test_illuminated_mask_angle_radius_and_self() -> None:
    dg = 70.0
    r = np.array([300.0, 400.0, 400.0, 50.0, 400.0])
    b = np.radians([0.0, 20.0, 25.0, 0.0, -22.4])
    mask = channel.illuminated_mask(np.asarray(0), r, b, dg, W45)
    # phi_0 = atan(70/300) = 13.1 deg < 22.5 -> v = inf, u = 70/tan(35.6 deg) = 97.7 m
    assert mask.tolist() == [False, True, False, False, True]


def test_wrap_angle() -> None:
    np.testing.assert_allclose(
        channel.wrap_angle([0.0, math.pi * 1.5, -math.pi * 1.5, 2 * math.pi]),
        [0.0, -math.pi / 2, math.pi / 2, 0.0],
        atol=1e-12,
    )
