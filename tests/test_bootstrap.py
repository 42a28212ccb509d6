"""The two-level (seeds, then episodes) percentile bootstrap of ``reqiba_sb3.evaluation.bootstrap``:
hand-checkable cases, the episode-level fallback, the crossed design, determinism, the counting
shortcut against a direct gather of the same draws, and the statistic per seed then averaged."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reqiba_sb3.evaluation.bootstrap import bootstrap_ci, group_estimate


def mean_of_column0(means: np.ndarray) -> np.ndarray:
    return means[:, :1]


def ratio_of_means(means: np.ndarray) -> np.ndarray:
    return (means[:, 0] / means[:, 1])[:, None]


def ci(values, statistic=mean_of_column0, **kwargs) -> tuple[float, float]:
    low, high = bootstrap_ci(np.asarray(values, dtype=float), statistic, **kwargs)
    return float(low[0]), float(high[0])


def test_two_seeds_of_one_episode_give_the_range_of_the_seeds() -> None:
    # Drawing 2 of {1, 3} with replacement gives means 1, 2, 2, 3 (1/4, 1/2, 1/4): the 2.5 and 97.5
    # percentiles are the two seeds; with the seeds fixed (episode level) there is nothing to draw.
    assert ci([[[1.0]], [[3.0]]]) == (1.0, 3.0)
    assert ci([[[1.0]], [[3.0]]], resample_groups=False) == (2.0, 2.0)


def test_one_seed_is_exactly_the_episode_level_ci() -> None:
    x = np.random.default_rng(3).normal(5.0, 2.0, size=(1, 40, 1))
    assert ci(x, resample_groups=True) == ci(x, resample_groups=False)
    assert ci(x, shared_episodes=True) == ci(x, resample_groups=False)


def test_identical_seeds_give_the_episode_ci() -> None:
    episodes = np.random.default_rng(4).normal(10.0, 3.0, size=(200, 1))
    same = np.stack([episodes] * 4)
    # nested: the pooled 4 x 200 draws; drawing among identical seeds changes nothing in distribution
    two_level = ci(same, n_resamples=8000)
    episode_level = ci(same, resample_groups=False, n_resamples=8000)
    half = 1.96 * episodes.std() / math.sqrt(4 * 200)  # normal theory, plug-in sd (hand check)
    for a, b in zip(two_level, episode_level, strict=True):
        assert a == pytest.approx(b, abs=0.1 * half)
    assert two_level[1] - two_level[0] == pytest.approx(2 * half, rel=0.1)
    # crossed (the same worlds for every seed): they count once, so the CI is that of one seed's 200
    shared = ci(same, shared_episodes=True, resample_groups=False)
    assert shared == pytest.approx(ci(same[:1], resample_groups=False), rel=1e-12)
    crossed = ci(same, shared_episodes=True, n_resamples=8000)
    one = 1.96 * episodes.std() / math.sqrt(200)
    assert crossed[1] - crossed[0] == pytest.approx(2 * one, rel=0.1)


def test_seeds_far_apart_widen_the_ci_and_it_covers_them() -> None:
    rng = np.random.default_rng(5)
    far = np.stack([rng.normal(0.0, 1.0, size=(150, 1)), rng.normal(10.0, 1.0, size=(150, 1))])
    low, high = ci(far)
    seed_means = far.mean(axis=(1, 2))
    assert low <= seed_means.min() and high >= seed_means.max()
    ep_low, ep_high = ci(far, resample_groups=False)
    assert ep_low < far.mean() < ep_high and (high - low) > 20 * (ep_high - ep_low)
    five = np.stack([rng.normal(mu, 1.0, size=(100, 1)) for mu in (0.0, 4.0, 8.0, 12.0, 16.0)])
    low5, high5 = ci(five)
    assert low5 < five.mean() < high5
    assert (high5 - low5) > 10 * np.subtract(*ci(five, resample_groups=False)[::-1])
    assert seed_means.min() < low5 and high5 < 16.0  # with 5 seeds the CI is inside their range


def test_deterministic_under_its_seed() -> None:
    x = np.random.default_rng(6).gamma(2.0, 3.0, size=(3, 30, 2))
    assert ci(x, ratio_of_means) == ci(x, ratio_of_means)
    assert ci(x, ratio_of_means, seed=1) != ci(x, ratio_of_means)


def test_counts_equal_a_direct_gather_of_the_same_draws() -> None:
    x = np.random.default_rng(7).gamma(2.0, 3.0, size=(3, 25, 2))
    x[1, 4, 1] = np.nan  # left out of its column's mean
    b = 300
    for shared in (False, True):
        rng = np.random.default_rng(11)
        g = rng.integers(0, 3, size=(b, 3, 1))
        e = rng.integers(0, 25, size=(b, 1 if shared else 3, 25))
        drawn = x[g, e]  # (b, 3, 25, 2)
        # per drawn seed its ratio of means, then the mean over the drawn seeds
        stats = (np.nanmean(drawn[..., 0], axis=2) / np.nanmean(drawn[..., 1], axis=2)).mean(axis=1)
        expected = np.percentile(stats, [2.5, 97.5])
        got = ci(x, ratio_of_means, shared_episodes=shared, n_resamples=b, seed=11)
        assert got == pytest.approx(tuple(expected), rel=1e-12)


def test_nan_entries_are_left_out_and_an_all_nan_column_gives_nan() -> None:
    x = np.array([[[1.0, np.nan], [3.0, np.nan], [np.nan, np.nan]]])
    low, high = bootstrap_ci(x, lambda m: m, resample_groups=False, n_resamples=500)
    assert (low[0], high[0]) == (1.0, 3.0)
    assert math.isnan(low[1]) and math.isnan(high[1])


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match=r"shape \(3,\): expected \(groups, episodes, columns\)"):
        bootstrap_ci(np.ones(3), mean_of_column0)
    with pytest.raises(ValueError, match="infinite"):
        bootstrap_ci(np.full((1, 2, 1), np.inf), mean_of_column0)
    with pytest.raises(ValueError, match="level"):
        bootstrap_ci(np.ones((1, 2, 1)), mean_of_column0, level=1.0)
    with pytest.raises(ValueError, match=r"statistic returned shape"):
        bootstrap_ci(np.ones((1, 2, 1)), lambda m: m[:, 0])


def test_a_ratio_is_taken_per_seed_then_averaged_not_pooled() -> None:
    # seed 0: throughputs 1, 3 over references 1, 1 -> 2; seed 1: 10 over 20 -> 0.5; mean of the two: 1.25
    # (pooling the episodes would give (1 + 3 + 10 + 10) / (1 + 1 + 20 + 20) = 0.571)
    x = np.array([[[1.0, 1.0], [3.0, 1.0]], [[10.0, 20.0], [10.0, 20.0]]])
    assert group_estimate(x, ratio_of_means)[0] == pytest.approx(1.25)
    low, high = ci(x, ratio_of_means, n_resamples=4000)
    # replicates: both draws of seed 1 -> 0.5; both of seed 0 -> its episode ratios 1..3; mixed ones between
    assert low == pytest.approx(0.5) and 2.0 < high <= 3.0
    # seed 0 kept alone: the ratio of means of its drawn episodes (1, 2 or 3), never a mean of ratios
    assert ci(x[:1], ratio_of_means, n_resamples=4000) == (1.0, 3.0)
