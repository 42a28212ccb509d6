"""Episode metrics of any BS sequence (their statistics over episodes: :mod:`reqiba_sb3.evaluation.statistics`).

:func:`episode_metrics` is the one function every scheme is scored with: from the scenario, the
serving BS of each step, the initial association and the handover penalty it gives the same
numbers as the environment's ``info["reqiba_episode"]`` when the sequence was played in the env.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.envs import Scenario, channel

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
        return asdict(self)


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
    tau = cfg.handover_penalty if handover_penalty is None else float(handover_penalty)
    if not 0.0 <= tau <= 1.0:
        raise ValueError(f"handover_penalty={handover_penalty!r} is out of range: allowed [0, 1]")
    integer = isinstance(initial_bs, int | np.integer) and not isinstance(initial_bs, bool)
    if initial_bs is not None and not (integer and 0 <= initial_bs < scenario.n_bs):
        raise ValueError(f"initial_bs={initial_bs!r} is invalid: allowed None or a BS id in 0..{scenario.n_bs - 1}")
    s = scenario.checked_ids(np.asarray(bs_ids))
    sinr = scenario.served_sinr(s)
    rate = channel.rate(sinr)
    ho = handover_flags(s, initial_bs)
    reward = np.where(ho, tau * rate, rate)
    with np.errstate(divide="ignore"):
        sinr_db = 10.0 * np.log10(sinr)
    handovers = int(np.sum(ho))
    return EpisodeMetrics(
        throughput=float(np.sum(reward)),
        rate=float(np.sum(rate)),
        handovers=handovers,
        handover_rate_per_min=60.0 * handovers / cfg.episode_duration_s,
        mean_sinr_db=float(np.mean(sinr_db)),
        steps=int(s.shape[0]),
    )
