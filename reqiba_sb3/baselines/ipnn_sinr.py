"""IPNN SINR (ours; docs/model.md §11): at every step, the BS of the whole map with the highest directional
SINR *predicted* from what the UAV knows: the omni received power of every BS, and the IPNN's
estimate of the interference each BS's illuminated sector would bring (the extractor's i_zeta
computed for every BS). Myopic (it ignores handovers), no learning, no candidate set; NumPy only."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from reqiba_sb3.baselines.base import AssociationScheme, Episode, IntArray


class IpnnSinr(AssociationScheme):
    """Argmax over every BS of :attr:`reqiba_sb3.envs.Scenario.predicted_sinr` at each step (lowest id
    on ties). The IPNN is the scenario config's ``ipnn_weights`` (the shipped one by default)."""

    name: ClassVar[str] = "ipnn_sinr"

    def associate(self, episode: Episode) -> IntArray:
        return np.argmax(episode.scenario.predicted_sinr, axis=1).astype(np.intp)
