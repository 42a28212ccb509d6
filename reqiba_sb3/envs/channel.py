"""Channel model of the paper (Section III; docs/model.md §5-7), vectorised over NumPy arrays.

Units: metres, radians, watts. Every function broadcasts over its array arguments.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.config.bounds import BLOCK_BYTES, SINR_BLOCK_STEPS, WINDOW_BYTES
from reqiba_sb3.envs.ordering import stable_argsort
from reqiba_sb3.envs.pairwise import column_sums

FloatArray = NDArray[np.float64]

#: ``|sin(phi)|`` below which the ULA pattern is replaced by its limit ``N_t`` (relative error < 1e-20).
_SMALL_SIN = 1e-10
#: Steps per block in :func:`sector_sums`, at least.
_SECTOR_BLOCK_STEPS = 8


def elevation_rad(horizontal_m: ArrayLike, height_difference_m: ArrayLike) -> FloatArray:
    """Elevation ``phi = arctan(dgamma / r)`` of the UAV seen from a BS (rad, in [-pi/2, pi/2]).

    :param horizontal_m: horizontal BS-UAV distance r (m), >= 0.
    :param height_difference_m: dgamma = UAV height - BS height (m), broadcast with ``horizontal_m``.
    """
    return np.arctan2(height_difference_m, np.asarray(horizontal_m, dtype=np.float64))


def bs_antenna_gain(phi_rad: ArrayLike, n_elements: int) -> FloatArray:
    """Vertical gain mu(phi) of an N_t-element ULA with no downtilt (linear, in [0, N_t]).

    ``mu(phi) = sin^2(N_t*pi/2*sin phi) / (N_t * sin^2(pi/2*sin phi))``, equal to N_t at phi = 0.

    :param phi_rad: elevation angle (rad).
    :param n_elements: number of array elements N_t.
    """
    s = np.sin(np.asarray(phi_rad, dtype=np.float64))
    small = np.abs(s) < _SMALL_SIN
    s_safe = np.where(small, 1.0, s)
    num = np.sin(n_elements * np.pi / 2 * s_safe) ** 2
    den = n_elements * np.sin(np.pi / 2 * s_safe) ** 2
    return np.where(small, float(n_elements), num / den)


def uav_antenna_gain(beamwidth_rad: float) -> float:
    """Main-lobe gain eta(omega) = 16*pi/omega^2 of the UAV's directional antenna (linear).

    :param beamwidth_rad: beamwidth omega (rad).
    """
    return 16.0 * np.pi / beamwidth_rad**2


def max_omni_power_w(config: ReqibaConfig) -> float:
    """``p * N_t * c * d^-alpha_min`` with ``d = max(|dgamma|, 1 m)`` (W): when |dgamma| >= 1 m, an
    upper bound of every omni received power (mu <= N_t; every BS is at a 3-D distance >= |dgamma|,
    and beyond 1 m the smaller path-loss exponent gives the larger power).

    :param config: the scenario configuration (channel parameters and heights).
    """
    d = max(abs(config.height_difference_m), 1.0)
    return (
        config.bs_power_w
        * config.bs_antenna_elements
        * config.near_field_loss
        * d ** (-min(config.alpha_los, config.alpha_nlos))
    )


def omni_power_w(
    horizontal_m: ArrayLike,
    los: ArrayLike,
    config: ReqibaConfig,
    uav_height_m: ArrayLike | None = None,
    min_gain: float = 0.0,
    elevation: ArrayLike | None = None,
) -> FloatArray:
    """Power received by the UAV's omni-directional antenna (gain 1) from a BS (W).

    ``p * max(mu(phi), min_gain) * c * (r^2 + dgamma^2)^(-alpha_z/2)``, alpha_z = alpha_los on
    LoS links, ``phi = arctan(dgamma / r)``.

    :param horizontal_m: horizontal BS-UAV distance r (m).
    :param los: True where the link is line-of-sight (broadcast with ``horizontal_m``).
    :param config: the scenario configuration (channel parameters and BS height).
    :param uav_height_m: UAV height(s) (m), broadcast with ``horizontal_m``; None means
        ``config.uav_height_m`` (the IPNN dataset draws one height per sample).
    :param min_gain: floor of the BS array gain mu (linear); 0 is the exact pattern.
    :param elevation: ``phi`` of these links if the caller has it (``elevation_rad(r, dgamma)``, the same
        values; rad); None computes it.
    """
    r = np.asarray(horizontal_m, dtype=np.float64)
    if uav_height_m is None:
        dgamma: FloatArray | float = config.height_difference_m
    else:
        dgamma = np.asarray(uav_height_m, dtype=np.float64) - config.bs_height_m
    alpha = np.where(np.asarray(los, dtype=bool), config.alpha_los, config.alpha_nlos)
    phi = elevation_rad(r, dgamma) if elevation is None else elevation
    mu = bs_antenna_gain(phi, config.bs_antenna_elements)
    if min_gain > 0.0:
        mu = np.maximum(mu, min_gain)
    return config.bs_power_w * mu * config.near_field_loss * (r * r + dgamma * dgamma) ** (-alpha / 2.0)


def ring_radii(phi_s_rad: ArrayLike, height_difference_m: float, beamwidth_rad: float) -> tuple[FloatArray, FloatArray]:
    """Inner and outer radius (u, v) of the ground ring illuminated when pointing at BS s (m).

    - ``v = |dg| / tan(|phi_s| - w/2)`` if ``w/2 < |phi_s| < pi/2 - w/2``;
      ``v = |dg| / tan(pi/2 - w)`` if ``|phi_s| >= pi/2 - w/2``; ``inf`` otherwise
      (and ``inf`` where that tangent is 0, i.e. w = 90 deg).
    - ``u = |dg| / tan(|phi_s| + w/2)`` if ``|phi_s| < pi/2 - w/2``; 0 otherwise.

    :param phi_s_rad: elevation of the serving BS (rad).
    :param height_difference_m: dgamma (m).
    :param beamwidth_rad: beamwidth w (rad).
    """
    a = np.abs(np.asarray(phi_s_rad, dtype=np.float64))
    dg = abs(height_difference_m)
    half = beamwidth_rad / 2.0
    top = np.pi / 2.0 - half
    with np.errstate(divide="ignore", invalid="ignore"):
        tan_top = np.tan(np.pi / 2.0 - beamwidth_rad)
        v_top = dg / tan_top if tan_top > 0 else np.inf
        v = np.where(a >= top, v_top, np.inf)
        # the middle branch only where it applies (few BSs are that steep: the tangent is the cost)
        mid = np.flatnonzero((a > half) & (a < top))
        if mid.size:
            v.reshape(-1)[mid] = dg / np.tan(a.reshape(-1)[mid] - half)
        u = np.where(a < top, dg / np.tan(a + half), 0.0)
    return u, v


def wrap_angle(angle_rad: ArrayLike) -> FloatArray:
    """Wrap angles to [-pi, pi) (rad)."""
    return (np.asarray(angle_rad, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi


def angular_separation(bearing_a_rad: ArrayLike, bearing_b_rad: ArrayLike) -> FloatArray:
    """Absolute angle between two bearings, ``|wrap(a - b)|`` in [0, pi] (rad).

    For bearings in [-pi, pi] (as ``arctan2`` gives) the difference lies in [-2 pi, 2 pi] and the
    separation is ``min(|d|, 2 pi - |d|)``: the same value as :func:`wrap_angle` without its
    floating-point modulo (which dominated the cost of illuminating every BS).

    :param bearing_a_rad: bearings in [-pi, pi] (rad), broadcast with ``bearing_b_rad``.
    :param bearing_b_rad: bearings in [-pi, pi] (rad).
    """
    d = np.abs(np.subtract(bearing_a_rad, bearing_b_rad, dtype=np.float64))
    return np.minimum(d, 2.0 * np.pi - d)


def illuminated_mask(
    serving: ArrayLike,
    horizontal_m: FloatArray,
    bearing_rad: FloatArray,
    height_difference_m: float,
    beamwidth_rad: float,
) -> NDArray[np.bool_]:
    """Which BSs lie in the ring sector W_s illuminated when the UAV points at BS ``s``.

    The sector has angular half-width w/2 about the bearing to s and radii ``u <= r <= v``
    (:func:`ring_radii`). The serving BS itself is excluded. Bearings are in [-pi, pi].

    :param serving: BS index s, shape ``S`` (any leading shape), indexing the last axis below.
    :param horizontal_m: horizontal distances of all N BSs, shape ``S + (N,)`` or ``(N,)`` (m).
    :param bearing_rad: bearings of all N BSs from the UAV, same shape as ``horizontal_m`` (rad).
    :param height_difference_m: dgamma (m).
    :param beamwidth_rad: beamwidth w (rad).
    :return: boolean mask of shape ``S + (N,)``.
    """
    s = np.asarray(serving, dtype=np.intp)
    r = np.broadcast_to(horizontal_m, s.shape + horizontal_m.shape[-1:])
    b = np.broadcast_to(bearing_rad, r.shape)
    r_s = np.take_along_axis(r, s[..., None], axis=-1)
    b_s = np.take_along_axis(b, s[..., None], axis=-1)
    u, v = ring_radii(elevation_rad(r_s, height_difference_m), height_difference_m, beamwidth_rad)
    not_self = np.arange(r.shape[-1]) != s[..., None]
    return _in_ring_sector(r, b, u, v, b_s, beamwidth_rad / 2.0) & not_self


def _in_ring_sector(
    r: FloatArray, b: FloatArray, u: FloatArray | float, v: FloatArray | float, b_s: ArrayLike, half_rad: float
) -> NDArray[np.bool_]:
    """The test of W_s (s itself included): ``u <= r <= v`` and within ``half_rad`` of the bearing ``b_s``."""
    return (r >= u) & (r <= v) & (angular_separation(b, b_s) <= half_rad)


class SectorWindows:
    """The illuminated sector W_s of every BS s at every step t, as windows of the bearing order, for sums
    over them (:meth:`sums`) and single entries of those sums (:meth:`sums_at`).

    At each step the BSs are sorted by bearing, so the ones within w/2 of s's bearing are a window of
    that order (found with ``searchsorted``, with a margin), and only the window is tested exactly:
    exactly :func:`illuminated_mask` of s. With a sector of w/2 on each side, a window holds about
    ``N * w / (2 pi)`` BSs instead of N. Every window has the width K of the widest; the sums add a
    window's terms (0 outside W_s) in window order with NumPy's pairwise sum, so a sum depends on K:
    :meth:`sums_at` uses the same K and gives the same values bit for bit.

    :param horizontal_m: horizontal distances, shape (T, N) (m).
    :param bearing_rad: bearings from the UAV in [-pi, pi], shape (T, N) (rad).
    :param height_difference_m: dgamma (m).
    :param beamwidth_rad: beamwidth w in (0, pi/2] (rad).
    :param elevation: ``elevation_rad(horizontal_m, height_difference_m)`` if the caller has it (the same
        values; rad); None computes it.
    """

    #: Margin of the windows (rad): they may hold a few BSs outside the sector; the exact tests decide.
    MARGIN_RAD = 1e-9
    #: Steps per block in :meth:`sums`, at least (:meth:`block_steps`).
    BLOCK_STEPS = _SECTOR_BLOCK_STEPS

    def __init__(
        self,
        horizontal_m: FloatArray,
        bearing_rad: FloatArray,
        height_difference_m: float,
        beamwidth_rad: float,
        elevation: FloatArray | None = None,
    ) -> None:
        r = np.asarray(horizontal_m, dtype=np.float64)
        b = np.asarray(bearing_rad, dtype=np.float64)
        steps, n = r.shape
        half = beamwidth_rad / 2.0
        margin = self.MARGIN_RAD
        self._r, self._b = r, b
        self._half = half
        phi = elevation_rad(r, height_difference_m) if elevation is None else elevation
        self._u, self._v = ring_radii(phi, height_difference_m, beamwidth_rad)
        # Bearings sorted per step and repeated shifted by -2 pi and +2 pi (the sector may wrap), laid end
        # to end with a per-step offset: one sorted array, one searchsorted for every (t, s).
        order = stable_argsort(b)
        self._order = order
        # order as flat indices into (T, N) arrays: gathers and scatters along the rows as plain takes and puts
        self._flat_order = order + n * np.arange(steps)[:, None]
        sorted_b = np.take(b, self._flat_order)
        ext_b = np.concatenate([sorted_b - 2.0 * np.pi, sorted_b, sorted_b + 2.0 * np.pi], axis=1)
        offset = 8.0 * np.pi * np.arange(steps)[:, None]  # > the 6 pi span of ext_b
        keys = (ext_b + offset).ravel()
        # The window bounds of every (t, s), searched in bearing order (sorted queries: a faster search;
        # the same positions), then put back in BS order.
        lo = np.empty((steps, n), dtype=np.intp)
        hi = np.empty((steps, n), dtype=np.intp)
        np.put(lo, self._flat_order, np.searchsorted(keys, (sorted_b - half - margin + offset).ravel()))
        np.put(hi, self._flat_order, np.searchsorted(keys, (sorted_b + half + margin + offset).ravel(), side="right"))
        self._lo, self._hi = lo, hi
        self.width = int((hi - lo).max(initial=0))
        # A window's BSs are all within w/2 of s (no exact bearing test needed) unless one of its ends lies
        # within twice the margin of the sector's edge: such windows (practically none) are tested exactly.
        if n:
            first_key = np.take(keys, np.minimum(lo, keys.size - 1))
            last_key = np.take(keys, np.maximum(hi - 1, 0))
            self._edge = (hi > lo) & (
                (first_key < b - half + margin + offset) | (last_key > b + half - margin + offset)
            )
        else:
            self._edge = np.zeros((steps, n), dtype=bool)
        # s itself sits at the middle copy of its bearing (the other two are 2 pi away, outside its window)
        rank = np.empty((steps, n), dtype=np.intp)
        np.put(rank, self._flat_order, np.tile(np.arange(n), steps))
        self._self_pos = 3 * n * np.arange(steps)[:, None] + n + rank
        self._ext_r, self._ext_b = self._in_keys_layout(r), self._in_keys_layout(b)
        # the BS at each keys position (3 N t + copy N + rank holds order[t, rank])
        self._ext_ids = np.concatenate([order, order, order], axis=1).ravel()

    def _in_keys_layout(self, x: FloatArray) -> FloatArray:
        """Per-step values in the layout of the sorted keys: bearing order, three times, flat."""
        ordered = np.take(np.asarray(x, dtype=np.float64), self._flat_order)
        return np.concatenate([ordered, ordered, ordered], axis=1).ravel()

    def _hits(self, pos: NDArray[np.intp], t: tuple[slice] | NDArray[np.intp]) -> NDArray[np.bool_]:
        """Which window entries ``pos`` (window axis first, then the shape of the windows) are in W_s.

        :param t: the windows: a block of steps (a tuple of one slice: all BSs of those steps) or (t, s)
            pairs as flat indices ``t * N + s``.
        """
        if isinstance(t, tuple):
            block = t

            def pick(a: NDArray) -> NDArray:
                return a[block]
        else:
            flat = t

            def pick(a: NDArray) -> NDArray:
                return np.take(a, flat)

        r_j = np.take(self._ext_r, pos, mode="clip")
        hit = (pos < pick(self._hi)) & (r_j >= pick(self._u)) & (r_j <= pick(self._v))
        # s itself (in its own window, at self_pos - lo) is not an interferer
        own = (pick(self._self_pos) - pick(self._lo)).reshape(-1)
        hit.reshape(hit.shape[0], -1)[own, np.arange(own.size)] = False
        edge = pick(self._edge)
        if edge.any():
            bearing = angular_separation(np.take(self._ext_b, pos, mode="clip"), pick(self._b)) <= self._half
            hit &= bearing | ~edge
        return hit

    def illuminated(self, t: int, s: int) -> NDArray[np.bool_]:
        """:func:`illuminated_mask` of BS ``s`` at step ``t`` from the ring radii computed for every BS here
        (the same operations on the same values), shape (N,).

        :param t: step (0..T-1); ``s``: BS id (0..N-1).
        """
        r, b = self._r[t], self._b[t]
        inside = _in_ring_sector(r, b, self._u[t, s], self._v[t, s], b[s], self._half)
        inside[s] = False
        return inside

    def masks(self, t: NDArray[np.integer], s: NDArray[np.integer]) -> NDArray[np.bool_]:
        """:func:`illuminated_mask` of BS ``s[i]`` at step ``t[i]`` for many pairs at once, from their windows
        (the entries the sums add), shape ``t.shape + (N,)``: ``masks(t, s)[i] == illuminated(t[i], s[i])``.

        :param t: steps (0..T-1), any shape; ``s``: BS ids (0..N-1) of the same shape.
        """
        n = self._lo.shape[1]
        t_idx = np.asarray(t, dtype=np.intp).reshape(-1)
        s_idx = np.asarray(s, dtype=np.intp).reshape(-1)
        at = t_idx * n + s_idx
        pos = np.take(self._lo, at) + np.arange(self.width)[:, None]  # (K, M)
        hit = np.flatnonzero(self._hits(pos, at))
        pair = hit - (hit // max(t_idx.size, 1)) * t_idx.size
        bs = np.take(self._ext_ids, pos.reshape(-1)[hit], mode="clip")
        out = np.zeros((t_idx.size, n), dtype=bool)
        out.reshape(-1)[pair * n + bs] = True
        return out.reshape((*np.shape(t), n))

    def block_steps(self) -> int:
        """Steps per block of :meth:`sums`: at least :data:`BLOCK_STEPS`, and as many as keep a block's
        (K, steps, N) window arrays (:data:`~reqiba_sb3.config.bounds.WINDOW_BYTES` per entry) within the
        memory the scenario's budget allows a block of directional SINRs
        (:data:`~reqiba_sb3.config.bounds.SINR_BLOCK_STEPS` x N x N x
        :data:`~reqiba_sb3.config.bounds.BLOCK_BYTES`); 35-50 of the 100 steps at the defaults (N ~ 100-130,
        K ~ 30)."""
        n = self._lo.shape[1]
        fit = (SINR_BLOCK_STEPS * n * BLOCK_BYTES) // max(WINDOW_BYTES * self.width, 1)
        return max(self.BLOCK_STEPS, int(fit))

    def sums(
        self, values: Sequence[FloatArray], sizes: bool = True
    ) -> tuple[list[FloatArray], NDArray[np.intp] | None]:
        """For every step t and every BS s: the sum of ``values[t, j]`` over the BSs j of W_s, and the size
        of W_s. Equal to ``einsum("tsj,tj->ts", illuminated_mask(every s), value)`` without the (T, N, N)
        mask (up to the order of the additions).

        :param values: per-BS quantities to sum (e.g. received powers in W), each of shape (T, N).
        :param sizes: whether to count the sizes (a size is at most ``width - 1``).
        :return: the sums, one (T, N) array per value, and the sector sizes, shape (T, N) (None if not counted).
        """
        steps, n = self._lo.shape
        ext_values = [self._in_keys_layout(x) for x in values]
        sums = [np.empty((steps, n)) for _ in values]
        counts = np.empty((steps, n), dtype=np.intp) if sizes else None
        window = np.arange(self.width)[:, None, None]
        block = self.block_steps()
        for t0 in range(0, steps, block):
            rows = (slice(t0, min(t0 + block, steps)),)
            # The window's entries, laid out (K, T, N) so that NumPy's inner loops run over T x N.
            pos = self._lo[rows] + window  # positions in keys
            hit = self._hits(pos, rows)
            for total, x in zip(sums, ext_values, strict=True):
                terms = np.take(x, pos, mode="clip")
                terms *= hit
                # Summed over the window with NumPy's pairwise summation, the additions np.sum makes over a
                # window laid out last (and sums_at makes): the same values bit for bit (envs/pairwise.py).
                total[rows] = column_sums(terms.reshape(self.width, -1)).reshape(total[rows].shape)
            if counts is not None:
                counts[rows] = hit.sum(axis=0)
        return sums, counts

    def sums_and_overflow(self, values: Sequence[FloatArray], xi: int) -> tuple[list[FloatArray], bool]:
        """:meth:`sums`, and whether some sector holds more than ``xi`` BSs (dense maps, whose sums of the xi
        closest are taken otherwise); the sizes are counted only when a window can hold that many (a sector
        holds at most ``width - 1`` BSs).

        :param values: per-BS quantities to sum, each of shape (T, N).
        :param xi: the number of interferers kept per sector.
        """
        sums, sizes = self.sums(values, sizes=self.width - 1 > xi)
        return sums, sizes is not None and int(sizes.max(initial=0)) > xi

    def sums_at(self, values: FloatArray, t: NDArray[np.intp], s: NDArray[np.intp]) -> FloatArray:
        """Entries ``[t, s]`` of ``sums([values])[0][0]``, the same values bit for bit, computed for those
        entries only (the same window width, terms and order of additions).

        :param values: per-BS quantities, shape (T, N).
        :param t: steps, any shape; ``s``: BS ids of the same shape.
        :return: the sums over W_s at those steps, shape of ``t``.
        """
        n = self._order.shape[1]
        t_idx = np.asarray(t, dtype=np.intp).reshape(-1)
        s_idx = np.asarray(s, dtype=np.intp).reshape(-1)
        at = t_idx * n + s_idx
        pos = np.take(self._lo, at) + np.arange(self.width)[:, None]  # (K, M)
        hit = self._hits(pos, at)
        # the value at a window position: that of its BS (positions past a window's end are masked)
        value = np.asarray(values, dtype=np.float64)[t_idx, np.take(self._ext_ids, pos, mode="clip")]  # (K, M)
        terms = np.empty((t_idx.size, self.width))
        np.multiply(hit.T, value.T, out=terms)
        return terms.sum(axis=1).reshape(np.shape(t))


def sector_sums(
    horizontal_m: FloatArray,
    bearing_rad: FloatArray,
    values: Sequence[FloatArray],
    height_difference_m: float,
    beamwidth_rad: float,
) -> tuple[list[FloatArray], NDArray[np.intp]]:
    """For every step t and every BS s: the sum of ``values[t, j]`` over the BSs j of the sector W_s
    illuminated when pointing at s (exactly :func:`illuminated_mask` of s), and the size of W_s
    (:meth:`SectorWindows.sums`).

    :param horizontal_m: horizontal distances, shape (T, N) (m).
    :param bearing_rad: bearings from the UAV in [-pi, pi], shape (T, N) (rad).
    :param values: per-BS quantities to sum (e.g. received powers in W), each of shape (T, N).
    :param height_difference_m: dgamma (m).
    :param beamwidth_rad: beamwidth w in (0, pi/2] (rad).
    :return: the sums, one (T, N) array per value, and the sector sizes, shape (T, N).
    """
    sums, sizes = SectorWindows(horizontal_m, bearing_rad, height_difference_m, beamwidth_rad).sums(values)
    return sums, cast(NDArray[np.intp], sizes)  # counted (sizes=True)


def directional_sinr(serving_power_w: ArrayLike, interference_w: ArrayLike, config: ReqibaConfig) -> FloatArray:
    """SINR through the UAV's directional antenna, ``eta*p_s / (eta*I + sigma^2)`` (linear).

    :param serving_power_w: omni-equivalent received power of the serving BS, p_s (W).
    :param interference_w: omni-equivalent power summed over the illuminated interferers, I (W),
        broadcast with ``serving_power_w``.
    :param config: supplies the beamwidth (for eta) and the noise power sigma^2.
    """
    eta = uav_antenna_gain(config.beamwidth_rad)
    return eta * np.asarray(serving_power_w, dtype=np.float64) / (eta * np.asarray(interference_w) + config.noise_w)


def rate(sinr: ArrayLike) -> FloatArray:
    """Rate of a link: Shannon spectral efficiency log2(1 + SINR) (bit/s/Hz), without handover penalty."""
    return np.log2(1.0 + np.asarray(sinr, dtype=np.float64))


def to_dbm(power_w: ArrayLike) -> FloatArray:
    """Watts to dBm."""
    return 10.0 * np.log10(np.asarray(power_w, dtype=np.float64)) + 30.0
