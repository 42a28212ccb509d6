"""The paper's heuristic association schemes (Section VII) and a seeded random scheme.

- :class:`Closest`: the closest BS at every step (candidate slot 0 under the paper's candidate rule).
- :class:`OmniSinr`: the BS with the highest omni-directional SINR at every step (the ground-user
  rule). The omni SINR ``p_i / (sum_j p_j - p_i + sigma^2)`` increases with ``p_i``, so this is
  always the strongest BS (candidate slot zeta/2 under the paper's rule).
- :class:`MeanDistance`: one BS for the whole episode, the one with the shortest mean horizontal
  distance to the (known) trajectory, among all BSs.
- :class:`AngleAlignment`: one BS for the whole episode, the one best aligned with the flight
  direction: smallest mean over the (known) trajectory of ``|wrap(bearing to BS - heading)|``.
  The paper does not say which BSs qualify; by default the candidates of the first step (the
  BSs the UAV senses or is closest to when it sets off), ``pool="all"`` for every BS of the map.
- :class:`RandomAssociation`: a uniformly random candidate slot at every step (seeded).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from reqiba_sb3.baselines.base import AssociationScheme, Episode, IntArray, SlotScheme
from reqiba_sb3.common.checks import check_seed
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.envs import channel

ANGLE_POOLS = ("initial_candidates", "all")


class Closest(AssociationScheme):
    """Closest BS (by horizontal distance) at every step, whatever the current association
    (whatever the candidate rule: it is the reference of the normalised throughput)."""

    name: ClassVar[str] = "closest"

    def associate(self, episode: Episode) -> IntArray:
        return np.array(episode.scenario.closest_ids, dtype=np.intp)


class OmniSinr(AssociationScheme):
    """BS with the highest omni-directional SINR (the strongest BS) at every step (lowest id on ties)."""

    name: ClassVar[str] = "omni_sinr"

    def associate(self, episode: Episode) -> IntArray:
        return np.argmax(episode.scenario.omni_sinr, axis=1).astype(np.intp)


class MeanDistance(AssociationScheme):
    """The BS with the shortest mean horizontal distance over the whole trajectory, kept all episode
    (lowest id on ties)."""

    name: ClassVar[str] = "mean_distance"

    def associate(self, episode: Episode) -> IntArray:
        best = int(np.argmin(episode.scenario.horizontal_m.mean(axis=0)))
        return np.full(episode.n_steps, best, dtype=np.intp)


class AngleAlignment(AssociationScheme):
    """The BS best aligned with the flight direction over the whole trajectory, kept all episode.

    :param pool: which BSs qualify: ``"initial_candidates"`` (the candidate BSs of the first
        step, default) or ``"all"`` (every BS of the map).
    """

    name: ClassVar[str] = "angle"

    def __init__(self, pool: str = "initial_candidates") -> None:
        if pool not in ANGLE_POOLS:
            raise ReqibaValueError(f"pool={pool!r} is invalid: allowed {list(ANGLE_POOLS)}")
        self.pool = pool

    def misalignment_rad(self, episode: Episode) -> np.ndarray:
        """Mean absolute angle between the bearing to each BS and the heading, shape (N,) (rad), over the
        steps whose heading is known (a hand-built world may leave the initial heading unknown: NaN); 0 for
        every BS if none is."""
        sc = episode.scenario
        known = np.isfinite(sc.headings)
        if not known.any():
            return np.zeros(sc.n_bs)
        return np.abs(channel.wrap_angle(sc.bearing_rad[known] - sc.headings[known, None])).mean(axis=0)

    def associate(self, episode: Episode) -> IntArray:
        score = self.misalignment_rad(episode)
        if self.pool == "initial_candidates":
            ids = np.unique(episode.scenario.candidate_ids[0])  # sorted: lowest id wins ties
            best = int(ids[np.argmin(score[ids])])
        else:
            best = int(np.argmin(score))
        return np.full(episode.n_steps, best, dtype=np.intp)


class RandomAssociation(SlotScheme):
    """A uniformly random candidate slot at every step.

    The draws of an episode depend only on ``seed`` and the episode's seed, so the scheme gives the
    same choices for the same episode whatever else is evaluated.

    :param seed: the scheme's seed (an int >= 0).
    """

    name: ClassVar[str] = "random"

    def __init__(self, seed: int = 0) -> None:
        self.seed = check_seed("seed", seed)

    def select_slots(self, episode: Episode) -> IntArray:
        rng = np.random.default_rng([self.seed, episode.seed])
        return rng.integers(episode.config.n_candidates, size=episode.n_steps).astype(np.intp)
