"""The closed-form ITU-R P.1410 line-of-sight probability used by the paper's Appendix.

The Appendix thins the BS process with a LoS probability function, ``lambda_L(x) = P_los(x) lambda``,
and leaves the choice of function open ("any of these may be applied"). The choice here is ours: the
closed form of Recommendation ITU-R P.1410 for the same building parameters as the env's grid
(Section III: built-up ratio delta, beta buildings per km^2, Rayleigh height scale kappa), the
function of the authors' earlier work (Galkin et al. 2019, Eq. (2)). Over a horizontal distance r
the ray crosses ``k = floor(r * sqrt(delta * beta) / 1000)`` buildings (r in m, beta per km^2); the
i-th (i = 0..k-1) is crossed where the ray's height is ``h_i = h_a - (i + 1/2) (h_a - h_b) / k``,
and it is lower than that with probability ``1 - exp(-h_i^2 / (2 kappa^2))``:

    P_los(r) = prod_{i=0}^{k-1} [1 - exp(-h_i^2 / (2 kappa^2))]        (1 when k = 0)

with ``h_a, h_b`` the BS and UAV heights (the product is symmetric in them). It treats every
building independently; the env's grid blocks links through the same buildings, so nearby links are
correlated there (``docs/results/sinr_cdf.md`` measures the gap between the two).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.common.errors import ReqibaValueError, shorten
from reqiba_sb3.config import ReqibaConfig

FloatArray = NDArray[np.float64]


def buildings_crossed(horizontal_m: ArrayLike, config: ReqibaConfig) -> NDArray[np.int64]:
    """ITU-R P.1410's number of buildings a ray crosses, ``floor(r sqrt(delta beta) / 1000)``.

    :param horizontal_m: horizontal BS-UAV distances r (m), >= 0.
    :param config: supplies ``building_coverage`` (delta) and ``building_density_per_km2`` (beta).
    """
    r = _checked_distances(horizontal_m)
    return np.floor(r * _crossings_per_m(config)).astype(np.int64)


def los_breakpoints_m(config: ReqibaConfig, max_distance_m: float) -> FloatArray:
    """The distances in (0, max_distance_m) where :func:`los_probability` jumps (one more building), (m).

    :param config: the building parameters.
    :param max_distance_m: largest distance of interest (m).
    """
    step = 1.0 / _crossings_per_m(config)
    return step * np.arange(1, math.ceil(max_distance_m / step), dtype=np.float64)


def los_probability(horizontal_m: ArrayLike, config: ReqibaConfig) -> FloatArray:
    """ITU-R P.1410 closed-form probability that a BS at horizontal distance r has LoS to the UAV.

    Uses the config's ``building_coverage``, ``building_density_per_km2``,
    ``building_height_scale_m``, ``bs_height_m`` and ``uav_height_m`` (see the module docstring for
    the formula; the choice of this function for the Appendix is ours).

    :param horizontal_m: horizontal BS-UAV distances r (m), finite and >= 0, any shape.
    :param config: the scenario configuration.
    :return: P_los(r) in [0, 1], the shape of ``horizontal_m``.
    """
    k = buildings_crossed(horizontal_m, config)
    kappa = config.building_height_scale_m
    if kappa == 0.0 or k.size == 0 or int(k.max()) == 0:
        return np.ones(k.shape)
    h_a, h_b = config.bs_height_m, config.uav_height_m
    counts = np.arange(int(k.max()) + 1)  # a table over k = 0..max, then looked up
    i = counts[1:] - 1  # building index 0..max-1
    h = h_a - (i[None, :] + 0.5) * (h_a - h_b) / np.maximum(counts, 1)[:, None]  # (k, building)
    with np.errstate(divide="ignore"):  # h = 0 only past the k-th building, where it is not used
        log_lower = np.log1p(-np.exp(-(h * h) / (2.0 * kappa * kappa)))
    table = np.exp(np.where(i[None, :] < counts[:, None], log_lower, 0.0).sum(axis=1))
    return table[k]


def _crossings_per_m(config: ReqibaConfig) -> float:
    return math.sqrt(config.building_coverage * config.building_density_per_km2) / 1000.0


def _checked_distances(horizontal_m: ArrayLike) -> FloatArray:
    r = np.asarray(horizontal_m, dtype=np.float64)
    bad = ~(np.isfinite(r) & (r >= 0))
    if np.any(bad):
        raise ReqibaValueError(
            f"horizontal_m={shorten(r[bad][:10].tolist())} is invalid: allowed finite distances >= 0 m"
        )
    return r
