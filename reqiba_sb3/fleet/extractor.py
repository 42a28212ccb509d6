"""The REQIBA features extractor plus the fleet's loads (ours): what the shared and centralised policies see.

:class:`FleetExtractor` is :class:`~reqiba_sb3.policies.ReqibaExtractor` (the paper's features, the frozen IPNN
stage included) with, appended, ``1 / (1 + fleet_load)`` per candidate (the share of the BS's time the UAV would
get if the others kept their BSs) and, for the centralised controller's observations, ``1 / (1 + fleet_chosen)``
(the same with the UAVs already decided in this step). Both are element by element, so the stored features of
the replay buffer stay the extractor's output bit for bit (``feature_cacheable``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from reqiba_sb3.fleet.parallel import LOAD_KEY
from reqiba_sb3.fleet.sequential import CHOSEN_KEY
from reqiba_sb3.policies import ReqibaExtractor
from reqiba_sb3.policies.frozen_stage import FEATURES_KEY


class FleetExtractor(ReqibaExtractor):
    """``ReqibaExtractor`` with the fleet's share features appended (module docstring).

    :param observation_space: the fleet env's Dict space (``Reqiba-v0``'s plus ``fleet_load``, and
        ``fleet_chosen`` for the centralised controller).
    :param kwargs: :class:`~reqiba_sb3.policies.ReqibaExtractor`'s keyword arguments.
    """

    def __init__(self, observation_space: spaces.Dict, **kwargs: Any) -> None:
        super().__init__(observation_space, **kwargs)
        self.fleet_keys: tuple[str, ...] = tuple(k for k in (LOAD_KEY, CHOSEN_KEY) if k in observation_space.spaces)
        self._features_dim += self.n_candidates * len(self.fleet_keys)
        self.used_keys = (*self.used_keys, *self.fleet_keys)

    @property
    def reduced_keys(self) -> tuple[str, ...]:
        return (*super().reduced_keys, *self.fleet_keys)

    def forward(self, observations: Mapping[str, torch.Tensor]) -> torch.Tensor:
        given = observations.get(FEATURES_KEY)
        if given is not None:  # a stored transition's features: this extractor's output already
            return given
        base = super().forward(observations)
        return torch.cat([base, *(1.0 / (1.0 + observations[k]) for k in self.fleet_keys)], dim=1)

    def features_numpy(self, observations: Mapping[str, np.ndarray]) -> np.ndarray | None:
        base = super().features_numpy(observations)
        if base is None:
            return None
        one = np.float32(1.0)
        extra = [one / (one + np.asarray(observations[k], dtype=np.float32)) for k in self.fleet_keys]
        return np.concatenate([base, *extra], axis=1)
