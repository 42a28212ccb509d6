"""The environment's observation arrays for every step of an episode at once.

Observation-based baselines (IPNN only, the prior classifier) decide from what the UAV observes;
their decisions do not depend on the current association, so they can be computed for the whole
episode in one vectorised call on these arrays. The arrays are built exactly as
:class:`reqiba_sb3.envs.ReqibaEnv` builds its observations (float32, same floor), so a batch row
equals the env's observation at that step (except ``serving``, which depends on the association
and is not included).
"""

from __future__ import annotations

import numpy as np

from reqiba_sb3.envs import POWER_FLOOR_DBM, Scenario, channel

#: Keys of :func:`observation_batch` (the env's observation keys except ``serving``).
BATCH_KEYS = (
    "height_m",
    "signal_power_dbm",
    "candidate_distance_m",
    "candidate_los",
    "interferer_distance_m",
    "interferer_los",
    "interferer_mask",
    "final_step",
)


def observation_batch(scenario: Scenario) -> dict[str, np.ndarray]:
    """Association-independent observation arrays of every step, with a leading T axis.

    :param scenario: the episode's world.
    :return: float32 arrays: ``height_m`` (T, 1) (m), ``signal_power_dbm`` (T, zeta) (dBm),
        ``candidate_distance_m`` (T, zeta) (m), ``candidate_los`` (T, zeta),
        ``interferer_distance_m`` / ``interferer_los`` / ``interferer_mask`` (T, zeta, xi) (m / flags),
        ``final_step`` (T, 1).
    """
    cfg = scenario.config
    steps = scenario.n_steps
    cand = scenario.candidate_ids
    cand_power = np.take_along_axis(scenario.omni_power_w, cand, axis=1)
    with np.errstate(divide="ignore"):
        power_dbm = np.maximum(channel.to_dbm(cand_power), POWER_FLOOR_DBM).astype(np.float32)
    ids, mask = scenario.interferer_ids
    t_idx = np.arange(steps)[:, None, None]
    final = np.zeros((steps, 1), dtype=np.float32)
    final[-1] = 1.0
    return {
        "height_m": np.full((steps, 1), cfg.uav_height_m, dtype=np.float32),
        "signal_power_dbm": power_dbm,
        "candidate_distance_m": np.take_along_axis(scenario.horizontal_m, cand, axis=1).astype(np.float32),
        "candidate_los": np.take_along_axis(scenario.los, cand, axis=1).astype(np.float32),
        "interferer_distance_m": np.where(mask, scenario.horizontal_m[t_idx, ids], 0.0).astype(np.float32),
        "interferer_los": (mask & scenario.los[t_idx, ids]).astype(np.float32),
        "interferer_mask": mask.astype(np.float32),
        "final_step": final,
    }
