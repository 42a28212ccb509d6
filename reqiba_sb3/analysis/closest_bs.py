"""Coverage probability of closest-BS association, from the Appendix's conditional CDF (ours).

The Appendix gives the SINR CDF for a serving BS at a given distance and channel type. For the
closest BS of the Poisson process of intensity lambda, the serving distance has the nearest-neighbour
density ``f(r) = 2 pi lambda r exp(-lambda pi r^2)``, its link is LoS with probability
:func:`~reqiba_sb3.analysis.los.los_probability`, and, given the closest BS at r, the other BSs are a
Poisson process beyond r (``min_interferer_distance_m = r``). So

    P_cov(y) = int f(r) [P_los(r) (1 - F(y | r, LoS)) + (1 - P_los(r)) (1 - F(y | r, NLoS))] dr.

The averaging and the conditioning are ours (the paper gives only the conditional CDF).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.analysis.los import los_probability
from reqiba_sb3.analysis.sinr_cdf import Quadrature, sinr_cdf
from reqiba_sb3.config import ReqibaConfig

FloatArray = NDArray[np.float64]

#: The serving-distance integral stops where the nearest-neighbour tail is below this.
_TAIL = 1e-7


def closest_bs_coverage(
    threshold_db: ArrayLike,
    config: ReqibaConfig,
    *,
    m_los: int = 10,
    m_nlos: int = 1,
    max_radius_m: float | None = None,
    nodes_per_panel: int = 6,
    max_panel_m: float = 25.0,
    null_levels: int = 8,
) -> FloatArray:
    """``P(SINR >= y)`` when the UAV is served by its closest BS (see the module docstring).

    The serving-distance integral is a composite Gauss-Legendre rule (:class:`Quadrature`) on
    ``[0, r_max]`` (``exp(-lambda pi r_max^2) = 1e-7``), panels split at the LoS jumps and at the two
    distances where the ring sector's formula changes, at most ``max_panel_m`` long, and graded
    towards the nulls of the BS array (where the serving power, hence the coverage, drops to 0).

    :param threshold_db: SINR thresholds y (dB), finite, any shape.
    :param config: the scenario.
    :param m_los: Nakagami shape of LoS links (integer, as in :func:`sinr_cdf`).
    :param m_nlos: Nakagami shape of NLoS links.
    :param max_radius_m: interferers within this distance of the UAV (default ``config.area_m / 2``).
    :param nodes_per_panel: Gauss-Legendre nodes per panel of the serving-distance integral.
    :param max_panel_m: longest panel (m).
    :param null_levels: halvings of the panels towards each null of the BS array.
    :return: the coverage probability at every threshold, the shape of ``threshold_db``.
    """
    lam = config.bs_density_per_km2 / 1e6
    r_max = math.sqrt(-math.log(_TAIL) / (lam * math.pi))
    dg, half = abs(config.height_difference_m), config.beamwidth_rad / 2.0
    kinks = [dg / math.tan(half), dg / math.tan(math.pi / 2.0 - half)] if dg > 0 else []
    rule = Quadrature(nodes_per_panel=nodes_per_panel, max_panel_m=max_panel_m, null_levels=null_levels)
    r, wts = rule.nodes(0.0, r_max, config, extra_edges_m=kinks)
    weight = wts * 2.0 * math.pi * lam * r * np.exp(-lam * math.pi * r * r)
    p_los = los_probability(r, config)
    y = np.asarray(threshold_db, dtype=np.float64)
    covered = np.zeros(y.shape)
    for r_s, w_r, p in zip(r, weight, p_los, strict=True):
        for los, share in ((True, p), (False, 1.0 - p)):
            if share > 0.0:
                cdf = sinr_cdf(
                    y,
                    config,
                    serving_distance_m=float(r_s),
                    serving_los=los,
                    m_los=m_los,
                    m_nlos=m_nlos,
                    max_radius_m=max_radius_m,
                    min_interferer_distance_m=float(r_s),
                )
                covered += w_r * share * (1.0 - cdf)
    return covered
