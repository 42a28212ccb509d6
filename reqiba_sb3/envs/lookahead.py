"""Look-ahead along the UAV's current velocity (ours, beyond the paper: its conclusion's future work,
"additional UAV parameters such as flight velocities and trajectories"; docs/lookahead.md).

At decision t the UAV knows its position p_t, its last position p_{t-1} (hence its current velocity
``v_t = (p_t - p_{t-1}) / step_s``; at t = 0 the initial heading ``Scenario.headings[0]`` and speed
``uav_speed_mps``, or no motion if that heading is unknown), the BS map, the building map and the IPNN.
It extrapolates its position along the current velocity, ``p_t + k * step_s * v_t`` for k = 0..K-1,
and predicts there the rate ``log2(1 + est_j)`` of every BS j, ``est_j`` being the predicted directional SINR of the
predicted-SINR candidate stage (``Scenario.predicted_sinr``) with the geometry of that point:
horizontal distances, exact line of sight through the building grid, the illuminated sector and
its xi closest BSs. Whose each choice is (all ours):

- k = 0 is the current position: the rate is ``log2(1 + Scenario.predicted_sinr[t])``, whose
  signal ``p_j`` is the omni power the UAV measures now.
- k >= 1 are points the UAV has not reached: nothing is measured there, so the signal power of BS
  j is the IPNN's prediction too (as are the interferers'), the UAV not knowing the propagation
  model (paper, Section IV-A). ``est_j = eta * p_hat_j / (eta * sum_{i in I_j} p_hat_i + sigma^2)``.
- Steps past the episode's end (t + k >= T) have rate 0: the UAV knows when the optimisation
  episode ends (paper, Section IV-A, the final-step input), so nothing plans for rewards after it.
- Positions off the area are fine: BSs and buildings exist only inside it.

Cost. Consecutive decisions that fly at the same velocity (to :data:`SAME_VELOCITY_REL` of the
speed) lie on one straight line, so their extrapolated points are taken on that line from its
first decision s (``p_s + m * step_s * v_s``, m = t - s + k) and shared: a straight flight needs
about T points besides its own positions, a turning one a block more per turn. Every point is
computed exactly (line of sight through the grid, the env's sector geometry) by the functions of
the scenario itself: the points are the trajectory of a :class:`~reqiba_sb3.envs.scenario.Scenario`
with the same BSs and buildings. The shared points differ from ``p_t + k * step_s * v_t`` by rounding
only (at most ``T * step_s * SAME_VELOCITY_REL * speed``: micrometres).

Only the past. A line's points are computed in blocks of :data:`BLOCK_POINTS` points
(m = 1..8, 9..16, ...), each block on its own: its values depend on the line's first decision
(position and velocity) and the maps only, never on how long the line turns out to be nor on other
lines (floating-point sums and matrix products depend on the batch they are computed in, to ~1e-7).
The k = 0 rates come from the episode's own predicted SINR, computed over all its steps: a world of
another length rounds them differently (docs/lookahead.md, ``bench/batch_rounding.py``).
The geometry and line of sight of the points, elementwise and ray by ray, are computed for many
blocks at once; the IPNN runs its matrix products on each block's links on their own (on one BLAS
thread, :mod:`~reqiba_sb3.envs.blas`) and its elementwise operations on all blocks together
(:meth:`~reqiba_sb3.ipnn.inference.NumpyIPNN.power_w_in_blocks`), and the sector sums of all blocks
run together, each block summed as on its own (:class:`~reqiba_sb3.envs.block_windows.BlockSectorWindows`).

The world is read through :class:`LookaheadWorld`, which :class:`~reqiba_sb3.envs.scenario.Scenario`
implements: this module does not import the scenario (which calls it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.config.bounds import LOOKAHEAD_BLOCK_POINTS
from reqiba_sb3.envs import channel
from reqiba_sb3.envs.blas import one_blas_thread
from reqiba_sb3.envs.block_windows import BlockSectorWindows
from reqiba_sb3.ipnn.inference import load_numpy_ipnn

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]

#: Two velocities are the same (one straight line) when they differ by at most this fraction of the
#: speed (or of 1 m/s, if slower): far above rounding (1e-15), far below any turn.
SAME_VELOCITY_REL = 1e-9
#: Extrapolated points computed together (one block of a line, see the module docstring).
BLOCK_POINTS = LOOKAHEAD_BLOCK_POINTS


class PointWorld(Protocol):
    """An episode's BSs and buildings seen from given UAV positions (one row per position), as the
    look-ahead reads them (e.g. the :class:`~reqiba_sb3.envs.scenario.Scenario` of ``at_points``)."""

    @property
    def horizontal_m(self) -> FloatArray:
        """Horizontal distance of every BS from every position, shape (M, N) (m)."""
        ...

    @property
    def bearing_rad(self) -> FloatArray:
        """Bearing of every BS seen from every position, shape (M, N) (rad, in (-pi, pi])."""
        ...

    @property
    def los(self) -> BoolArray:
        """Exact line of sight of every (position, BS) link, shape (M, N)."""
        ...

    @property
    def predicted_interference_w(self) -> FloatArray:
        """IPNN-predicted power summed over the xi closest BSs of every BS's sector, shape (M, N) (W)."""
        ...


class LookaheadWorld(Protocol):
    """What the look-ahead reads of an episode's world (:class:`~reqiba_sb3.envs.scenario.Scenario` has it)."""

    @property
    def config(self) -> ReqibaConfig:
        """The scenario configuration."""
        ...

    @property
    def trajectory(self) -> FloatArray:
        """UAV horizontal positions, shape (T, 2) (m)."""
        ...

    @property
    def headings(self) -> FloatArray:
        """UAV heading at each step, shape (T,) (rad)."""
        ...

    @property
    def n_steps(self) -> int:
        """Number of steps T."""
        ...

    @property
    def n_bs(self) -> int:
        """Number of base stations N."""
        ...

    @property
    def predicted_sinr(self) -> FloatArray:
        """Predicted directional SINR of every BS at every step, shape (T, N) (linear)."""
        ...

    def at_points(self, points: FloatArray) -> PointWorld:
        """The same BSs and buildings seen from ``points``, shape (M, 2) (m), fade-free."""
        ...


def decision_velocities(scenario: LookaheadWorld) -> FloatArray:
    """The UAV's current velocity at each decision, shape (T, 2) (m/s).

    ``v_t = (p_t - p_{t-1}) / step_s`` for t >= 1; ``v_0`` = ``uav_speed_mps`` along the initial
    heading ``scenario.headings[0]``, or 0 if it is unknown (NaN, a hand-built world without one): the
    look-ahead at t = 0 then extrapolates no motion (every point is p_0), and never uses the first move.
    """
    cfg = scenario.config
    p = scenario.trajectory
    v = np.empty_like(p)
    h0 = float(scenario.headings[0])
    v[0] = cfg.uav_speed_mps * np.array([np.cos(h0), np.sin(h0)]) if np.isfinite(h0) else 0.0
    v[1:] = np.diff(p, axis=0) / cfg.step_s
    return v


def extrapolated_points(scenario: LookaheadWorld, steps: int) -> FloatArray:
    """The reference extrapolation ``p_t + k * step_s * v_t``, shape (T, steps, 2) (m), k = 0..steps-1.

    What :func:`lookahead_points` computes (to rounding), written directly; every row t uses p_t and
    v_t only.
    """
    k = np.arange(_checked_steps(steps))
    v = decision_velocities(scenario)
    return scenario.trajectory[:, None, :] + (k[None, :, None] * scenario.config.step_s) * v[:, None, :]


def line_starts(scenario: LookaheadWorld) -> IntArray:
    """First decision of each straight line of the flight (at the current velocity), ascending, starting with 0.

    Decision t starts a new line when its velocity differs from the velocity at the start of the
    current line by more than :data:`SAME_VELOCITY_REL` of that speed (or of 1 m/s): a function of
    p_0..p_t only.
    """
    v = decision_velocities(scenario)
    starts = [0]
    s = 0
    while True:  # one vectorised comparison per line: the first later decision off the line's velocity
        ref = v[s]
        tol = SAME_VELOCITY_REL * max(float(np.hypot(ref[0], ref[1])), 1.0)
        off = v[s + 1 :] - ref
        far = np.flatnonzero(np.hypot(off[:, 0], off[:, 1]) > tol)
        if not far.size:
            return np.asarray(starts, dtype=np.intp)
        s += 1 + int(far[0])
        starts.append(s)


@dataclass(frozen=True)
class LookaheadPoints:
    """The extrapolated points of an episode's look-ahead, shared along straight lines.

    :param points: the extrapolated positions, shape (M, 2) (m): each line's points m = 1, 2, ... in
        whole blocks of :data:`BLOCK_POINTS` (the last ones may serve no decision).
    :param index: row of ``points`` of decision t's k-th point, shape (T, K); -1 for k = 0 (the
        current position, the scenario's own row t) and past the episode's end (t + k >= T).
    """

    points: FloatArray
    index: IntArray


def lookahead_points(scenario: LookaheadWorld, steps: int) -> LookaheadPoints:
    """The points of every decision's look-ahead of ``steps`` steps (see the module docstring)."""
    steps = _checked_steps(steps)
    t_all = scenario.n_steps
    step_s = scenario.config.step_s
    v = decision_velocities(scenario)
    starts = line_starts(scenario)
    ends = np.append(starts[1:], t_all)  # one past each line's last decision
    chunks = []
    index = np.full((t_all, steps), -1, dtype=np.intp)
    offset = 0
    k = np.arange(1, steps)
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        # Points m = 1..last of this line: decisions s..e-1 look m = (t - s) + k ahead, never past T-1.
        last = min(e - 1 - s + steps - 1, t_all - 1 - s)
        if last < 1:
            continue
        last = -(-last // BLOCK_POINTS) * BLOCK_POINTS  # whole blocks
        m = np.arange(1, last + 1)
        chunks.append(scenario.trajectory[s] + (m[:, None] * step_s) * v[s])
        t = np.arange(s, e)
        mm = (t - s)[:, None] + k[None, :]
        ok = t[:, None] + k[None, :] <= t_all - 1
        index[s:e, 1:] = np.where(ok, offset + mm - 1, -1)
        offset += last
    points = np.concatenate(chunks) if chunks else np.zeros((0, 2))
    return LookaheadPoints(points, index)


def point_rates(scenario: LookaheadWorld, points: FloatArray, needed: BoolArray | None = None) -> FloatArray:
    """Predicted rate ``log2(1 + est_j)`` of every BS at given UAV positions, shape (M, N) (bit/s/Hz).

    ``est_j`` is the IPNN-predicted directional SINR with the IPNN-predicted signal power (no power is
    measured at a point not reached; see the module docstring). The geometry and line of sight of every
    (point, BS) link come from ``scenario.at_points`` (each link on its own, in chunks of about T points
    for memory); the IPNN and the sector sums, whose rounding depends on the batch, run per block of
    :data:`BLOCK_POINTS` points (rows 0-7, 8-15, ...): the IPNN's products one block at a time, the sums of all the
    blocks of a chunk together, each block's as on its own
    (:class:`~reqiba_sb3.envs.block_windows.BlockSectorWindows`).

    A point's rates depend on its own links only (its block sets the rounding, not the values of the other
    points), so the points that no decision reads need no line of sight: ``needed`` marks the others.

    :param scenario: the episode's world (BSs, buildings, config).
    :param points: UAV horizontal positions, shape (M, 2) (m), anywhere (off the area is fine).
    :param needed: the points whose rates are read, shape (M,); the rows of the others are NaN. None: all.
    """
    cfg = scenario.config
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    ipnn = load_numpy_ipnn(cfg.ipnn_weights, config=cfg)
    out = np.empty((pts.shape[0], scenario.n_bs))
    chunk = -(-max(scenario.n_steps, 1) // BLOCK_POINTS) * BLOCK_POINTS
    for c0 in range(0, pts.shape[0], chunk):
        world = scenario.at_points(pts[c0 : c0 + chunk])
        r, bearing = world.horizontal_m, world.bearing_rad
        m = r.shape[0]
        need = None if needed is None else np.asarray(needed, dtype=bool)[c0 : c0 + m]
        if need is None or need.all():
            los = world.los
        else:  # line of sight of the points read only (the others' rows are dropped below)
            los = np.zeros(r.shape, dtype=bool)
            los[need] = scenario.at_points(pts[c0 : c0 + m][need]).los
        with one_blas_thread():  # the products of each block as in a call of its own
            power = ipnn.power_w_in_blocks(r, los, cfg.uav_height_m, BLOCK_POINTS)
        interference, dense = _block_interference(r, bearing, power, cfg)
        for i in np.flatnonzero(dense).tolist():  # dense maps: only the xi closest of each sector
            b0 = c0 + i * BLOCK_POINTS
            interference[i * BLOCK_POINTS : (i + 1) * BLOCK_POINTS] = scenario.at_points(
                pts[b0 : b0 + BLOCK_POINTS]
            ).predicted_interference_w
        est = channel.directional_sinr(power, interference, cfg)
        out[c0 : c0 + m] = channel.rate(est)
        if need is not None:
            out[c0 : c0 + m][~need] = np.nan
    return out


def _block_interference(
    r: FloatArray, bearing: FloatArray, power: FloatArray, cfg: ReqibaConfig
) -> tuple[FloatArray, BoolArray]:
    """The predicted powers summed over every BS's whole sector, each block of :data:`BLOCK_POINTS` rows on
    its own, shape (M, N) (W), and whether each block has a sector of more than xi BSs, shape (blocks,).

    The whole blocks together (:class:`~reqiba_sb3.envs.block_windows.BlockSectorWindows`); a last, partial
    block (points not from :func:`lookahead_points`) with a :class:`~reqiba_sb3.envs.channel.SectorWindows`.
    """
    m = r.shape[0]
    whole = m - m % BLOCK_POINTS
    sums, dense = [], []
    if whole:
        windows = BlockSectorWindows(
            r[:whole], bearing[:whole], cfg.height_difference_m, cfg.beamwidth_rad, BLOCK_POINTS
        )
        (total,), flags = windows.sums_and_overflow([power[:whole]], cfg.n_interferers)
        sums.append(total)
        dense.append(flags)
    if whole < m:
        tail = channel.SectorWindows(r[whole:], bearing[whole:], cfg.height_difference_m, cfg.beamwidth_rad)
        (total,), flag = tail.sums_and_overflow([power[whole:]], cfg.n_interferers)
        sums.append(total)
        dense.append(np.array([flag]))
    if not sums:
        return np.zeros_like(r), np.zeros(0, dtype=bool)
    return np.concatenate(sums), np.concatenate(dense)


def predicted_rates(scenario: LookaheadWorld, steps: int) -> FloatArray:
    """The look-ahead rates of every BS at every decision, shape (T, steps, N) (bit/s/Hz).

    ``[t, 0]`` is ``log2(1 + scenario.predicted_sinr[t])`` (the measured signal, the current
    position); ``[t, k]`` for k >= 1 the predicted rate at ``p_t + k * step_s * v_t``
    (:func:`point_rates`), 0 where t + k >= T. A function of the trajectory up to t only.

    :param scenario: the episode's world.
    :param steps: the horizon K >= 1 (``lookahead_steps``).
    """
    steps = _checked_steps(steps)
    pts = lookahead_points(scenario, steps)
    rates = np.zeros((scenario.n_steps, steps, scenario.n_bs))
    rates[:, 0] = channel.rate(scenario.predicted_sinr)
    if pts.points.shape[0]:
        needed = np.zeros(pts.points.shape[0], dtype=bool)
        needed[pts.index[pts.index >= 0]] = True
        at_points = point_rates(scenario, pts.points, needed)
        where = pts.index >= 0
        rates[where] = at_points[pts.index[where]]
    return rates


@dataclass(frozen=True)
class PlanValues:
    """Values of the best K-step plans over look-ahead rates, for serving each BS at the decision.

    :param stay: value of a plan that serves BS j now and was already served by it, shape (..., N).
    :param switch: value of a plan that hands over to BS j now (its first rate times tau), shape (..., N).
    """

    stay: FloatArray
    switch: FloatArray

    def for_serving(self, serving: NDArray[np.integer]) -> FloatArray:
        """Value of choosing each BS now from the association ``serving`` (shape (...,)), shape (..., N)."""
        n = self.stay.shape[-1]
        same = np.arange(n) == np.asarray(serving)[..., None]
        return np.where(same, self.stay, self.switch)


def plan_values(rates: ArrayLike, tau: float) -> PlanValues:
    """Exact values of the best plans over K steps of rates with the handover penalty (ours).

    The dynamic program of the exact optimum (``reqiba_sb3.baselines.optimal``) over a window:
    with ``V_K = 0`` and, for k = K-1..1, ``V_k(j) = max(R_k(j) + V_{k+1}(j), max_{l != j} tau R_k(l)
    + V_{k+1}(l))`` the best value of steps k..K-1 when j serves before step k, a plan that serves j at
    the decision is worth ``R_0(j) + V_1(j)`` if j already served (``stay``) and ``tau R_0(j) + V_1(j)``
    otherwise (``switch``). The inner max is the best or second-best of ``tau R_k + V_{k+1}``: O(K N).

    :param rates: look-ahead rates, shape (..., K, N) (bit/s/Hz), e.g. ``Scenario.lookahead_rates()``.
    :param tau: the handover penalty factor in [0, 1].
    """
    r = np.asarray(rates, dtype=np.float64)
    n = r.shape[-1]
    v = np.zeros((*r.shape[:-2], n))
    ids = np.arange(n)
    for k in range(r.shape[-2] - 1, 0, -1):
        w = tau * r[..., k, :] + v
        best = np.argmax(w, axis=-1)[..., None]
        w_best = np.take_along_axis(w, best, axis=-1)
        if n > 1:
            w_second = np.max(np.where(ids == best, -np.inf, w), axis=-1, keepdims=True)
        else:
            w_second = np.full_like(w_best, -np.inf)
        v = np.maximum(r[..., k, :] + v, np.where(ids == best, w_second, w_best))
    return PlanValues(stay=r[..., 0, :] + v, switch=tau * r[..., 0, :] + v)


def _checked_steps(steps: int) -> int:
    if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1:
        raise ReqibaValueError(f"look-ahead steps={steps!r} is invalid: allowed an integer >= 1")
    return int(steps)
