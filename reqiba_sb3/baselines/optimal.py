"""The exact optimum of the paper's association problem (Section IV.A) by dynamic programming.

The problem: choose the serving BS ``s_t`` of every step to maximise ``sum_t rho_t`` with
``rho_t = R[t, s_t]`` if ``s_t == s_{t-1}`` and ``tau * R[t, s_t]`` otherwise (a handover).
With ``V[t, j]`` the best total of steps 0..t ending at BS j:

    V[0, j] = R[0, j] * (1 if j == initial or initial is None else tau)
    V[t, j] = max(V[t-1, j] + R[t, j],  max_{k != j} V[t-1, k] + tau * R[t, j])

The inner max over k != j is the best or second-best of ``V[t-1]``, so each step is O(N) and
the whole problem O(T*N). Knowing the whole episode, this is an upper bound no causal scheme
can beat (the paper has no such bound).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.baselines.base import AssociationScheme, Episode
from reqiba_sb3.common.checks import check_int, check_number
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.envs import channel

IntArray = NDArray[np.intp]


def optimal_association(
    rates: ArrayLike,
    tau: float,
    initial: int | None = None,
    allowed: ArrayLike | None = None,
) -> IntArray:
    """BS sequence maximising the penalised episode throughput (exact, O(T*N)).

    Ties are broken towards staying (fewer handovers), then towards the lowest BS id.

    :param rates: per-step rate of every BS, shape (T, N), finite (bit/s/Hz), e.g.
        ``log2(1 + scenario.directional_sinr())``.
    :param tau: handover penalty factor in [0, 1]: a handover step earns ``tau * rate``.
    :param initial: association before the first step (a first decision that differs from it is a
        handover); None: the first step carries no penalty.
    :param allowed: optional boolean mask (T, N): BS j may serve at step t only where True (e.g.
        the candidate set of each step); every step needs at least one allowed BS.
    :return: serving BS id of each step, shape (T,).
    """
    r = np.asarray(rates, dtype=np.float64)
    if r.ndim != 2 or r.shape[0] < 1 or r.shape[1] < 1:
        raise ReqibaValueError(f"rates must be a (T, N) array with T, N >= 1, got shape {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ReqibaValueError("rates must be finite (bit/s/Hz); exclude BSs with the allowed mask instead")
    tau_f = check_number("tau", tau, "float", 0.0, 1.0)
    steps, n = r.shape
    if initial is not None:
        check_int("initial", initial, 0, n - 1, note="(a BS id)")
    if allowed is None:
        ok = np.ones_like(r, dtype=bool)
    else:
        ok = np.asarray(allowed)
        if ok.shape != r.shape or ok.dtype != np.bool_:
            raise ReqibaValueError(f"allowed must be a boolean array of shape {r.shape}, got {ok.dtype} {ok.shape}")
        empty = np.flatnonzero(~ok.any(axis=1))
        if empty.size:
            raise ReqibaValueError(f"allowed has no BS at step(s) {empty[:5].tolist()}: every step needs one")

    ids = np.arange(n)
    first = r[0] if initial is None else np.where(ids == initial, r[0], tau_f * r[0])
    value = np.where(ok[0], first, -np.inf)
    parent = np.empty((steps, n), dtype=np.intp)
    parent[0] = ids
    for t in range(1, steps):
        best = int(np.argmax(value))
        if n > 1:
            masked = value.copy()
            masked[best] = -np.inf
            second = int(np.argmax(masked))
            switch_from = np.where(ids == best, second, best)
        else:
            switch_from = ids.copy()
        stay = value + r[t]
        switch = value[switch_from] + tau_f * r[t]
        if n == 1:
            switch = np.full(1, -np.inf)
        take_stay = stay >= switch
        parent[t] = np.where(take_stay, ids, switch_from)
        value = np.where(ok[t], np.where(take_stay, stay, switch), -np.inf)

    out = np.empty(steps, dtype=np.intp)
    out[-1] = int(np.argmax(value))
    for t in range(steps - 1, 0, -1):
        out[t - 1] = parent[t, out[t]]
    return out


def sequence_value(rates: ArrayLike, bs_ids: ArrayLike, tau: float, initial: int | None = None) -> float:
    """Penalised throughput ``sum_t rho_t`` of a BS sequence (the objective of :func:`optimal_association`).

    :param rates: per-step rate of every BS, shape (T, N) (bit/s/Hz).
    :param bs_ids: serving BS of each step, shape (T,).
    :param tau: handover penalty factor in [0, 1].
    :param initial: association before the first step, or None (first step unpenalised).
    """
    r = np.asarray(rates, dtype=np.float64)
    s = np.asarray(bs_ids, dtype=np.intp)
    prev = np.concatenate([[s[0] if initial is None else initial], s[:-1]])
    gain = r[np.arange(s.shape[0]), s]
    return float(np.sum(np.where(s != prev, tau * gain, gain)))


class Optimum(AssociationScheme):
    """The exact optimum over all BSs (knows the whole episode's directional SINR of every BS)."""

    name: ClassVar[str] = "optimum"
    uses_candidates: ClassVar[bool] = False

    def associate(self, episode: Episode) -> IntArray:
        return optimal_association(episode.rates, episode.config.handover_penalty, episode.initial_bs)


class CandidateOptimum(AssociationScheme):
    """The exact optimum restricted to the candidate slots of each step (the best any policy over
    the env's action space can do, knowing the whole episode)."""

    name: ClassVar[str] = "optimum_candidates"
    uses_candidates: ClassVar[bool] = True

    def associate(self, episode: Episode) -> IntArray:
        sc = episode.scenario
        steps = sc.n_steps
        rates = np.zeros((steps, sc.n_bs))
        allowed = np.zeros((steps, sc.n_bs), dtype=bool)
        rows = np.arange(steps)[:, None]
        rates[rows, sc.candidate_ids] = channel.rate(sc.candidate_sinr)
        allowed[rows, sc.candidate_ids] = True
        return optimal_association(rates, episode.config.handover_penalty, episode.initial_bs, allowed)
