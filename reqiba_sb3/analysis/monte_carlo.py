"""Monte Carlo of the Appendix's model: the check of :func:`~reqiba_sb3.analysis.sinr_cdf.sinr_cdf`.

The same model as the analytic CDF, simulated with the env's channel functions: a Poisson process
of the config's BS density in the disc of radius ``max_radius_m`` about the UAV, the interferers
being the points the env's :func:`~reqiba_sb3.envs.channel.illuminated_mask` puts in the sector W
of the serving BS, each LoS with probability
:func:`~reqiba_sb3.analysis.los.los_probability` (independently), every power faded by an
independent Gamma(m, 1/m) gain, and the SINR of :func:`~reqiba_sb3.envs.channel.directional_sinr`.

Only the part of the disc within ``omega`` of the serving bearing is simulated (twice the beam's
half-width, so the angular test of the mask still rejects points): the restriction of a Poisson
process to a region is the Poisson process of that region, so nothing is approximated.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.analysis.los import los_probability
from reqiba_sb3.common.errors import ReqibaValueError, shorten
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import channel

FloatArray = NDArray[np.float64]

#: Most simulated BS slots per block of draws (bounds the memory of one block).
_BLOCK_ENTRIES = 2_000_000


def sample_sinr(
    config: ReqibaConfig,
    *,
    serving_distance_m: float,
    serving_los: bool,
    n_draws: int,
    rng: np.random.Generator,
    m_los: float = 10.0,
    m_nlos: float = 1.0,
    max_radius_m: float | None = None,
    min_interferer_distance_m: float = 0.0,
) -> FloatArray:
    """Independent draws of the directional SINR of the Appendix's model (linear).

    :param config: the scenario (channel, antenna, BS density, buildings, heights, noise).
    :param serving_distance_m: horizontal distance of the serving BS (m), >= 0.
    :param serving_los: True if the serving link is LoS.
    :param n_draws: number of independent draws, >= 1.
    :param rng: the generator.
    :param m_los: Nakagami shape of LoS links, > 0 (any real).
    :param m_nlos: Nakagami shape of NLoS links, > 0.
    :param max_radius_m: radius of the disc of BSs about the UAV (m); default ``config.area_m / 2``.
    :param min_interferer_distance_m: no BS closer than this (m) (closest-BS serving: ``serving_distance_m``).
    :return: the SINR of every draw, shape (n_draws,).
    """
    if isinstance(n_draws, bool) or not isinstance(n_draws, int | np.integer) or n_draws < 1:
        raise ReqibaValueError(f"n_draws={shorten(n_draws)} is invalid: allowed an integer >= 1")
    for name, m in (("m_los", m_los), ("m_nlos", m_nlos)):
        if not (isinstance(m, int | float | np.integer | np.floating) and math.isfinite(m) and m > 0):
            raise ReqibaValueError(f"{name}={shorten(m)} is invalid: allowed a finite Nakagami shape > 0")
    if not (math.isfinite(serving_distance_m) and serving_distance_m >= 0):
        raise ReqibaValueError(
            f"serving_distance_m={shorten(serving_distance_m)} is invalid: allowed a finite distance >= 0 m"
        )
    radius = config.area_m / 2.0 if max_radius_m is None else float(max_radius_m)
    r_min = float(min_interferer_distance_m)
    if not (math.isfinite(radius) and 0 <= r_min < radius):
        raise ReqibaValueError(
            f"max_radius_m={max_radius_m!r}, min_interferer_distance_m={min_interferer_distance_m!r} are "
            "invalid: allowed 0 <= min_interferer_distance_m < max_radius_m < inf"
        )
    half_angle = min(math.pi, config.beamwidth_rad)
    mean = config.bs_density_per_km2 / 1e6 * half_angle * (radius**2 - r_min**2)
    slots = int(mean + 10.0 * math.sqrt(mean) + 10)
    block = max(1, _BLOCK_ENTRIES // slots)
    out = [
        _block(config, serving_distance_m, bool(serving_los), min(block, n_draws - start), rng, m_los, m_nlos,
               radius, r_min, half_angle, mean)
        for start in range(0, int(n_draws), block)
    ]  # fmt: skip
    return np.concatenate(out)


def _block(
    config: ReqibaConfig,
    r_s: float,
    serving_los: bool,
    draws: int,
    rng: np.random.Generator,
    m_los: float,
    m_nlos: float,
    radius: float,
    r_min: float,
    half_angle: float,
    mean: float,
) -> FloatArray:
    counts = rng.poisson(mean, size=draws)
    k = max(int(counts.max(initial=0)), 1)
    real = np.arange(k) < counts[:, None]
    r = np.sqrt(r_min**2 + rng.random((draws, k)) * (radius**2 - r_min**2))  # uniform in the annulus sector
    bearing = rng.uniform(-half_angle, half_angle, size=(draws, k))
    # column 0: the serving BS, at bearing 0
    horizontal = np.concatenate([np.full((draws, 1), float(r_s)), r], axis=1)
    bearings = np.concatenate([np.zeros((draws, 1)), bearing], axis=1)
    lit = channel.illuminated_mask(
        np.zeros(draws, dtype=np.intp), horizontal, bearings, config.height_difference_m, config.beamwidth_rad
    )[:, 1:]
    # Only the interferers need a channel type and a gain (the thinning is independent per point).
    row, col = np.nonzero(lit & real)
    r_lit = r[row, col]
    los = rng.random(r_lit.shape) < los_probability(r_lit, config)
    m = np.where(los, m_los, m_nlos)
    power = channel.omni_power_w(r_lit, los, config) * rng.gamma(m, 1.0 / m)
    interference = np.bincount(row, weights=power, minlength=draws)
    m_s = m_los if serving_los else m_nlos
    serving = channel.omni_power_w(r_s, serving_los, config) * rng.gamma(m_s, 1.0 / m_s, size=draws)
    return channel.directional_sinr(serving, interference, config)


def empirical_cdf(sinr: ArrayLike, thresholds_db: ArrayLike) -> FloatArray:
    """Fraction of the SINRs (linear) below each threshold (dB), shape of ``thresholds_db`` (1-D).

    :param sinr: SINR samples (linear), 1-D.
    :param thresholds_db: thresholds (dB), 1-D.
    """
    with np.errstate(divide="ignore"):
        db = 10.0 * np.log10(np.asarray(sinr, dtype=np.float64))
    return (db[:, None] < np.asarray(thresholds_db, dtype=np.float64)[None, :]).mean(axis=0)
