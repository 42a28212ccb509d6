"""Genie greedy: a reference the paper lacks. At every step it picks the candidate with the highest
*true* directional SINR (which no causal scheme observes), ignoring handovers (myopic)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from reqiba_sb3.baselines.base import Episode, IntArray, SlotScheme


class GenieGreedy(SlotScheme):
    """Candidate with the highest true directional SINR at every step (first slot on ties)."""

    name: ClassVar[str] = "genie_greedy"

    def select_slots(self, episode: Episode) -> IntArray:
        return np.argmax(episode.scenario.candidate_sinr, axis=1)
