"""Percentile-bootstrap confidence intervals of per-episode results grouped by training seed: the
two-level (hierarchical) bootstrap over training seeds, then episodes (:func:`bootstrap_ci`).

A learned scheme's result varies with the training seed (which model is trained) and with the
episodes it is scored on. The two-level bootstrap resamples both, in the order they arise: each
replicate draws the training seeds with replacement, then for each drawn seed its episodes with
replacement, pools the drawn episodes and computes the statistic; the 95% CI is the 2.5 and 97.5
percentiles of the replicates (the percentile interval, Efron & Tibshirani 1993, Ch. 13;
two-stage resampling of nested data: Davison & Hinkley 1997, Sec. 3.8). Two designs of the
episode level:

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
in chunks of at most :data:`CHUNK_ELEMENTS` drawn episodes; the pooled means are counts of draws
per episode times the values, one ``np.bincount`` and one matrix product per chunk). ``scipy.stats.bootstrap`` does not
fit: it resamples the observations of one or more independent (or paired) samples, with no
two-stage resampling of groups and then observations within each drawn group. With few groups the
percentile interval is narrow: the bootstrap variance of a mean over S drawn seeds is (S - 1)/S
of the plug-in estimate, and its quantiles only span combinations of the S observed seeds, so
three seeds give a rough CI and the number of seeds should be reported beside it.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from reqiba_sb3.common.checks import check_int, check_number
from reqiba_sb3.common.errors import ReqibaValueError

#: Bootstrap replicates by default.
DEFAULT_RESAMPLES = 2000
#: Seed of the NumPy generator by default (every CI is deterministic).
DEFAULT_BOOTSTRAP_SEED = 0
#: Most episode draws per chunk (replicates x groups x episodes), bounding memory (~100 MB).
CHUNK_ELEMENTS = 4_000_000

#: A statistic: column means of one replicate's pooled episodes, shape (B, columns) -> (B, m) values.
Statistic = Callable[[np.ndarray], np.ndarray]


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
    indices for every group if ``shared_episodes``), and applies ``statistic`` to the column means
    of the ``G x N`` drawn episodes. NaN entries are left out of their column's mean (a ratio whose
    reference was 0); a replicate whose column has no finite entry gives NaN there, and the
    percentiles ignore NaN replicates.

    :param values: shape (G groups, N episodes per group, K columns), e.g. per-episode throughput,
        reference throughput and handover rate of each training seed's episodes.
    :param statistic: maps the column means of each replicate, shape (B, K), to shape (B, M)
        (e.g. ``means[:, 0] / means[:, 1]`` for a ratio of means); it must be vectorised over B.
    :param resample_groups: draw the groups with replacement (two-level) or keep them (episode level).
    :param shared_episodes: the groups were scored on the same N episodes, in the same order
        (crossed design); False: each group has its own episodes (nested design).
    :param level: confidence level in (0, 1).
    :param n_resamples: bootstrap replicates, >= 1.
    :param seed: seed of the NumPy generator, >= 0.
    :return: (low, high), each of shape (M,).
    """
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 3 or 0 in x.shape:
        raise ReqibaValueError(
            f"values has shape {x.shape}: expected (groups, episodes, columns), each at least 1 long"
        )
    if np.isinf(x).any():
        raise ReqibaValueError("values holds an infinite entry: allowed finite numbers or NaN (left out)")
    check_number("level", level, "float", 0.0, 1.0, False, False)
    check_int("n_resamples", n_resamples, 1)
    check_int("seed", seed, 0)
    rng = np.random.default_rng(seed)
    groups, episodes, columns = x.shape
    finite = np.isfinite(x)
    filled = np.where(finite, x, 0.0).reshape(groups * episodes, columns)
    present = finite.astype(np.float64).reshape(groups * episodes, columns)
    draw_groups = resample_groups and groups > 1
    chunk = max(1, CHUNK_ELEMENTS // (groups * episodes))
    stats = []
    for start in range(0, n_resamples, chunk):
        b = min(chunk, n_resamples - start)
        if draw_groups:
            g = rng.integers(0, groups, size=(b, groups, 1))
        else:
            g = np.broadcast_to(np.arange(groups)[None, :, None], (b, groups, 1))
        e = rng.integers(0, episodes, size=(b, 1 if shared_episodes else groups, episodes))
        # how often each replicate drew each (group, episode): one bincount over the drawn indices
        flat = (np.arange(b)[:, None, None] * groups + g) * episodes + e
        weights = (
            np.bincount(flat.ravel(), minlength=b * groups * episodes).reshape(b, groups * episodes).astype(np.float64)
        )
        counts = weights @ present
        means = np.divide(weights @ filled, counts, out=np.full((b, columns), math.nan), where=counts > 0)
        out = np.asarray(statistic(means), dtype=np.float64)
        if out.ndim != 2 or out.shape[0] != b:
            raise ValueError(
                f"statistic returned shape {out.shape}: expected ({b}, M) for means of shape {means.shape}"
            )
        stats.append(out)
    replicates = np.concatenate(stats, axis=0)
    tail = 100.0 * (1.0 - level) / 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column gives NaN bounds
        low, high = np.nanpercentile(replicates, [tail, 100.0 - tail], axis=0)
    return np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
