"""The prior static solution (Galkin et al. 2020) as an association scheme: at every step, the
slot the supervised classifier rates most likely to have the best directional SINR. It treats the
flight as a series of independent static decisions, so it ignores handovers."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from reqiba_sb3.baselines.base import Episode, IntArray, SlotScheme
from reqiba_sb3.common.errors import ReqibaValueError

if TYPE_CHECKING:
    # Imported where used: it imports torch, which importing this module must not (the torch-free import).
    from reqiba_sb3.baselines.prior.model import PriorClassifier


class PriorSupervised(SlotScheme):
    """Galkin-2020 classifier over the candidate slots (torch; weights loaded on first use).

    :param weights: a safetensors file written by ``reqiba prior-train``; None: the shipped weights.
    :param classifier: an already loaded :class:`~reqiba_sb3.baselines.prior.model.PriorClassifier`
        (instead of ``weights``).
    """

    name: ClassVar[str] = "prior_supervised"
    uses_torch: ClassVar[bool] = True

    def __init__(
        self, weights: str | os.PathLike[str] | None = None, classifier: PriorClassifier | None = None
    ) -> None:
        if weights is not None and classifier is not None:
            raise ReqibaValueError("pass weights or classifier, not both")
        self.weights = weights
        self._classifier = classifier

    @property
    def classifier(self) -> PriorClassifier:
        """The classifier (loaded from :attr:`weights` on first access)."""
        if self._classifier is None:
            # Imported where used: it imports torch, which importing this module must not (the torch-free import).
            from reqiba_sb3.baselines.prior.model import PriorClassifier

            self._classifier = PriorClassifier.load(self.weights)
        return self._classifier

    def slots_from_observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Chosen slot from (batched) observation arrays, shape L (leading shape of the arrays)."""
        clf = self.classifier
        xi = np.shape(observation["interferer_distance_m"])[-1]
        zeta = np.shape(observation["signal_power_dbm"])[-1]
        if zeta != clf.n_candidates or xi < clf.n_nearest:
            raise ReqibaValueError(
                f"the prior classifier needs n_candidates={clf.n_candidates} and n_interferers >= "
                f"{clf.n_nearest}, the scenario has n_candidates={zeta}, n_interferers={xi}: retrain it with "
                "`reqiba prior-train` for this configuration"
            )
        return clf.predict_slots(observation)

    def select_slots(self, episode: Episode) -> IntArray:
        return self.slots_from_observation(episode.observations).astype(np.intp)
