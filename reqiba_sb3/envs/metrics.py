"""Episode metrics of any BS sequence: the one owner of an episode's totals.

:func:`episode_metrics` is the one function every scheme is scored with (from the scenario, the
serving BS of each step, the initial association and the handover penalty), and the environment's
``info["reqiba_episode"]`` is :func:`episode_summary`: the same function applied to the BSs the
env played and to closest-BS association on the same episode. The totals follow the paper's
reward (Section IV.A; docs/model.md §8). Their statistics over episodes are
:mod:`reqiba_sb3.evaluation.statistics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.common.checks import check_int, check_number
from reqiba_sb3.envs import channel
from reqiba_sb3.envs.scenario import Scenario

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EpisodeMetrics:
    """Totals of one episode.

    :param throughput: sum of the rewards, penalised on handovers (bit/s/Hz summed over steps).
    :param rate: penalty-free sum of log2(1 + SINR) (bit/s/Hz summed over steps).
    :param handovers: number of steps whose BS differs from the previous association.
    :param handover_rate_per_min: ``60 * handovers / (T * step_s)`` (1/min).
    :param mean_sinr_db: mean over steps of the SINR in dB (-inf if some SINR is 0).
    :param steps: T.
    """

    throughput: float
    rate: float
    handovers: int
    handover_rate_per_min: float
    mean_sinr_db: float
    steps: int

    def to_dict(self) -> dict[str, float | int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def served_sinr(scenario: Scenario, bs_ids: ArrayLike) -> FloatArray:
    """Directional SINR of the given serving BS at each step, shape (T,) (linear): :meth:`Scenario.served_sinr`.

    :param scenario: the episode's world.
    :param bs_ids: serving BS of each step, shape (T,).
    """
    return scenario.served_sinr(np.asarray(bs_ids))


def handover_flags(bs_ids: ArrayLike, initial_bs: int | None) -> NDArray[np.bool_]:
    """True at the steps whose BS differs from the previous association, shape (T,).

    :param bs_ids: serving BS of each step, shape (T,).
    :param initial_bs: association before the first step; None: the first step is not a handover.
    """
    s = np.asarray(bs_ids)
    first = s[:1] if initial_bs is None else np.array([initial_bs])
    return s != np.concatenate([first, s[:-1]])


def episode_metrics(
    scenario: Scenario,
    bs_ids: ArrayLike,
    initial_bs: int | None,
    handover_penalty: float | None = None,
) -> EpisodeMetrics:
    """Metrics of one episode played with the given BS sequence.

    :param scenario: the episode's world.
    :param bs_ids: serving BS of each step, shape (T,), ids in 0..N-1.
    :param initial_bs: association before the first decision (a first decision that differs is a
        handover), or None (no penalty on the first step).
    :param handover_penalty: tau in [0, 1]; the scenario config's value if None.
    """
    cfg = scenario.config
    tau = (
        cfg.handover_penalty
        if handover_penalty is None
        else check_number("handover_penalty", handover_penalty, "float", 0.0, 1.0)
    )
    check_int("initial_bs", initial_bs, 0, scenario.n_bs - 1, allow_none=True, note="(a BS id)")
    s = scenario.checked_ids(np.asarray(bs_ids))
    return link_metrics(scenario.served_sinr(s), handover_flags(s, initial_bs), tau, cfg.episode_duration_s)


def link_metrics(
    sinr: ArrayLike, handover: ArrayLike, handover_penalty: float, episode_duration_s: float
) -> EpisodeMetrics:
    """The totals of one episode from the SINR of its links and its handover steps: the reward of a
    step is ``log2(1 + SINR)``, times ``handover_penalty`` on a handover step.

    :param sinr: directional SINR of the serving link at each step, shape (T,) (linear).
    :param handover: True at the handover steps, shape (T,).
    :param handover_penalty: tau in [0, 1].
    :param episode_duration_s: T * step_s (s), for the handover rate.
    """
    sinr = np.asarray(sinr, dtype=np.float64)
    ho = np.asarray(handover, dtype=bool)
    rate = channel.rate(sinr)
    reward = np.where(ho, handover_penalty * rate, rate)
    with np.errstate(divide="ignore"):
        sinr_db = 10.0 * np.log10(sinr)
    handovers = int(np.count_nonzero(ho))
    return EpisodeMetrics(
        throughput=float(np.sum(reward)),
        rate=float(np.sum(rate)),
        handovers=handovers,
        handover_rate_per_min=60.0 * handovers / episode_duration_s,
        mean_sinr_db=float(np.mean(sinr_db)),
        steps=int(sinr.shape[0]),
    )


_CLOSEST_KEYS = ("throughput", "rate", "handovers", "handover_rate_per_min", "mean_sinr_db")


def episode_summary(scenario: Scenario, sinr: ArrayLike, handover: ArrayLike, initial_bs: int) -> dict[str, float]:
    """The env's episode summary (floats): the :func:`link_metrics` of the links played (``throughput``,
    ``rate``, ``handovers``, ``handover_rate_per_min``, ``mean_sinr_db``, ``steps``), the same but
    ``steps`` with the prefix ``closest_`` for closest-BS association from the same initial
    association, and ``normalised_throughput`` = throughput / closest_throughput (NaN if the latter is 0).

    :param scenario: the episode's world (its config gives tau and the duration).
    :param sinr: directional SINR of the link played at each step, shape (T,) (linear): the SINR the
        env's rewards were computed from.
    :param handover: True at the steps played with a handover, shape (T,).
    :param initial_bs: association before the first decision.
    """
    cfg = scenario.config
    played = link_metrics(sinr, handover, cfg.handover_penalty, cfg.episode_duration_s)
    closest_ho = handover_flags(scenario.closest_ids, initial_bs)
    closest = link_metrics(scenario.closest_sinr, closest_ho, cfg.handover_penalty, cfg.episode_duration_s)
    summary = {key: float(value) for key, value in played.to_dict().items()}
    summary.update({f"closest_{key}": float(getattr(closest, key)) for key in _CLOSEST_KEYS})
    c_tp = closest.throughput
    summary["normalised_throughput"] = played.throughput / c_tp if c_tp > 0 else math.nan
    return summary
