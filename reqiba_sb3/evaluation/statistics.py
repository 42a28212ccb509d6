"""The one summary rule of every result table (:func:`summarise`): per training seed, ratios of means over
its episodes; across seeds, their mean with a two-level 95% bootstrap CI.

``reqiba evaluate`` (:func:`~reqiba_sb3.evaluation.runner.evaluate_schemes`), the demo, the sweeps' tables
(:func:`~reqiba_sb3.experiments.sweep.aggregation.aggregate_value`) and their HParams sessions, the
look-ahead report and the paired and candidate tables all make their rows with :func:`summarise`, into the
:data:`STAT_COLUMNS`. Its input is one scheme's per-episode records, grouped by training seed (one group
for a single model or a deterministic baseline), each with the reference scheme's and the exact optimum's
throughput on that same episode.

Definitions (ours; the paper normalises by the closest BS and does not say which statistic it plots,
docs/reproduction/ambiguities.md, A12):

- ``fraction_of_optimum_ratio_of_means``: per seed, the sum of the scheme's throughput over the sum of the
  exact optimum's on the same episodes; then the mean over the seeds;
- ``normalised_throughput_ratio_of_means``: the same with the reference scheme (the closest BS unless
  told otherwise) instead of the optimum;
- ``throughput_mean``, ``handover_rate_per_min_mean``: per seed the mean over its episodes, then the mean
  over the seeds;
- ``*_mean_of_ratios``, ``*_median_of_ratios``: the mean (per seed, then over the seeds) and the median
  (over every episode) of the per-episode ratios, extras: a few episodes where the reference is near 0
  dominate the mean of ratios;
- ``*_ci95_low`` / ``*_ci95_high``: the 95% percentile-bootstrap interval of the statistic
  (:func:`~reqiba_sb3.evaluation.bootstrap.bootstrap_ci`): the seeds drawn with replacement, then the
  episodes within each drawn seed (the same episode draw for every seed when they were scored on the same
  episodes); with one seed, or with the seeds kept (a baseline), over the episodes only.

The same words and the same interval appear in every table header and docs page (:data:`COLUMN_TITLES`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from reqiba_sb3.common.checks import check_number
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.evaluation.bootstrap import DEFAULT_BOOTSTRAP_SEED, DEFAULT_RESAMPLES, bootstrap_ci, group_estimate

#: Statistics with a bootstrap CI, in table order: the robust ones first (throughput, fraction of the
#: optimum as a ratio of means, handover rate), then the normalised throughput.
CI_STATISTICS: tuple[str, ...] = (
    "throughput_mean",
    "fraction_of_optimum_ratio_of_means",
    "handover_rate_per_min_mean",
    "normalised_throughput_ratio_of_means",
    "normalised_throughput_mean_of_ratios",
)


def _with_ci(name: str) -> tuple[str, str, str]:
    return name, f"{name}_ci95_low", f"{name}_ci95_high"


#: Columns of :func:`summarise` (units: throughputs and rates in bit/s/Hz summed over an episode, handover
#: rates in 1/min, SINR in dB; ratios are dimensionless): episodes per seed, then :data:`CI_STATISTICS`
#: each with its CI, the median of per-episode ratios beside the normalised throughput, then extras.
STAT_COLUMNS: tuple[str, ...] = (
    "episodes",
    *_with_ci("throughput_mean"),
    *_with_ci("fraction_of_optimum_ratio_of_means"),
    *_with_ci("handover_rate_per_min_mean"),
    *_with_ci("normalised_throughput_ratio_of_means"),
    "normalised_throughput_median_of_ratios",
    *_with_ci("normalised_throughput_mean_of_ratios"),
    "fraction_of_optimum_mean_of_ratios",
    "rate_mean",
    "handovers_mean",
    "mean_sinr_db_mean",
)

#: The words every table and page uses for the statistics (``{ref}``: the reference scheme).
COLUMN_TITLES: dict[str, str] = {
    "throughput_mean": "throughput (bit/s/Hz)",
    "fraction_of_optimum_ratio_of_means": "throughput / optimum (ratio of means)",
    "handover_rate_per_min_mean": "handovers / min",
    "normalised_throughput_ratio_of_means": "throughput / {ref} (ratio of means)",
    "normalised_throughput_median_of_ratios": "throughput / {ref} (median of ratios)",
    "normalised_throughput_mean_of_ratios": "throughput / {ref} (mean of ratios)",
    "fraction_of_optimum_mean_of_ratios": "throughput / optimum (mean of ratios)",
    "mean_sinr_db_mean": "mean SINR (dB)",
}
#: How every table states its intervals.
CI_NOTE = (
    "[low, high] = 95% percentile-bootstrap interval (training seeds drawn with replacement, then the "
    "episodes within each drawn seed; one seed or a baseline: the episodes only)"
)

#: The summary rule as the settings hash of a results file sees it (:mod:`reqiba_sb3.common.provenance`):
#: change the rule, its columns or its bootstrap, and every results file made by the old rule is stale.
SUMMARY_RULE: dict[str, Any] = {
    "rule": "per training seed ratios of means over its episodes; mean over the seeds; two-level percentile bootstrap",
    "format": 1,
    "columns": list(STAT_COLUMNS),
    "resamples": DEFAULT_RESAMPLES,
    "level": 0.95,
    "bootstrap_seed": DEFAULT_BOOTSTRAP_SEED,
}

#: Per-episode fields :func:`summarise` reads from each record (besides the reference's and the optimum's).
RECORD_FIELDS: tuple[str, ...] = ("throughput", "rate", "handovers", "handover_rate_per_min", "mean_sinr_db")

# columns of the values the bootstrap resamples, and how CI_STATISTICS follow from their means
_THR, _THR_REF, _REF, _THR_OPT, _OPT, _HO, _NORM = range(7)


def _statistics(means: np.ndarray) -> np.ndarray:
    """:data:`CI_STATISTICS` of one seed's column means (R, 7) -> (R, 5)."""

    def ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
        return np.divide(num, den, out=np.full(num.shape, math.nan), where=np.isfinite(den) & (den > 0))

    return np.stack(
        [
            means[:, _THR],
            ratio(means[:, _THR_OPT], means[:, _OPT]),
            means[:, _HO],
            ratio(means[:, _THR_REF], means[:, _REF]),
            means[:, _NORM],
        ],
        axis=1,
    )


def ratios(numerator: ArrayLike, denominator: ArrayLike) -> np.ndarray:
    """Element-wise ``numerator / denominator``, NaN where the denominator is not a positive finite number."""
    num = np.asarray(numerator, dtype=np.float64)
    den = np.asarray(denominator, dtype=np.float64)
    ok = np.isfinite(den) & (den > 0)
    return np.divide(num, den, out=np.full(np.broadcast(num, den).shape, math.nan), where=ok)


def summarise(
    groups: Sequence[Sequence[Mapping[str, Any]]],
    *,
    reference: str = "closest_throughput",
    optimum: str = "optimum_throughput",
    resample_groups: bool = True,
    shared_episodes: bool = False,
    n_resamples: int = DEFAULT_RESAMPLES,
    seed: int = DEFAULT_BOOTSTRAP_SEED,
) -> dict[str, float | int]:
    """The :data:`STAT_COLUMNS` of one scheme's per-episode records, grouped by training seed (the module
    docstring gives every definition).

    :param groups: one sequence of records per training seed, each as long (a single model or a
        deterministic baseline: one group); a record has the :data:`RECORD_FIELDS` (throughputs in
        bit/s/Hz summed over the episode, handover rate in 1/min, SINR in dB), the reference's throughput
        under ``reference`` and the optimum's under ``optimum`` on the same episode (NaN where unknown:
        those episodes are left out of that ratio, its numerator and denominator alike).
    :param reference: record key of the reference throughput (default: the closest BS's).
    :param optimum: record key of the exact optimum's throughput.
    :param resample_groups: draw the groups with replacement (two-level: training seeds of a learned
        scheme) or keep them (the episodes of a baseline's groups only).
    :param shared_episodes: every group was scored on the same episodes in the same order (held-out).
    :param n_resamples: bootstrap replicates.
    :param seed: seed of the bootstrap's generator (every CI is deterministic).
    """
    if not groups or any(len(g) == 0 for g in groups):
        raise ReqibaValueError("groups is empty or holds an empty group: summarise at least one episode per seed")
    sizes = {len(g) for g in groups}
    if len(sizes) != 1:
        raise ReqibaValueError(
            f"the training seeds have different episode counts {sorted(len(g) for g in groups)}: the summary "
            "needs as many per seed"
        )

    def col(key: str) -> np.ndarray:
        return np.array([[r[key] for r in g] for g in groups], dtype=np.float64)

    thr, ref, opt = col("throughput"), col(reference), col(optimum)
    ref_ok = np.isfinite(ref) & (ref > 0)
    opt_ok = np.isfinite(opt) & (opt > 0)
    norm = ratios(thr, ref)
    values = np.stack(
        [
            thr,
            np.where(ref_ok, thr, math.nan),
            np.where(ref_ok, ref, math.nan),
            np.where(opt_ok, thr, math.nan),
            np.where(opt_ok, opt, math.nan),
            col("handover_rate_per_min"),
            norm,
        ],
        axis=2,
    )
    point = group_estimate(values, _statistics)
    low, high = bootstrap_ci(
        values,
        _statistics,
        resample_groups=resample_groups,
        shared_episodes=shared_episodes,
        n_resamples=n_resamples,
        seed=seed,
    )
    out: dict[str, float | int] = {"episodes": sizes.pop()}
    for i, name in enumerate(CI_STATISTICS):
        out[name] = float(point[i])
        out[f"{name}_ci95_low"] = float(low[i])
        out[f"{name}_ci95_high"] = float(high[i])
    frac = ratios(thr, opt)

    def seed_mean(x: np.ndarray) -> float:
        return float(group_estimate(x[:, :, None], lambda m: m)[0])

    finite = norm[np.isfinite(norm)]
    out["normalised_throughput_median_of_ratios"] = float(np.median(finite)) if finite.size else math.nan
    out["fraction_of_optimum_mean_of_ratios"] = seed_mean(frac)
    out["rate_mean"] = seed_mean(col("rate"))
    out["handovers_mean"] = seed_mean(col("handovers"))
    out["mean_sinr_db_mean"] = seed_mean(col("mean_sinr_db"))
    return {k: out[k] for k in STAT_COLUMNS}


def mean_ci(values: ArrayLike, level: float = 0.95) -> tuple[float, float]:
    """Mean and half-width of its two-sided Student-t confidence interval (``scipy.stats.t.ppf``), for the
    bench scripts' paired differences; result tables use :func:`summarise`'s bootstrap intervals.

    Non-finite values are ignored; the half-width is NaN with fewer than 2 finite values.

    :param values: the values.
    :param level: confidence level in (0, 1).
    """
    check_number("level", level, "float", 0.0, 1.0, False, False)
    x = np.asarray(values, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    if x.size == 1:
        return float(x[0]), math.nan
    # Imported where used: scipy.stats takes about a second to import, which importing the evaluation
    # package (for every ``reqiba`` command and the torch-free import) must not.
    from scipy import stats

    quantile = float(stats.t.ppf(0.5 + level / 2.0, x.size - 1))
    return float(np.mean(x)), quantile * float(np.std(x, ddof=1)) / math.sqrt(x.size)


def column_title(name: str, reference: str = "closest BS") -> str:
    """The words of a statistic's column in every table (:data:`COLUMN_TITLES`), with the reference's name."""
    return COLUMN_TITLES[name].format(ref=reference)
