"""The paper's Appendix: the CDF of the instantaneous directional SINR under Nakagami-m fading.

Model (the paper's Appendix, with the env's channel of Section III). The UAV points its antenna at
a serving BS at horizontal distance ``r_s`` with channel type z (LoS or NLoS). The serving power
``S = eta * p(r_s, z)`` (:func:`reqiba_sb3.envs.channel.omni_power_w` times the main-lobe gain
eta) is faded by ``H ~ Gamma(m_z, 1/m_z)`` (unit mean). The interferers are a Poisson process of
the config's BS density over the ring sector W illuminated by the beam (the same geometry as the
env: :func:`reqiba_sb3.envs.channel.ring_radii`, angular width omega), LoS with probability
:func:`~reqiba_sb3.analysis.los.los_probability` (``lambda_L(x) = P_los(x) lambda``,
``lambda_N = (1 - P_los) lambda``), each faded by an independent Gamma(m_j, 1/m_j) gain of its type.
Then, with ``X = I + sigma^2`` and ``w = m_z y / S``, steps (a)-(e) of the Appendix give

    F(y) = P(H S / X < y) = 1 - sum_{k=0}^{m_z-1} (-w)^k / k! * d^k/dw^k [L_IL(w) L_IN(w) exp(-w sigma^2)]

(the Appendix writes ``w = y / S`` for a gain of mean m; the gains here have unit mean, as in the
env, hence the factor m_z), and the probability generating functional of the PPP gives
``L_Ij(w) = exp(psi_j(w))``, ``psi_j(w) = -int_W (1 - (1 + w g_j(x) / m_j)^(-m_j)) lambda_j(x) dx``
with ``g_j(x) = eta p(|x|, j)``.

Derivatives in closed form. ``psi_j`` is differentiated under the integral:
``psi_j^(n)(w) = (-1)^n (m_j)_n / m_j^n int g^n (1 + w g / m_j)^(-m_j-n) lambda_j dx`` (rising
factorial ``(m)_n``), and ``psi_sigma(w) = -w sigma^2``. Each factor ``exp(psi)`` is differentiated
by Faa di Bruno's formula in its recursive form ``f^(k+1) = sum_i C(k, i) psi^(i+1) f^(k-i)``, and the
three factors are combined by the general Leibniz rule (the Appendix's step (e)). Both are computed
on the scaled quantities ``q_k = (-w)^k f^(k) / (k! f)``, which are all >= 0 (no cancellation): the
Leibniz rule becomes a plain Cauchy product ``Q_k = sum_{a+b+c=k} qL_a qN_b qsigma_c`` and
``F = 1 - exp(psi_L + psi_N + psi_sigma) sum_k Q_k`` (evaluated in logarithms).

Quadrature (the only approximation). The integrals over W are radial (W is a ring sector about the
UAV, the integrands depend on the distance only): ``int_W f dx = omega int_u^v f(r) r dr``, by
composite Gauss-Legendre (:class:`Quadrature`: 8 nodes per panel, panels split at every jump of
the LoS probability, at most ``min(50 m, 0.5 (r + |dgamma| + 1 m))`` long, and halving 12 times
towards every null of the BS array pattern, where a strong interferer's power drops to 0 over a
short distance). A test checks it against a rule with 3x the nodes, 5x shorter panels and 30 halvings:
they agree within 1e-6 in probability (the target is 1e-4).

Whose: the formula is the paper's (Appendix); the default shapes m_LoS = 10, m_NLoS = 1 are the
authors' published code's; the truncation of W to the disc of radius ``max_radius_m`` about the UAV
(default half the area side: the distance from the centre of the env's square to its edges), the optional
``min_interferer_distance_m`` (for closest-BS serving) and the choice of the ITU-R P.1410 LoS
function are ours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import logsumexp

from reqiba_sb3.analysis.los import los_breakpoints_m, los_probability
from reqiba_sb3.common.errors import ReqibaValueError, shorten
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import channel

FloatArray = NDArray[np.float64]

#: Largest Nakagami shape accepted by the analytic CDF (the finite sum has m terms).
MAX_SHAPE = 100
#: Thresholds evaluated together (bounds the (thresholds x nodes) arrays).
_THRESHOLD_BLOCK = 256


@dataclass(frozen=True)
class Quadrature:
    """Composite Gauss-Legendre rule of the radial integrals over W (ours).

    :param nodes_per_panel: Gauss-Legendre nodes per panel.
    :param max_panel_m: longest panel (m).
    :param relative_panel: near the UAV a panel starting at r is at most
        ``relative_panel * (r + |dgamma| + 1 m)`` long (the channel varies on the scale of the
        3-D distance there).
    :param null_levels: panels shrink geometrically (halving, this many times) towards every null
        of the BS array pattern mu (``sin phi = 2k / N_t``), where the power of a strong interferer
        drops to 0 over a short distance.
    """

    nodes_per_panel: int = 8
    max_panel_m: float = 50.0
    relative_panel: float = 0.5
    null_levels: int = 12

    def __post_init__(self) -> None:
        for name, low in (("nodes_per_panel", 1), ("null_levels", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
                raise ReqibaValueError(f"Quadrature {name}={shorten(value)} is invalid: allowed an integer >= {low}")
        for name in ("max_panel_m", "relative_panel"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ReqibaValueError(f"Quadrature {name}={shorten(value)} is invalid: allowed a finite number > 0")

    def nodes(
        self, lo_m: float, hi_m: float, config: ReqibaConfig, extra_edges_m: ArrayLike = ()
    ) -> tuple[FloatArray, FloatArray]:
        """Nodes r (m) and weights (m) of ``int_lo^hi f(r) dr``.

        :param lo_m: lower limit (m), >= 0.
        :param hi_m: upper limit (m), finite.
        :param config: the building parameters (LoS jumps), heights and BS array (nulls).
        :param extra_edges_m: more distances where a panel must end (m).
        """
        if not hi_m > lo_m:
            return np.zeros(0), np.zeros(0)
        c = abs(config.height_difference_m) + 1.0
        ratio = max(self.max_panel_m / (self.relative_panel * (lo_m + c)), 1.0)
        graded = (lo_m + c) * (1.0 + self.relative_panel) ** np.arange(
            math.ceil(math.log(ratio) / math.log1p(self.relative_panel)) + 1
        ) - c
        uniform = lo_m + self.max_panel_m * np.arange(math.ceil((hi_m - lo_m) / self.max_panel_m) + 1)
        nulls = array_null_distances_m(config)
        offsets = self.max_panel_m * 0.5 ** np.arange(self.null_levels + 1)
        near_nulls = (nulls[:, None] + np.concatenate([-offsets, offsets])[None, :]).ravel()
        edges = np.concatenate(
            [graded, uniform, near_nulls, nulls, los_breakpoints_m(config, hi_m), np.ravel(extra_edges_m), [lo_m, hi_m]]
        )
        edges = np.unique(edges[(edges >= lo_m) & (edges <= hi_m)])
        x, wts = np.polynomial.legendre.leggauss(self.nodes_per_panel)
        half = 0.5 * np.diff(edges)[:, None]
        mid = 0.5 * (edges[1:] + edges[:-1])[:, None]
        return (mid + half * x).ravel(), (half * wts).ravel()


def array_null_distances_m(config: ReqibaConfig) -> FloatArray:
    """Horizontal distances (m) where the BS array gain mu is 0 (``sin phi = 2k / N_t``, k >= 1)."""
    sin_null = 2.0 * np.arange(1, config.bs_antenna_elements // 2 + 1) / config.bs_antenna_elements
    return abs(config.height_difference_m) * np.sqrt(1.0 - sin_null**2) / sin_null


def sinr_cdf(
    threshold_db: ArrayLike,
    config: ReqibaConfig,
    *,
    serving_distance_m: float,
    serving_los: bool,
    m_los: int = 10,
    m_nlos: int = 1,
    max_radius_m: float | None = None,
    min_interferer_distance_m: float = 0.0,
    quadrature: Quadrature | None = None,
) -> FloatArray:
    """``P(SINR < y)`` of the Appendix for a serving BS at a given distance and channel type.

    :param threshold_db: SINR thresholds y (dB), finite, any shape.
    :param config: the scenario (channel, antenna, BS density, buildings, heights, noise).
    :param serving_distance_m: horizontal distance r_s of the serving BS (m), >= 0.
    :param serving_los: True if the serving link is LoS (its fading shape is then ``m_los``).
    :param m_los: Nakagami shape of LoS links, an integer in 1..:data:`MAX_SHAPE` (10: the authors'
        published code).
    :param m_nlos: Nakagami shape of NLoS links, an integer in 1..:data:`MAX_SHAPE` (1: the
        authors' published code).
    :param max_radius_m: interferers lie within this horizontal distance of the UAV (m), > 0;
        default ``config.area_m / 2`` (ours).
    :param min_interferer_distance_m: and beyond this one (m), >= 0; 0 (default) is the Appendix's
        PPP, ``serving_distance_m`` conditions on the serving BS being the closest (ours).
    :param quadrature: the radial rule (default :class:`Quadrature`).
    :return: the CDF at every threshold, the shape of ``threshold_db``, in [0, 1].
    """
    y_db = np.asarray(threshold_db, dtype=np.float64)
    if not np.all(np.isfinite(y_db)):
        raise ReqibaValueError(f"threshold_db={shorten(y_db.tolist())} is invalid: allowed finite values (dB)")
    m_l, m_n = _shape("m_los", m_los), _shape("m_nlos", m_nlos)
    r_s = _distance("serving_distance_m", serving_distance_m)
    r_min = _distance("min_interferer_distance_m", min_interferer_distance_m)
    radius = config.area_m / 2.0 if max_radius_m is None else _distance("max_radius_m", max_radius_m)
    if radius <= 0:
        raise ReqibaValueError(f"max_radius_m={max_radius_m!r} is invalid: allowed a finite distance > 0 m")
    if not isinstance(serving_los, bool | np.bool_):
        raise ReqibaValueError(f"serving_los={serving_los!r} is invalid: allowed True (LoS) or False (NLoS)")
    rule = Quadrature() if quadrature is None else quadrature

    dg = config.height_difference_m
    eta = channel.uav_antenna_gain(config.beamwidth_rad)
    u, v = channel.ring_radii(channel.elevation_rad(r_s, dg), dg, config.beamwidth_rad)
    r, wts = rule.nodes(max(float(u), r_min), min(float(v), radius), config)
    p_los = los_probability(r, config)
    area = config.beamwidth_rad * r * wts * (config.bs_density_per_km2 / 1e6)  # lambda dx, per node
    # (gain eta * p of each type, expected BSs of that type per node, shape m) of the interferers
    types = (
        (eta * channel.omni_power_w(r, True, config), area * p_los, m_l),
        (eta * channel.omni_power_w(r, False, config), area * (1.0 - p_los), m_n),
    )
    serving = float(eta * channel.omni_power_w(r_s, bool(serving_los), config))
    m_s = m_l if serving_los else m_n
    flat = y_db.ravel()
    out = np.ones(flat.shape)
    if serving > 0.0:
        for start in range(0, flat.size, _THRESHOLD_BLOCK):
            block = slice(start, start + _THRESHOLD_BLOCK)
            w = m_s * 10.0 ** (flat[block] / 10.0) / serving
            out[block] = _cdf(w, m_s, types, config.noise_w)
    return out.reshape(y_db.shape)


def coverage_probability(threshold_db: ArrayLike, config: ReqibaConfig, **kwargs: Any) -> FloatArray:
    """``P(SINR >= y) = 1 - sinr_cdf(threshold_db, config, **kwargs)`` (same arguments as :func:`sinr_cdf`)."""
    return 1.0 - sinr_cdf(threshold_db, config, **kwargs)


def _cdf(w: FloatArray, m_s: int, types: tuple, noise_w: float) -> FloatArray:
    """``F`` at the Laplace variables ``w`` (Y,) of the serving shape ``m_s``; ``types`` as in :func:`sinr_cdf`."""
    order = m_s - 1  # derivatives needed: 0..m_s-1
    psi = -w * noise_w
    b_noise = np.zeros((w.size, order))
    if order:
        b_noise[:, 0] = w * noise_w
    factors = [b_noise]
    for gain, density, m in types:
        x = w[:, None] * gain[None, :]  # w g at every node, (Y, Q)
        log1p_x = np.log1p(x / m)
        psi = psi + np.expm1(-m * log1p_x) @ density
        b = np.empty((w.size, order))
        # b_n = (-w)^n psi^(n) / (n-1)! = (m)_n / (m^n (n-1)!) int (wg)^n (1 + wg/m)^(-m-n) lambda dx; the
        # integrand t_n = t_{n-1} * z (m+n-1) / (m (n-1)), z = x / (1 + x/m) <= m (no overflow)
        if order:
            t = x * np.exp(-(m + 1.0) * log1p_x)
            z = x / (1.0 + x / m)
            b[:, 0] = t @ density
            for n in range(2, order + 1):
                t = t * z * ((m + n - 1.0) / (m * (n - 1.0)))
                b[:, n - 1] = t @ density
        factors.append(b)
    # One scale c per threshold with b_n <= c^n for every factor: the scaled q_k stay <= 1.
    powers = np.arange(1, order + 1)
    with np.errstate(divide="ignore"):
        log_scale: FloatArray = np.max([(np.log(b) / powers).max(axis=1, initial=-np.inf) for b in factors], axis=0)
    log_scale = np.where(np.isfinite(log_scale), log_scale, 0.0)
    scale_n = np.exp(-log_scale[:, None] * powers)
    total = _scaled_derivatives(factors[0] * scale_n)
    for b in factors[1:]:
        total = _cauchy(total, _scaled_derivatives(b * scale_n))
    with np.errstate(divide="ignore"):
        log_sum = logsumexp(np.log(total) + log_scale[:, None] * np.arange(m_s), axis=1)
    return -np.expm1(np.minimum(psi + log_sum, 0.0))


def _scaled_derivatives(b: FloatArray) -> FloatArray:
    """Faa di Bruno for ``exp(psi)``: ``q_0 = 1``, ``q_{k+1} = sum_{i<=k} b_{i+1} q_{k-i} / (k+1)``,
    with ``b_n = (-w)^n psi^(n) / (n-1)!`` (columns n = 1..K) and ``q_k = (-w)^k f^(k) / (k! f)``; (Y, K+1)."""
    y, k_max = b.shape
    q = np.zeros((y, k_max + 1))
    q[:, 0] = 1.0
    for k in range(k_max):
        q[:, k + 1] = (b[:, : k + 1] * q[:, k::-1]).sum(axis=1) / (k + 1)
    return q


def _cauchy(a: FloatArray, b: FloatArray) -> FloatArray:
    """The general Leibniz rule on scaled derivatives: ``c_k = sum_{i<=k} a_i b_{k-i}`` (rows independent)."""
    out = np.zeros_like(a)
    for k in range(a.shape[1]):
        out[:, k] = (a[:, : k + 1] * b[:, k::-1]).sum(axis=1)
    return out


def _shape(name: str, value: object) -> int:
    if (
        isinstance(value, bool | np.bool_)
        or not isinstance(value, int | np.integer)
        or not 1 <= int(value) <= MAX_SHAPE
    ):
        raise ReqibaValueError(
            f"{name}={shorten(value)} is invalid: the analytic CDF needs an integer Nakagami shape in 1..{MAX_SHAPE}"
        )
    return int(value)


def _distance(name: str, value: object) -> float:
    if (
        isinstance(value, bool | np.bool_)
        or not isinstance(value, int | float | np.integer | np.floating)
        or not math.isfinite(float(value))
        or float(value) < 0
    ):
        raise ReqibaValueError(f"{name}={shorten(value)} is invalid: allowed a finite distance >= 0 m")
    return float(value)
