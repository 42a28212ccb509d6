"""Statistics of per-episode records: the one summary of a scheme's episodes (:func:`summarise`).

``reqiba evaluate`` (:func:`~reqiba_sb3.evaluation.runner.evaluate_schemes`), the sweeps'
tables (:func:`~reqiba_sb3.experiments.sweep.aggregation.aggregate_value`), the sweeps' HParams sessions
and the demo all summarise a scheme's episodes with :func:`summarise`, into the
:data:`STAT_COLUMNS`. Its inputs are per-episode records that carry the scheme's ratios to a
reference scheme and to the optimum played on the same episode (:func:`ratios`).

Definitions (the paper normalises by the closest BS; these statistics are this project's):
``normalised_throughput_*`` summarise the per-episode ratios scheme / reference (their mean is the
normalised throughput of docs/model.md §8; it is sensitive to the few episodes where the reference is near 0, hence
the median); ``throughput_ratio_of_means`` is the mean scheme throughput over the mean reference
throughput; ``fraction_of_optimum_*`` summarise the per-episode ratios to the optimum; ``*_ci95`` are
half-widths of two-sided 95% Student-t confidence intervals of the mean (:func:`mean_ci`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from reqiba_sb3.common.checks import check_number
from reqiba_sb3.common.errors import ReqibaValueError

#: Columns of :func:`summarise` (units: throughputs and rates in bit/s/Hz summed over an episode,
#: handover rates in 1/min, SINR in dB; ratios are dimensionless).
STAT_COLUMNS: tuple[str, ...] = (
    "episodes",
    "throughput_mean",
    "throughput_ci95",
    "rate_mean",
    "normalised_throughput_mean",
    "normalised_throughput_ci95",
    "normalised_throughput_median",
    "throughput_ratio_of_means",
    "handovers_mean",
    "handover_rate_per_min_mean",
    "handover_rate_per_min_ci95",
    "fraction_of_optimum_mean",
    "fraction_of_optimum_ci95",
    "mean_sinr_db_mean",
)


def mean_ci(values: ArrayLike, level: float = 0.95) -> tuple[float, float]:
    """Mean and half-width of its two-sided Student-t confidence interval (``scipy.stats.t.ppf``).

    Non-finite values are ignored; the half-width is NaN with fewer than 2 finite values.

    :param values: per-episode values.
    :param level: confidence level in (0, 1).
    """
    check_number("level", level, "float", 0.0, 1.0, False, False)
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    if x.size == 1:
        return float(x[0]), math.nan
    from scipy import stats  # imported on first use: scipy.stats takes about a second to import

    quantile = float(stats.t.ppf(0.5 + level / 2.0, x.size - 1))
    return float(np.mean(x)), quantile * float(np.std(x, ddof=1)) / math.sqrt(x.size)


def ratios(numerator: ArrayLike, denominator: ArrayLike) -> np.ndarray:
    """Element-wise ``numerator / denominator``, NaN where the denominator is not a positive finite number."""
    num = np.asarray(numerator, dtype=np.float64)
    den = np.asarray(denominator, dtype=np.float64)
    ok = np.isfinite(den) & (den > 0)
    return np.divide(num, den, out=np.full(np.broadcast(num, den).shape, math.nan), where=ok)


def with_ratios(records: Sequence[Mapping[str, Any]], reference: ArrayLike, optimum: ArrayLike) -> list[dict[str, Any]]:
    """Copies of per-episode records with their ``normalised_throughput`` (``throughput`` / the reference's)
    and ``fraction_of_optimum`` (``throughput`` / the optimum's), the inputs of :func:`summarise`.

    :param records: mappings with ``throughput`` (bit/s/Hz summed over the episode).
    :param reference: the reference scheme's throughput on each episode (same order and units).
    :param optimum: the optimum's throughput on each episode (NaN where unknown).
    """
    thr = [r["throughput"] for r in records]
    return [
        {**r, "normalised_throughput": float(n), "fraction_of_optimum": float(f)}
        for r, n, f in zip(records, ratios(thr, reference), ratios(thr, optimum), strict=True)
    ]


def summarise(records: Sequence[Mapping[str, Any]], reference: ArrayLike | None = None) -> dict[str, float | int]:
    """The :data:`STAT_COLUMNS` of one scheme's per-episode records.

    :param records: one mapping per episode with ``throughput`` and ``rate`` (bit/s/Hz summed over the
        episode), ``handovers``, ``handover_rate_per_min`` (1/min), ``mean_sinr_db`` (dB), and the episode's
        ratios to the reference scheme and to the optimum on the same episode, ``normalised_throughput``
        and ``fraction_of_optimum`` (NaN where unknown; see :func:`ratios`).
    :param reference: the reference scheme's throughput on each of those episodes (same order and units),
        for the ratio of means; default: each record's ``closest_throughput``.
    """
    if not records:
        raise ReqibaValueError("records is empty: summarise at least one episode")

    def col(key: str) -> np.ndarray:
        return np.array([r[key] for r in records], dtype=np.float64)

    ref = col("closest_throughput") if reference is None else np.asarray(reference, dtype=np.float64)
    if ref.shape != (len(records),):
        raise ReqibaValueError(f"reference needs one throughput per record ({len(records)}), got shape {ref.shape}")
    normalised = col("normalised_throughput")
    finite = normalised[np.isfinite(normalised)]
    t_mean, t_ci = mean_ci(col("throughput"))
    norm, norm_ci = mean_ci(normalised)
    ho, ho_ci = mean_ci(col("handover_rate_per_min"))
    frac, frac_ci = mean_ci(col("fraction_of_optimum"))
    return {
        "episodes": len(records),
        "throughput_mean": t_mean,
        "throughput_ci95": t_ci,
        "rate_mean": float(np.mean(col("rate"))),
        "normalised_throughput_mean": norm,
        "normalised_throughput_ci95": norm_ci,
        "normalised_throughput_median": float(np.median(finite)) if finite.size else math.nan,
        "throughput_ratio_of_means": float(ratios(t_mean, np.mean(ref))),
        "handovers_mean": float(np.mean(col("handovers"))),
        "handover_rate_per_min_mean": ho,
        "handover_rate_per_min_ci95": ho_ci,
        "fraction_of_optimum_mean": frac,
        "fraction_of_optimum_ci95": frac_ci,
        "mean_sinr_db_mean": mean_ci(col("mean_sinr_db"))[0],
    }
