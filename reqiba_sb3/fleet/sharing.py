"""How a BS shares its time among the fleet UAVs it serves, and what the network tells a UAV (ours).

Rule (ours; the paper's Section VIII names the fleet, not how its UAVs share a BS): with ``sharing="equal"``
a BS b that serves ``n_b(t)`` fleet UAVs at step t gives each of them 1/n_b(t) of its time, so UAV i served by b
earns ``rho_i(t) = R_i(t, b) / n_b(t)``, times ``tau`` on UAV i's handover step (the paper's Section IV penalty,
per UAV). With ``sharing="none"`` ``rho_i(t)`` is the single-UAV reward. The fleet objective is
``sum_i sum_t rho_i(t)``. The other fleet UAVs' links do not change UAV i's SINR: a BS transmits in every step
whoever it serves (the paper's interference model), so only time is shared.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.envs.metrics import handover_flags

IntArray = NDArray[np.intp]
FloatArray = NDArray[np.float64]


def shares(bs_ids: ArrayLike) -> IntArray:
    """Number of fleet UAVs on each UAV's BS (itself included), along the last axis.

    :param bs_ids: the BS of each UAV, shape (..., N).
    :return: shape (..., N), values in 1..N.
    """
    s = np.asarray(bs_ids)
    return (s[..., :, None] == s[..., None, :]).sum(axis=-1)


def other_loads(candidate_bs: ArrayLike, serving: ArrayLike) -> NDArray[np.float32]:
    """Per UAV and candidate, how many of the *other* fleet UAVs that BS serves (the observation's ``fleet_load``).

    :param candidate_bs: the BS of each UAV's candidate slots, shape (N, zeta).
    :param serving: the BS serving each fleet UAV, shape (N,).
    :return: shape (N, zeta), float32 counts in 0..N-1 (UAV i itself is not counted in row i).
    """
    ids = np.asarray(candidate_bs)
    s = np.asarray(serving)
    everyone = (ids[:, :, None] == s[None, None, :]).sum(axis=2)
    return (everyone - (ids == s[:, None])).astype(np.float32)


def shared_rewards(rates: ArrayLike, bs_ids: ArrayLike, handover: ArrayLike, tau: float, sharing: str) -> FloatArray:
    """Each UAV's reward ``rho_i`` from its penalty-free rate, its BS and its handover flag.

    :param rates: each UAV's unshared rate ``log2(1 + SINR)``, shape (..., N) (bit/s/Hz).
    :param bs_ids: each UAV's serving BS, shape (..., N).
    :param handover: each UAV's handover flag, shape (..., N).
    :param tau: the handover penalty factor in [0, 1].
    :param sharing: ``"equal"`` or ``"none"``.
    :return: shape (..., N) (bit/s/Hz).
    """
    r = np.asarray(rates, dtype=np.float64)
    if sharing == "equal":
        r = r / shares(bs_ids)
    return np.where(np.asarray(handover, dtype=bool), r * tau, r)


def fleet_rewards(rates: ArrayLike, bs_ids: ArrayLike, initial_bs: ArrayLike, tau: float, sharing: str) -> FloatArray:
    """Every UAV's reward at every step of an episode played with the given BS sequences.

    :param rates: each UAV's unshared rate on its played link, shape (N, T) (bit/s/Hz), e.g.
        :meth:`~reqiba_sb3.fleet.world.FleetWorld.rates_of`.
    :param bs_ids: each UAV's serving BS at each step, shape (N, T).
    :param initial_bs: each UAV's association before the first decision, shape (N,).
    :param tau: the handover penalty factor in [0, 1].
    :param sharing: ``"equal"`` or ``"none"``.
    :return: shape (N, T) (bit/s/Hz).
    """
    s = np.asarray(bs_ids)
    flags = np.stack([handover_flags(row, int(b)) for row, b in zip(s, np.asarray(initial_bs), strict=True)])
    return shared_rewards(np.asarray(rates).T, s.T, flags.T, tau, sharing).T
