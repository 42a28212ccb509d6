"""Fleet schemes scored on the same episodes: per-episode totals and the one metric rule of every table.

Per training seed the fraction of a reference is the ratio of means over the episodes (the sum of the scheme's
fleet throughput over the sum of the reference's, same episodes); across training seeds their mean, with a 95%
percentile CI from the two-level bootstrap (:func:`reqiba_sb3.evaluation.bootstrap.bootstrap_ci`: seeds, then
episodes within each seed, the same episodes for every seed).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from reqiba_sb3.evaluation.bootstrap import bootstrap_ci
from reqiba_sb3.fleet.metrics import FleetMetrics
from reqiba_sb3.fleet.schemes import FleetOptimum, FleetScheme, score
from reqiba_sb3.fleet.world import FleetWorld


@dataclass(frozen=True)
class EpisodeRow:
    """One scheme on one episode.

    :param scheme: the scheme's label.
    :param seed: the episode's reset seed.
    :param metrics: the episode's fleet totals.
    :param optimum: ``fleet_optimum``'s value on the episode (or the named bound's).
    :param exact: whether ``optimum`` is the exact optimum (False: ``fleet_group_bound``).
    """

    scheme: str
    seed: int
    metrics: FleetMetrics
    optimum: float
    exact: bool


def evaluate(
    schemes: Mapping[str, FleetScheme], worlds: Sequence[FleetWorld], seeds: Sequence[int]
) -> list[EpisodeRow]:
    """Every scheme on every world, with the optimum of each world.

    :param schemes: label -> scheme.
    :param worlds: the episodes.
    :param seeds: each world's reset seed (for the rows).
    """
    rows = []
    bound = FleetOptimum()
    for world, seed in zip(worlds, seeds, strict=True):
        optimum, exact = bound.value(world)
        for label, scheme in schemes.items():
            rows.append(EpisodeRow(label, int(seed), score(world, scheme.associate(world)), optimum, exact))
    return rows


def fraction_summary(per_seed: Sequence[Sequence[tuple[float, float]]]) -> dict[str, float | list[float]]:
    """The metric rule: per training seed the ratio of means, across seeds their mean and its 95% CI.

    :param per_seed: for each training seed, the (scheme, reference) totals of each episode (same episodes
        for every seed).
    """
    x = np.asarray(per_seed, dtype=np.float64)  # (G, N, 2)
    ratios = x[:, :, 0].sum(axis=1) / x[:, :, 1].sum(axis=1)
    low, high = bootstrap_ci(x, lambda m: m[:, 0:1] / m[:, 1:2], shared_episodes=True)
    return {
        "mean": float(ratios.mean()),
        "ci95": [float(low[0]), float(high[0])],
        "per_seed": [float(r) for r in ratios],
    }
