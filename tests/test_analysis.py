"""The paper's Appendix (reqiba_sb3.analysis): LoS probability, analytic SINR CDF, Monte Carlo check."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats

from reqiba_sb3.analysis import (
    Quadrature,
    coverage_probability,
    empirical_cdf,
    los_probability,
    sample_sinr,
    sinr_cdf,
)
from reqiba_sb3.analysis.closest_bs import closest_bs_coverage
from reqiba_sb3.analysis.los import los_breakpoints_m
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import channel

THRESHOLDS_DB = np.arange(-20.0, 41.0, 1.0)
#: 3x the nodes, 5x shorter panels, 30 halvings towards the array nulls.
FINE = Quadrature(nodes_per_panel=24, max_panel_m=10.0, relative_panel=0.1, null_levels=30)


def _serving_power_w(config: ReqibaConfig, r: float, los: bool) -> float:
    """eta * p * mu * c * d^-alpha written out (Section III), independently of the channel module."""
    dg = config.uav_height_m - config.bs_height_m
    n = config.bs_antenna_elements
    s = math.sin(math.atan2(dg, r))
    mu = math.sin(n * math.pi / 2 * s) ** 2 / (n * math.sin(math.pi / 2 * s) ** 2)
    alpha = config.alpha_los if los else config.alpha_nlos
    eta = 16 * math.pi / math.radians(config.beamwidth_deg) ** 2
    return eta * config.bs_power_w * mu * 10 ** (config.near_field_loss_db / 10) * (r * r + dg * dg) ** (-alpha / 2)


# ------------------------------------------------------------------------------------------ LoS probability
def test_los_probability_by_hand() -> None:
    cfg = ReqibaConfig()  # delta 0.5, beta 300: a building every 1000/sqrt(150) = 81.65 m; kappa 20 m
    p = los_probability([0.0, 81.0, 100.0, 200.0], cfg)
    # k = 1: the ray crosses one building at its midpoint height (30 + 100) / 2 = 65 m
    one = 1 - math.exp(-(65.0**2) / (2 * 20.0**2))
    # k = 2: at 1/4 and 3/4 of the way: 47.5 m and 82.5 m
    two = (1 - math.exp(-(47.5**2) / 800)) * (1 - math.exp(-(82.5**2) / 800))
    np.testing.assert_allclose(p, [1.0, 1.0, one, two], rtol=1e-12)
    np.testing.assert_allclose(los_breakpoints_m(cfg, 250.0), [81.6497, 163.2993, 244.949], rtol=1e-5)


def test_los_probability_properties() -> None:
    r = np.linspace(0.0, 3000.0, 600).reshape(3, -1)
    cfg = ReqibaConfig(uav_height_m=150.0)
    p = los_probability(r, cfg)
    assert p.shape == r.shape and np.all((p >= 0) & (p <= 1))
    swapped = cfg.replace(uav_height_m=30.0, bs_height_m=150.0)
    np.testing.assert_allclose(los_probability(r, swapped), p, rtol=1e-12)  # symmetric in the two heights
    higher = los_probability(r, cfg.replace(uav_height_m=300.0))
    assert np.all(higher >= p - 1e-15) and higher.mean() > p.mean()
    np.testing.assert_array_equal(los_probability(r, cfg.replace(building_height_scale_m=0.0)), 1.0)
    with pytest.raises(ReqibaValueError, match=r"horizontal_m=\[-1.0\] is invalid"):
        los_probability([3.0, -1.0], cfg)


# ------------------------------------------------------------------------------------------ analytic CDF
@pytest.mark.parametrize("los", [True, False])
@pytest.mark.parametrize("m", [1, 2, 10])
def test_noise_limited_cdf_is_the_gamma_cdf(m: int, los: bool) -> None:
    """No interferer in the disc: F(y) = P(H < y sigma^2 / S), H ~ Gamma(m, 1/m) (the finite sum of step (b))."""
    cfg = ReqibaConfig()
    r_s = 600.0  # the ring sector starts at 70 / tan(6.65 + 22.5 deg) = 125 m: a 100 m disc holds no interferer
    got = sinr_cdf(THRESHOLDS_DB, cfg, serving_distance_m=r_s, serving_los=los, m_los=m, m_nlos=m, max_radius_m=100.0)
    x = 10 ** (THRESHOLDS_DB / 10) * cfg.noise_w / _serving_power_w(cfg, r_s, los)
    np.testing.assert_allclose(got, stats.gamma.cdf(x, a=m, scale=1.0 / m), rtol=1e-10, atol=1e-14)


def _laplace(w: float, cfg: ReqibaConfig, r_s: float, m_los: float, m_nlos: float) -> float:
    """L_{I + sigma^2}(w) by scipy's adaptive quadrature of the PGFL exponent (independent of the module)."""
    dg = cfg.height_difference_m
    u, v = channel.ring_radii(math.atan2(dg, r_s), dg, cfg.beamwidth_rad)
    hi = min(float(v), cfg.area_m / 2)
    lam = cfg.bs_density_per_km2 / 1e6
    eta = 16 * math.pi / cfg.beamwidth_rad**2

    def integrand(r: float) -> float:
        p = float(los_probability(r, cfg))
        total = 0.0
        for is_los, share, m in ((True, p, m_los), (False, 1 - p, m_nlos)):
            g = eta * float(channel.omni_power_w(r, is_los, cfg))
            total += share * (1 - (1 + w * g / m) ** -m)
        return total * lam * cfg.beamwidth_rad * r

    points = [*los_breakpoints_m(cfg, hi), *(dg * math.sqrt(1 - s * s) / s for s in (0.25, 0.5, 0.75))]
    points = [x for x in points if float(u) < x < hi]
    value, _ = integrate.quad(integrand, float(u), hi, points=points, limit=2000, epsabs=1e-13, epsrel=1e-12)
    return math.exp(-value - w * cfg.noise_w)


@pytest.mark.parametrize(("height", "r_s"), [(100.0, 150.0), (200.0, 600.0), (20.0, 300.0)])
def test_rayleigh_cdf_matches_an_independent_integral(height: float, r_s: float) -> None:
    """m = 1 everywhere: F(y) = 1 - L_{I + sigma^2}(y / S)."""
    cfg = ReqibaConfig(uav_height_m=height)
    y_db = np.array([-10.0, 0.0, 10.0, 20.0])
    got = sinr_cdf(y_db, cfg, serving_distance_m=r_s, serving_los=True, m_los=1, m_nlos=1)
    s = _serving_power_w(cfg, r_s, True)
    want = [1 - _laplace(10 ** (y / 10) / s, cfg, r_s, 1.0, 1.0) for y in y_db]
    np.testing.assert_allclose(got, want, atol=1e-7)


def test_m2_cdf_matches_a_numerical_derivative() -> None:
    """m_s = 2: F(y) = 1 - L(w) + w L'(w), w = 2 y / S, L' by central differences of the independent integral."""
    cfg = ReqibaConfig(uav_height_m=100.0)
    r_s = 150.0
    y_db = np.array([-5.0, 5.0, 15.0])
    got = sinr_cdf(y_db, cfg, serving_distance_m=r_s, serving_los=False, m_los=3, m_nlos=2)
    s = _serving_power_w(cfg, r_s, False)
    want = []
    for y in y_db:
        w = 2 * 10 ** (y / 10) / s
        h = 1e-4 * w
        slope = (_laplace(w + h, cfg, r_s, 3.0, 2.0) - _laplace(w - h, cfg, r_s, 3.0, 2.0)) / (2 * h)
        want.append(1 - _laplace(w, cfg, r_s, 3.0, 2.0) + w * slope)
    np.testing.assert_allclose(got, want, atol=1e-6)


def test_quadrature_is_accurate_to_1e_4() -> None:
    """The default rule against a much finer one: within 1e-6 in probability (target 1e-4)."""
    worst = 0.0
    for height in (20.0, 100.0, 200.0):
        cfg = ReqibaConfig(uav_height_m=height)
        for r_s in (0.0, 150.0, 600.0):
            for los in (True, False):
                for m_los, m_nlos in ((10, 1), (2, 3)) if los else ((10, 1),):
                    kw = {"serving_distance_m": r_s, "serving_los": los, "m_los": m_los, "m_nlos": m_nlos}
                    coarse = sinr_cdf(THRESHOLDS_DB, cfg, **kw)
                    fine = sinr_cdf(THRESHOLDS_DB, cfg, **kw, quadrature=FINE)
                    worst = max(worst, float(np.abs(coarse - fine).max()))
    assert worst < 1e-6


def test_cdf_shape_range_and_monotonicity() -> None:
    cfg = ReqibaConfig(uav_height_m=50.0)
    y = np.linspace(-30, 50, 24).reshape(4, 6)
    f = sinr_cdf(y, cfg, serving_distance_m=300.0, serving_los=True)
    assert f.shape == (4, 6) and np.all((f >= 0) & (f <= 1))
    assert np.all(np.diff(f.ravel()) >= -1e-12)
    np.testing.assert_allclose(
        coverage_probability(y, cfg, serving_distance_m=300.0, serving_los=True), 1 - f, rtol=0, atol=0
    )
    # conditioning the interferers beyond the serving distance can only help
    beyond = sinr_cdf(y, cfg, serving_distance_m=300.0, serving_los=True, min_interferer_distance_m=300.0)
    assert np.all(beyond <= f + 1e-12) and np.any(beyond < f - 1e-3)


def test_cdf_input_errors() -> None:
    cfg = ReqibaConfig()
    kw = {"serving_distance_m": 100.0, "serving_los": True}
    with pytest.raises(ReqibaValueError, match=r"m_los=2.5 is invalid: the analytic CDF needs an integer"):
        sinr_cdf(0.0, cfg, **kw, m_los=2.5)
    with pytest.raises(ReqibaValueError, match="m_nlos=0 is invalid"):
        sinr_cdf(0.0, cfg, **kw, m_nlos=0)
    with pytest.raises(ReqibaValueError, match="m_los=True is invalid"):
        sinr_cdf(0.0, cfg, **kw, m_los=True)
    with pytest.raises(ReqibaValueError, match="threshold_db="):
        sinr_cdf([0.0, float("nan")], cfg, **kw)
    with pytest.raises(ReqibaValueError, match="serving_distance_m=-1.0 is invalid"):
        sinr_cdf(0.0, cfg, serving_distance_m=-1.0, serving_los=True)
    with pytest.raises(ReqibaValueError, match="serving_los=1 is invalid"):
        sinr_cdf(0.0, cfg, serving_distance_m=1.0, serving_los=1)  # type: ignore[arg-type]
    with pytest.raises(ReqibaValueError, match="max_radius_m=0.0 is invalid"):
        sinr_cdf(0.0, cfg, **kw, max_radius_m=0.0)
    with pytest.raises(ReqibaValueError, match="Quadrature nodes_per_panel=0 is invalid"):
        Quadrature(nodes_per_panel=0)
    with pytest.raises(ReqibaValueError, match="Quadrature max_panel_m=nan is invalid"):
        Quadrature(max_panel_m=float("nan"))
    with pytest.raises(ReqibaValueError, match="serving_distance_m=-2.0 is invalid"):
        sample_sinr(cfg, serving_distance_m=-2.0, serving_los=True, n_draws=5, rng=np.random.default_rng(0))
    with pytest.raises(ReqibaValueError, match="n_draws=0 is invalid"):
        sample_sinr(cfg, **kw, n_draws=0, rng=np.random.default_rng(0))
    with pytest.raises(ReqibaValueError, match="m_nlos=-1.0 is invalid"):
        sample_sinr(cfg, **kw, n_draws=5, rng=np.random.default_rng(0), m_nlos=-1.0)


# ------------------------------------------------------------------------------------------ Monte Carlo
def _grid_gap(heights, distances, shapes, draws: int, seed: int, **config) -> float:
    worst = 0.0
    for i, height in enumerate(heights):
        cfg = ReqibaConfig(uav_height_m=height, **config)
        for j, r_s in enumerate(distances):
            for los in (True, False):
                for k, (m_los, m_nlos) in enumerate(shapes):
                    kw = {"serving_distance_m": r_s, "serving_los": los, "m_los": m_los, "m_nlos": m_nlos}
                    rng = np.random.default_rng([seed, i, j, int(los), k])
                    mc = empirical_cdf(sample_sinr(cfg, **kw, n_draws=draws, rng=rng), THRESHOLDS_DB)
                    worst = max(worst, float(np.abs(sinr_cdf(THRESHOLDS_DB, cfg, **kw) - mc).max()))
    return worst


def test_analytic_cdf_matches_monte_carlo() -> None:
    """4e4 draws per case, heights 20/100/200 m x 150/600 m x LoS/NLoS x (m_LoS, m_NLoS): within 0.015."""
    gap = _grid_gap((20.0, 100.0, 200.0), (150.0, 600.0), ((1, 1), (2, 2), (10, 1)), 40_000, seed=21)
    assert gap < 0.015


@pytest.mark.slow
@pytest.mark.parametrize("beamwidth", [30.0, 45.0, 90.0])
def test_analytic_cdf_matches_monte_carlo_widely(beamwidth: float) -> None:
    """2e5 draws per case, more heights, distances, shapes and beamwidths: within 0.01 (SE <= 0.0011)."""
    gap = _grid_gap(
        (20.0, 35.0, 50.0, 100.0, 150.0, 300.0),
        (0.0, 50.0, 150.0, 600.0, 1500.0),
        ((1, 1), (10, 1), (3, 5)),
        200_000,
        seed=22,
        beamwidth_deg=beamwidth,
    )
    assert gap < 0.01


def test_monte_carlo_interferers_use_the_env_sector() -> None:
    """Without noise and with the disc inside the sector's inner radius, nothing interferes: SINR = S H / sigma^2."""
    cfg = ReqibaConfig()
    sinr = sample_sinr(
        cfg, serving_distance_m=600.0, serving_los=True, n_draws=2000, rng=np.random.default_rng(0), max_radius_m=120.0
    )
    base = _serving_power_w(cfg, 600.0, True) / cfg.noise_w
    gains = sinr / base
    assert gains.mean() == pytest.approx(1.0, abs=0.02) and gains.var() == pytest.approx(0.1, rel=0.15)


# ------------------------------------------------------------------------------------------ closest BS
def _closest_bs_monte_carlo(cfg: ReqibaConfig, draws: int, rng: np.random.Generator) -> np.ndarray:
    """The whole disc of BSs (no shortcut), the closest one serving; SINRs (linear)."""
    radius = cfg.area_m / 2
    lam = cfg.bs_density_per_km2 / 1e6
    counts = np.maximum(rng.poisson(lam * math.pi * radius**2, size=draws), 1)
    k = int(counts.max())
    real = np.arange(k) < counts[:, None]
    r = np.where(real, radius * np.sqrt(rng.random((draws, k))), np.inf)
    bearing = rng.uniform(-math.pi, math.pi, size=(draws, k))
    los = rng.random((draws, k)) < los_probability(np.where(real, r, 0.0), cfg)
    m = np.where(los, cfg.nakagami_m_los, cfg.nakagami_m_nlos)
    power = np.where(real, channel.omni_power_w(np.where(real, r, 1.0), los, cfg) * rng.gamma(m, 1 / m), 0.0)
    serving = np.argmin(r, axis=1)
    lit = channel.illuminated_mask(serving, r, bearing, cfg.height_difference_m, cfg.beamwidth_rad) & real
    rows = np.arange(draws)
    return channel.directional_sinr(power[rows, serving], (lit * power).sum(axis=1), cfg)


SLOW = pytest.mark.slow


@pytest.mark.parametrize("height", [pytest.param(20.0, marks=SLOW), 100.0, pytest.param(200.0, marks=SLOW)])
def test_closest_bs_coverage_matches_monte_carlo(height: float) -> None:
    cfg = ReqibaConfig(uav_height_m=height)
    y_db = np.array([-10.0, 0.0, 10.0])
    analytic = closest_bs_coverage(y_db, cfg, nodes_per_panel=4, max_panel_m=50.0, null_levels=6)
    mc = 1 - empirical_cdf(_closest_bs_monte_carlo(cfg, 20_000, np.random.default_rng(5)), y_db)
    np.testing.assert_allclose(analytic, mc, atol=0.015)
