"""Episode metrics of any BS sequence, and the statistics of per-episode values.

:func:`episode_metrics` is the one function every scheme is scored with: from the scenario, the
serving BS of each step, the initial association and the handover penalty it gives the same
numbers as the environment's ``info["reqiba_episode"]`` when the sequence was played in the env.
"""

from __future__ import annotations

import math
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


# ---------------------------------------------------------------------- statistics
def mean_ci(values: ArrayLike, level: float = 0.95) -> tuple[float, float]:
    """Mean and half-width of its two-sided Student-t confidence interval.

    Non-finite values are ignored; the half-width is NaN with fewer than 2 finite values.

    :param values: per-episode values.
    :param level: confidence level in (0, 1).
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level={level!r} is out of range: allowed (0, 1)")
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    if x.size == 1:
        return float(x[0]), math.nan
    half = student_t_quantile(0.5 + level / 2.0, x.size - 1) * float(np.std(x, ddof=1)) / math.sqrt(x.size)
    return float(np.mean(x)), half


def student_t_quantile(p: float, df: float) -> float:
    """Quantile of Student's t distribution (inverse CDF), by bisection on the exact CDF.

    :param p: probability in (0, 1).
    :param df: degrees of freedom (> 0).
    """
    if not 0.0 < p < 1.0:
        raise ValueError(f"p={p!r} is out of range: allowed (0, 1)")
    if not df > 0:
        raise ValueError(f"df={df!r} is invalid: expected degrees of freedom > 0")
    if p == 0.5:
        return 0.0
    if p < 0.5:
        return -student_t_quantile(1.0 - p, df)
    lo, hi = 0.0, 1.0
    while student_t_cdf(hi, df) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if student_t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * max(1.0, hi):
            break
    return 0.5 * (lo + hi)


def student_t_cdf(t: float, df: float) -> float:
    """CDF of Student's t distribution: ``1 - I_x(df/2, 1/2) / 2`` with ``x = df / (df + t^2)`` for t >= 0."""
    x = df / (df + t * t)
    tail = 0.5 * _betainc(0.5 * df, 0.5, x)
    return 1.0 - tail if t >= 0 else tail


def _betainc(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta function I_x(a, b) (continued fraction, modified Lentz)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    log_front = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x > (a + 1.0) / (a + b + 2.0):  # the continued fraction converges fast on the other side
        return 1.0 - _betainc(b, a, 1.0 - x)
    tiny = 1e-300
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 500):
        m2 = 2 * m
        for num in (
            m * (b - m) * x / ((a + m2 - 1.0) * (a + m2)),
            -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0)),
        ):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-15:
            break
    return math.exp(log_front) * h / a
