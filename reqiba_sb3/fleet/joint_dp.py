"""The exact joint optimum of the fleet's association problem by dynamic programming over joint serving states.

The problem (ours, the fleet objective of :mod:`reqiba_sb3.fleet.sharing`): choose every UAV's serving BS at
every step, each among its own options (its candidate BSs), to maximise ``sum_t sum_i rho_i(t)`` with
``rho_i(t) = c_i(t, s') * (1 if UAV i keeps its BS else tau)`` and ``c_i = R_i / n_{s'_i}(s')`` (``"equal"``)
or ``R_i`` (``"none"``): the share depends on the joint state ``s'`` of the step, the penalty on UAV i's own
previous BS. With ``V_t(s')`` the best total of steps 0..t ending in the joint state ``s'``:

    V_t(s') = max_s V_{t-1}(s) + sum_i rho_i(t | s_i, s')

Over K options per UAV the plain recursion costs O(T K^{2N}) (every pair of joint states). Since each term
depends on ``s`` only through "did UAV i stay", the inner max splits over the set S of UAVs that stay:
``max_s [...] = sum_i tau c_i + max_S [ max_{s: s_i = s'_i, i in S} V_{t-1}(s) + sum_{i in S} (1 - tau) c_i ]``,
each inner max a partial maximum of ``V_{t-1}`` over the axes outside S (the bonuses are >= 0, so allowing more
UAVs to stay than S never hurts the bound and the max is exact). That is O(T 2^N K^N) time and O(T K^N) memory
(the values are kept for the backtracking). Ties: the first maximum in NumPy's order.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.common.errors import ReqibaValueError

IntArray = NDArray[np.intp]
FloatArray = NDArray[np.float64]

#: Largest joint state grid (K^N entries) the exact DP is run on by default (ours: 2^N K^N work per step and
#: T K^N floats kept; at T = 100 that is 160 MB and about 10^8 operations per episode at the limit).
MAX_JOINT_STATES = 200_000


@dataclass(frozen=True)
class JointPlan:
    """The best joint association found.

    :param bs_ids: each UAV's serving BS at each step, shape (N, T).
    :param value: its objective ``sum_t sum_i rho_i(t)`` under the DP's rates (bit/s/Hz summed over steps).
    """

    bs_ids: IntArray
    value: float


def unique_options(ids: ArrayLike, rates: ArrayLike) -> tuple[IntArray, FloatArray]:
    """Each step's distinct BSs (first occurrence kept) and their rates, padded with id -1 (rate 0).

    The paper's candidate rule may name a BS in two slots; the DP's states are BSs, not slots.

    :param ids: BS of each option, shape (T, K).
    :param rates: rate of each option, shape (T, K) (bit/s/Hz).
    :return: (ids, rates), both shape (T, K), distinct ids first in each row, then -1.
    """
    ids = np.asarray(ids, dtype=np.intp)
    rates = np.asarray(rates, dtype=np.float64)
    steps, k = ids.shape
    out_ids = np.full((steps, k), -1, dtype=np.intp)
    out_rates = np.zeros((steps, k))
    for t in range(steps):
        _, first = np.unique(ids[t], return_index=True)
        keep = np.sort(first)
        out_ids[t, : keep.size] = ids[t, keep]
        out_rates[t, : keep.size] = rates[t, keep]
    return out_ids, out_rates


def joint_optimum(
    ids: ArrayLike,
    rates: ArrayLike,
    initial_bs: ArrayLike,
    tau: float,
    sharing: str,
    max_states: int = MAX_JOINT_STATES,
) -> JointPlan:
    """The exact best joint association (module docstring).

    :param ids: each UAV's options at each step, shape (N, T, K): BS ids, distinct within a row, -1 = no option
        (every row needs one real option).
    :param rates: the unshared rate of each option, shape (N, T, K) (bit/s/Hz, finite).
    :param initial_bs: each UAV's association before the first step, shape (N,).
    :param tau: the handover penalty factor in [0, 1].
    :param sharing: ``"equal"`` or ``"none"``.
    :param max_states: refuse grids of more than this many joint states (K^N).
    :raises ReqibaValueError: on bad shapes, or a grid above ``max_states`` (naming both).
    """
    ids = np.asarray(ids, dtype=np.intp)
    rates = np.asarray(rates, dtype=np.float64)
    init = np.asarray(initial_bs, dtype=np.intp)
    if ids.ndim != 3 or rates.shape != ids.shape or init.shape != (ids.shape[0],):
        raise ReqibaValueError(
            f"ids and rates must be (N, T, K) arrays of one shape and initial_bs (N,), got {ids.shape}, "
            f"{rates.shape}, {init.shape}"
        )
    if not np.all(np.isfinite(rates)):
        raise ReqibaValueError("rates must be finite (bit/s/Hz)")
    if np.any((ids >= 0).sum(axis=2) == 0):
        raise ReqibaValueError("every UAV needs at least one option (id >= 0) at every step")
    if sharing not in ("equal", "none"):
        raise ReqibaValueError(f"sharing={sharing!r} is invalid: allowed ['equal', 'none']")
    n, steps, k = ids.shape
    if k**n > max_states:
        raise ReqibaValueError(
            f"the joint state grid has K^N = {k}^{n} = {k**n} states: allowed at most max_states={max_states}"
        )
    values: list[FloatArray] = []
    value: FloatArray = np.zeros(())  # V_0, set at t = 0
    for t in range(steps):
        stage = _stage(ids[:, t], rates[:, t], sharing)  # c_i(s'), shape (N, K, ..., K)
        valid = _valid(ids[:, t])
        if t == 0:
            value = np.asarray(
                sum(np.where(_along(ids[i, 0] == init[i], i, n), stage[i], tau * stage[i]) for i in range(n))
            )
        else:
            value = _step(value, ids[:, t - 1], ids[:, t], stage, tau)
        value = np.where(valid, value, -np.inf)
        values.append(value)
    best = np.unravel_index(int(np.argmax(value)), value.shape)
    total = float(value[best])
    path = np.empty((n, steps), dtype=np.intp)
    path[:, -1] = best
    for t in range(steps - 1, 0, -1):
        stage = _stage(ids[:, t], rates[:, t], sharing)
        now = tuple(int(v) for v in path[:, t])
        gain = np.zeros(values[t - 1].shape)
        for i in range(n):
            c = float(stage[(i, *now)])
            same = _along(ids[i, t - 1] == ids[i, t, now[i]], i, n)
            gain = gain + np.where(same, c, tau * c)
        prev = np.unravel_index(int(np.argmax(values[t - 1] + gain)), values[t - 1].shape)
        path[:, t - 1] = prev
    bs = np.take_along_axis(ids, path[:, :, None], axis=2)[:, :, 0]
    return JointPlan(bs, total)


def _along(vector: NDArray, axis: int, n: int) -> NDArray:
    """``vector`` (K,) shaped to broadcast along grid axis ``axis`` of an n-axis grid."""
    shape = [1] * n
    shape[axis] = vector.shape[0]
    return vector.reshape(shape)


def _valid(ids_t: IntArray) -> NDArray[np.bool_]:
    n = ids_t.shape[0]
    out = np.ones((1,) * n, dtype=bool)
    for i in range(n):
        out = out & _along(ids_t[i] >= 0, i, n)
    return out


def _stage(ids_t: IntArray, rates_t: FloatArray, sharing: str) -> FloatArray:
    """``c_i(s')`` for every joint state s' of one step, shape (N, K, ..., K)."""
    n, k = ids_t.shape
    grid = (k,) * n
    bs = [np.broadcast_to(_along(ids_t[i], i, n), grid) for i in range(n)]
    out = np.empty((n, *grid))
    for i in range(n):
        r = np.broadcast_to(_along(rates_t[i], i, n), grid)
        if sharing == "equal":
            count = sum((bs[j] == bs[i]).astype(np.int64) for j in range(n))
            out[i] = r / count
        else:
            out[i] = r
    return out


def _step(value: FloatArray, ids_prev: IntArray, ids_now: IntArray, stage: FloatArray, tau: float) -> FloatArray:
    """``V_t`` from ``V_{t-1}`` by the split over the set of UAVs that stay (module docstring)."""
    n, _k = ids_now.shape
    # match[i][a]: the index of UAV i's option a of step t among its options of step t-1 (-1: not there)
    match = []
    for i in range(n):
        eq = (ids_now[i][:, None] == ids_prev[i][None, :]) & (ids_now[i][:, None] >= 0)
        match.append(np.where(eq.any(axis=1), eq.argmax(axis=1), -1))
    best = None
    for size in range(n + 1):
        for stay in itertools.combinations(range(n), size):
            free = tuple(i for i in range(n) if i not in stay)
            m = value.max(axis=free, keepdims=True) if free else value
            bonus = 0.0
            for i in stay:
                m = np.take(m, np.maximum(match[i], 0), axis=i)
                m = np.where(_along(match[i] >= 0, i, n), m, -np.inf)
                bonus = bonus + (1.0 - tau) * stage[i]
            candidate = m + bonus
            best = candidate if best is None else np.maximum(best, candidate)
    return np.sum(tau * stage, axis=0) + best
