"""The observation arrays of an episode (paper Sec. IV.B-C; docs/model.md §9): the one builder of the env and baselines.

:func:`EpisodeObservations.build` precomputes, with vectorised NumPy, every step's candidates and
their observation arrays (float32, powers floored at :data:`POWER_FLOOR_DBM`). Everything but the
``serving`` flags is independent of the association, so observation-driven baselines read the whole
episode at once (:meth:`EpisodeObservations.batch`), and the env reads one step
(:meth:`EpisodeObservations.step`) given its current association.

Under ``candidate_rule="predicted_sinr"`` (and ``"lookahead"``) the serving BS always keeps a slot:
when it is not among the step's zeta best BSs, it takes the last slot (ours; docs/model.md §11,
docs/lookahead.md). Only that case depends on the association; :meth:`EpisodeObservations.step`
builds the replaced slot on the fly.

With ``lookahead_steps`` K > 0 the observation also holds :data:`LOOKAHEAD_KEY`, the IPNN-predicted
rate of each slot's BS along the UAV's current velocity (``Scenario.lookahead_rates``, ours:
docs/lookahead.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import channel
from reqiba_sb3.envs.scenario import Scenario

#: Powers are reported in dBm with this floor: the BS array pattern has exact nulls (0 W).
POWER_FLOOR_DBM = -250.0
#: Keys of one observation, in the order the env returns them (its docstring's table; the Dict space sorts them).
OBSERVATION_KEYS = (
    "height_m",
    "signal_power_dbm",
    "serving",
    "candidate_distance_m",
    "candidate_los",
    "interferer_distance_m",
    "interferer_los",
    "interferer_mask",
    "final_step",
)
#: Key of the look-ahead rates, (zeta, K) float32 (bit/s/Hz), present when ``lookahead_steps`` K > 0.
LOOKAHEAD_KEY = "candidate_lookahead_rate"
#: Observation keys that do not depend on the association (all but ``serving``), per step.
BATCH_KEYS = tuple(k for k in OBSERVATION_KEYS if k != "serving")
#: Keys of the ``(T, zeta)`` per-candidate arrays reported in ``info`` (float64).
INFO_KEYS = ("candidate_sinr", "candidate_distance_m", "candidate_omni_sinr")


def distance_bound_m(config: ReqibaConfig) -> float:
    """Largest horizontal BS-UAV distance of an episode (m), the bound of the observation's distances:
    the area's half diagonal (the farthest BS from the centre) plus the larger of the half diagonal
    and the UAV's farthest excursion from the centre (``config.max_uav_radius_m``).

    :param config: the scenario configuration.
    """
    half_diagonal = config.area_m / math.sqrt(2.0)
    return half_diagonal + max(half_diagonal, config.max_uav_radius_m)


def power_bound_dbm(config: ReqibaConfig) -> float:
    """Upper bound of ``signal_power_dbm`` (dBm): :func:`~reqiba_sb3.envs.channel.max_omni_power_w`
    when |dgamma| >= 1 m (plus 1e-3 dB of rounding), unbounded otherwise.

    :param config: the scenario configuration.
    """
    if abs(config.height_difference_m) >= 1.0:
        return float(channel.to_dbm(channel.max_omni_power_w(config))) + 1e-3
    return math.inf


def power_dbm(power_w: NDArray[np.float64]) -> NDArray[np.float32]:
    """Received power in dBm with the :data:`POWER_FLOOR_DBM` floor (float32), any shape."""
    with np.errstate(divide="ignore"):
        return np.maximum(channel.to_dbm(power_w), POWER_FLOOR_DBM).astype(np.float32)


def observation_keys(config: ReqibaConfig) -> tuple[str, ...]:
    """The keys of an observation of ``config``: :data:`OBSERVATION_KEYS`, then :data:`LOOKAHEAD_KEY` if K > 0."""
    return OBSERVATION_KEYS + ((LOOKAHEAD_KEY,) if config.lookahead_steps > 0 else ())


@dataclass(frozen=True)
class StepCandidates:
    """The candidates of one decision and what the env returns about them.

    :param ids: BS id of each slot, shape (zeta,).
    :param observation: the env observation (a fresh dict of float32 arrays).
    :param info: per-candidate ``info`` entries: ``candidate_bs``, ``candidate_sinr`` (true
        directional SINR, linear), ``candidate_distance_m`` (m), ``candidate_omni_sinr`` (linear),
        and ``candidate_predicted_sinr`` (linear) under ``candidate_rule="predicted_sinr"`` or ``"lookahead"``.
    """

    ids: NDArray[np.intp]
    observation: dict[str, np.ndarray]
    info: dict[str, Any]


@dataclass(frozen=True)
class EpisodeObservations:
    """Per-step candidate arrays of one episode (leading axis T).

    :param scenario: the episode's world.
    :param candidate_ids: BS of each slot, (T, zeta) (the rule's candidates, without the serving slot).
    :param arrays: :data:`BATCH_KEYS` -> float32 arrays with a leading T axis (``height_m`` (T, 1),
        ``signal_power_dbm`` (T, zeta) dBm, ``candidate_distance_m`` (T, zeta) m, ``candidate_los``
        (T, zeta), ``interferer_distance_m`` / ``interferer_los`` / ``interferer_mask`` (T, zeta, xi),
        ``final_step`` (T, 1), and with look-ahead :data:`LOOKAHEAD_KEY` (T, zeta, K) bit/s/Hz).
    :param info: :data:`INFO_KEYS` (and ``candidate_predicted_sinr``) -> float64 (T, zeta) arrays.
    """

    scenario: Scenario
    candidate_ids: NDArray[np.intp]
    arrays: dict[str, np.ndarray]
    info: dict[str, np.ndarray]

    @classmethod
    def build(cls, scenario: Scenario) -> EpisodeObservations:
        """All steps' candidate arrays of ``scenario`` (vectorised)."""
        sc = scenario
        cfg = sc.config
        steps = sc.n_steps
        cand = sc.candidate_ids
        slot, link = sc.interferer_entries
        final = np.zeros((steps, 1), dtype=np.float32)
        final[-1] = 1.0
        distance = np.take_along_axis(sc.horizontal_m, cand, axis=1)

        def interferers(values: np.ndarray | float) -> np.ndarray:
            # (T, zeta, xi) float32, 0 on the empty entries
            out = np.zeros((steps, cfg.n_candidates, cfg.n_interferers), dtype=np.float32)
            out.reshape(-1)[slot] = values
            return out

        arrays = {
            "height_m": np.full((steps, 1), cfg.uav_height_m, dtype=np.float32),
            "signal_power_dbm": power_dbm(np.take_along_axis(sc.omni_power_w, cand, axis=1)),
            "candidate_distance_m": distance.astype(np.float32),
            "candidate_los": np.take_along_axis(sc.los, cand, axis=1).astype(np.float32),
            "interferer_distance_m": interferers(np.take(sc.horizontal_m, link)),
            "interferer_los": interferers(np.take(sc.los, link)),
            "interferer_mask": interferers(1.0),
            "final_step": final,
        }
        if cfg.lookahead_steps > 0:
            rates = np.take_along_axis(sc.lookahead_rates(), cand[:, None, :], axis=2)  # (T, K, zeta)
            arrays[LOOKAHEAD_KEY] = rates.transpose(0, 2, 1).astype(np.float32)
        info = {
            "candidate_sinr": sc.candidate_sinr,
            "candidate_distance_m": distance.astype(np.float32).astype(np.float64),
            "candidate_omni_sinr": np.take_along_axis(sc.omni_sinr, cand, axis=1),
        }
        if cfg.candidate_rule.predicts:
            info["candidate_predicted_sinr"] = np.take_along_axis(sc.predicted_sinr, cand, axis=1)
        return cls(sc, cand, arrays, info)

    def batch(self) -> dict[str, np.ndarray]:
        """The association-independent observation arrays of every step (:data:`BATCH_KEYS`, and
        :data:`LOOKAHEAD_KEY` with look-ahead; leading T axis).

        Row t equals the env's observation at step t (without ``serving``) whenever the rule's
        candidates of step t include the serving BS (always under the paper rule).
        """
        return dict(self.arrays)

    def step(self, t: int, serving_bs: int) -> StepCandidates:
        """The candidates, observation and candidate ``info`` of decision ``t`` for the association ``serving_bs``.

        :param t: step index (0..T-1).
        :param serving_bs: the current association (BS id).
        """
        ids = self.candidate_ids[t].copy()
        cfg = self.scenario.config
        obs: dict[str, Any] = dict.fromkeys(observation_keys(cfg))  # the keys in the env's order
        for k, v in self.arrays.items():
            obs[k] = v[t].copy()
        info = {k: v[t].copy() for k, v in self.info.items()}
        serving = ids == serving_bs
        if cfg.candidate_rule.distinct and not serving.any():
            self._put_serving_last(t, serving_bs, ids, obs, info)
            serving = ids == serving_bs
        obs["serving"] = serving.astype(np.float32)
        info["candidate_bs"] = ids
        return StepCandidates(ids, obs, info)

    def _put_serving_last(
        self, t: int, bs: int, ids: np.ndarray, obs: dict[str, np.ndarray], info: dict[str, np.ndarray]
    ) -> None:
        """Overwrite the last slot with BS ``bs`` (the serving slot of the predicted-SINR rule)."""
        sc = self.scenario
        row_ids, row_mask = sc.interferer_row(t, bs)
        ids[-1] = bs
        obs["signal_power_dbm"][-1] = power_dbm(sc.omni_power_w[t, bs])
        obs["candidate_distance_m"][-1] = np.float32(sc.horizontal_m[t, bs])
        obs["candidate_los"][-1] = np.float32(sc.los[t, bs])
        obs["interferer_distance_m"][-1] = np.where(row_mask, sc.horizontal_m[t, row_ids], 0.0)
        obs["interferer_los"][-1] = row_mask & sc.los[t, row_ids]
        obs["interferer_mask"][-1] = row_mask
        info["candidate_sinr"][-1] = sc.directional_sinr_at(np.asarray(t), np.asarray(bs))
        info["candidate_distance_m"][-1] = float(np.float32(sc.horizontal_m[t, bs]))
        info["candidate_omni_sinr"][-1] = sc.omni_sinr[t, bs]
        info["candidate_predicted_sinr"][-1] = sc.predicted_sinr[t, bs]
        if LOOKAHEAD_KEY in obs:
            obs[LOOKAHEAD_KEY][-1] = sc.lookahead_rates()[t, :, bs]
