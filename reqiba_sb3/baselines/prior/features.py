"""Input features of the prior static classifier (Galkin et al. 2020), from observation arrays.

Per candidate slot: the omni received power (dBm), the candidate's horizontal distance, and the
distances of its ``n_nearest`` closest interferers in the illuminated sector; plus the UAV height.
Distances enter as a bounded proximity ``d0 / (d0 + d)`` (1 at 0 m, towards 0 far away) so that an
empty interferer entry (no interferer) is exactly 0 and nearby BSs do not blow up the scale.
The classifier standardises these features with statistics of its training set.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from reqiba_sb3.common.checks import check_int

#: Distance scale d0 of the proximity transform (m).
PROXIMITY_SCALE_M = 100.0
#: Height scale: the height feature is ``height_m / HEIGHT_SCALE_M``.
HEIGHT_SCALE_M = 100.0


def proximity(distance_m: np.ndarray) -> np.ndarray:
    """Bounded proximity ``d0 / (d0 + d)`` of horizontal distances (m), in (0, 1]."""
    return PROXIMITY_SCALE_M / (PROXIMITY_SCALE_M + np.asarray(distance_m, dtype=np.float32))


def n_features(n_candidates: int, n_nearest: int) -> int:
    """Length of the feature vector: zeta * (2 + n_nearest) + 1."""
    return n_candidates * (2 + n_nearest) + 1


def prior_features(observation: Mapping[str, np.ndarray], n_nearest: int) -> np.ndarray:
    """Feature vectors from (batched) observation arrays.

    :param observation: env observation or :meth:`~reqiba_sb3.envs.EpisodeObservations.batch`
        arrays with any leading shape L: ``height_m`` L+(1,) (m), ``signal_power_dbm`` L+(zeta,) (dBm),
        ``candidate_distance_m`` L+(zeta,) (m), ``interferer_distance_m`` and ``interferer_mask``
        L+(zeta, xi) (m, flags; closest first).
    :param n_nearest: interferers per candidate used (<= xi).
    :return: float32 features, shape L+(zeta*(2+n_nearest)+1,), ordered [per-slot powers (dBm),
        per-slot candidate proximities, per-slot interferer proximities (slot-major), height/100 m].
    """
    power = np.asarray(observation["signal_power_dbm"], dtype=np.float32)
    dist = np.asarray(observation["candidate_distance_m"], dtype=np.float32)
    int_dist = np.asarray(observation["interferer_distance_m"], dtype=np.float32)
    int_mask = np.asarray(observation["interferer_mask"], dtype=np.float32)
    height = np.asarray(observation["height_m"], dtype=np.float32)
    xi = int_dist.shape[-1]
    check_int("n_nearest", n_nearest, 1, xi, note="(n_interferers)")
    lead = power.shape[:-1]
    near = proximity(int_dist[..., :n_nearest]) * int_mask[..., :n_nearest]
    return np.concatenate(
        [
            power,
            proximity(dist),
            near.reshape(*lead, -1),
            height / np.float32(HEIGHT_SCALE_M),
        ],
        axis=-1,
    ).astype(np.float32)
