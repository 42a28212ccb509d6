"""Percentile-bootstrap confidence intervals of per-episode results grouped by training seed: the
two-level (hierarchical) bootstrap over training seeds, then episodes (:func:`bootstrap_ci`).

A learned scheme's result varies with the training seed (which model is trained) and with the
episodes it is scored on. The two-level bootstrap resamples both, in the order they arise: each
replicate draws the training seeds with replacement, then for each drawn seed its episodes with
replacement, computes the statistic of each drawn seed's episodes (e.g. its ratio of mean
throughputs) and averages it over the drawn seeds; the 95% CI is the 2.5 and 97.5 percentiles of the
replicates (the percentile interval, Efron & Tibshirani 1993, Ch. 13; two-stage resampling of nested
data: Davison & Hinkley 1997, Sec. 3.8). :func:`group_estimate` is the same statistic on the data as
observed: per seed, then the mean over the seeds. Two designs of the episode level:

- **nested** (``shared_episodes=False``): every seed has its own episodes (the online protocol:
  each model is scored on its own training episodes); each drawn seed's episodes are drawn
  independently;
- **crossed** (``shared_episodes=True``): every seed is scored on the same episodes (the held-out
  protocol: the same held-out worlds for every model); one draw of episode indices per replicate
  serves every drawn seed, so the shared worlds count once, not once per seed.

``resample_groups=False`` keeps the groups fixed and resamples only episodes (a stratified
bootstrap): the episode-level CI, which is also what the two-level one gives with a single group.
With identical groups the two-level CI equals the episode-level one in distribution (drawing
among identical seeds changes nothing).

Ours: NumPy under a fixed generator seed (deterministic, vectorised; the replicates are computed
in chunks of at most :data:`CHUNK_ELEMENTS` drawn episodes; each drawn seed's means are counts of draws
per episode times the values, one ``np.bincount`` per chunk and one matrix product per seed).
``scipy.stats.bootstrap`` does not fit: it resamples the observations of one or more independent (or
paired) samples, with no two-stage resampling of groups and then observations within each drawn group.
With few groups the percentile interval is narrow: the bootstrap variance of a mean over S drawn seeds is (S - 1)/S
of the plug-in estimate, and its quantiles only span combinations of the S observed seeds, so
three seeds give a rough CI and the number of seeds should be reported beside it.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from reqiba_sb3.common.checks import check_int, check_number, check_seed
from reqiba_sb3.common.errors import ReqibaValueError

#: Bootstrap replicates by default.
DEFAULT_RESAMPLES = 2000
#: Seed of the NumPy generator by default (every CI is deterministic).
DEFAULT_BOOTSTRAP_SEED = 0
#: Most episode draws per chunk (replicates x groups x episodes), bounding memory (~100 MB).
CHUNK_ELEMENTS = 4_000_000

#: A statistic: column means of one seed's episodes, shape (R, columns) -> (R, m) values (vectorised over R rows).
Statistic = Callable[[np.ndarray], np.ndarray]


def group_estimate(values: ArrayLike, statistic: Statistic) -> np.ndarray:
    """The statistic of each group's episodes as observed (column means over its episodes, NaN entries
    left out), averaged over the groups (groups whose statistic is NaN left out): shape (M,).

    :param values: shape (G groups, N episodes per group, K columns), as :func:`bootstrap_ci`.
    :param statistic: as :func:`bootstrap_ci`.
    """
    x = _checked_values(values)
    finite = np.isfinite(x)
    counts = finite.sum(axis=1)
    sums = np.where(finite, x, 0.0).sum(axis=1)
    means = np.divide(sums, counts, out=np.full(sums.shape, math.nan), where=counts > 0)
    per_group = _apply(statistic, means)
    return _nanmean(per_group, axis=0)


def bootstrap_ci(
    values: ArrayLike,
    statistic: Statistic,
    *,
    resample_groups: bool = True,
    shared_episodes: bool = False,
    level: float = 0.95,
    n_resamples: int = DEFAULT_RESAMPLES,
    seed: int = DEFAULT_BOOTSTRAP_SEED,
) -> tuple[np.ndarray, np.ndarray]:
    """Percentile-bootstrap CI of ``statistic`` of per-episode values grouped by training seed.

    Each replicate draws ``G`` groups with replacement (if ``resample_groups`` and ``G > 1``; else
    every group once), then ``N`` episodes with replacement within each drawn group (the same
    indices for every group if ``shared_episodes``), applies ``statistic`` to the column means of
    each drawn group's ``N`` drawn episodes and averages the result over the ``G`` drawn groups (as
    :func:`group_estimate` does with the observed data). NaN entries are left out of their column's
    mean (a ratio whose reference was 0); a drawn group whose statistic is NaN is left out of the
    average, a replicate with none gives NaN, and the percentiles ignore NaN replicates.

    :param values: shape (G groups, N episodes per group, K columns), e.g. per-episode throughput,
        reference throughput and handover rate of each training seed's episodes.
    :param statistic: maps column means of a group's episodes, shape (R, K), to shape (R, M)
        (e.g. ``means[:, 0] / means[:, 1]`` for a ratio of means); it must be vectorised over R.
    :param resample_groups: draw the groups with replacement (two-level) or keep them (episode level).
    :param shared_episodes: the groups were scored on the same N episodes, in the same order
        (crossed design); False: each group has its own episodes (nested design).
    :param level: confidence level in (0, 1).
    :param n_resamples: bootstrap replicates, >= 1.
    :param seed: seed of the NumPy generator, >= 0.
    :return: (low, high), each of shape (M,).
    """
    x = _checked_values(values)
    check_number("level", level, "float", 0.0, 1.0, False, False)
    check_int("n_resamples", n_resamples, 1)
    check_seed("seed", seed)
    rng = np.random.default_rng(seed)
    groups, episodes, columns = x.shape
    finite = np.isfinite(x)
    filled = np.where(finite, x, 0.0)
    present = finite.astype(np.float64)
    draw_groups = resample_groups and groups > 1
    chunk = max(1, CHUNK_ELEMENTS // (groups * episodes))
    stats = []
    for start in range(0, n_resamples, chunk):
        b = min(chunk, n_resamples - start)
        if draw_groups:
            g = rng.integers(0, groups, size=(b, groups))
        else:
            g = np.broadcast_to(np.arange(groups)[None, :], (b, groups))
        e = rng.integers(0, episodes, size=(b, 1 if shared_episodes else groups, episodes))
        # how often each (replicate, drawn slot) drew each episode of its group: one bincount over the draws
        slots = np.arange(b * groups).reshape(b, groups, 1)
        flat = (slots * episodes + e).ravel()
        weights = np.bincount(flat, minlength=b * groups * episodes).reshape(b * groups, episodes).astype(np.float64)
        drawn = g.reshape(b * groups)
        sums = np.empty((b * groups, columns))
        counts = np.empty((b * groups, columns))
        for group in range(groups):
            rows = drawn == group
            sums[rows] = weights[rows] @ filled[group]
            counts[rows] = weights[rows] @ present[group]
        means = np.divide(sums, counts, out=np.full(sums.shape, math.nan), where=counts > 0)
        per_slot = _apply(statistic, means)
        stats.append(_nanmean(per_slot.reshape(b, groups, -1), axis=1))
    replicates = np.concatenate(stats, axis=0)
    tail = 100.0 * (1.0 - level) / 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column gives NaN bounds
        low, high = np.nanpercentile(replicates, [tail, 100.0 - tail], axis=0)
    return np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)


def _checked_values(values: ArrayLike) -> np.ndarray:
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 3 or 0 in x.shape:
        raise ReqibaValueError(
            f"values has shape {x.shape}: expected (groups, episodes, columns), each at least 1 long"
        )
    if np.isinf(x).any():
        raise ReqibaValueError("values holds an infinite entry: allowed finite numbers or NaN (left out)")
    return x


def _apply(statistic: Statistic, means: np.ndarray) -> np.ndarray:
    out = np.asarray(statistic(means), dtype=np.float64)
    if out.ndim != 2 or out.shape[0] != means.shape[0]:
        raise ValueError(
            f"statistic returned shape {out.shape}: expected ({means.shape[0]}, M) for means of shape {means.shape}"
        )
    return out


def _nanmean(x: np.ndarray, axis: int) -> np.ndarray:
    finite = np.isfinite(x)
    counts = finite.sum(axis=axis)
    sums = np.where(finite, x, 0.0).sum(axis=axis)
    return np.divide(sums, counts, out=np.full(sums.shape, math.nan), where=counts > 0)
