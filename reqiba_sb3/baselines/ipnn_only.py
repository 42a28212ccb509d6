"""IPNN only (paper Section VI): at every step, the candidate whose interference, as estimated by
the pretrained IPNN from the interferers' distances and LoS flags, is lowest. It ignores the
candidates' own signal power and the handovers."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from reqiba_sb3.baselines.base import Episode, IntArray, SlotScheme
from reqiba_sb3.config import ReqibaConfig


class IpnnOnly(SlotScheme):
    """Lowest IPNN-estimated interference among the candidates (first slot on ties).

    :param ipnn: a ``reqiba_sb3.policies.IPNN``; None: ``IPNN.pretrained()`` on first use (checked
        against the first episode's channel parameters, so a scenario whose path loss differs from the
        IPNN's training data raises a clear error instead of being scored with the wrong network).
    """

    name: ClassVar[str] = "ipnn_only"
    uses_torch: ClassVar[bool] = True

    def __init__(self, ipnn: Any | None = None) -> None:
        self._ipnn = ipnn

    @property
    def ipnn(self) -> Any:
        """The interference prediction network (the shipped one unless given)."""
        return self._load(None)

    def _load(self, config: ReqibaConfig | None) -> Any:
        if self._ipnn is None:
            try:
                # Imported where used: it imports torch, which importing this module must not (the torch-free import).
                from reqiba_sb3.policies import IPNN
            except ImportError as err:
                raise ImportError(
                    f"the ipnn_only baseline needs reqiba_sb3.policies.IPNN, which could not be imported: {err}"
                ) from err
            self._ipnn = IPNN.pretrained(config=config)
        return self._ipnn

    def interference_w(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """IPNN-estimated interference of each slot, shape L+(zeta,) (W, without the UAV gain)."""
        import torch

        def tensor(key: str) -> torch.Tensor:
            return torch.as_tensor(np.asarray(observation[key], dtype=np.float32))

        with torch.no_grad():
            out = self.ipnn.interference_w(
                tensor("interferer_distance_m"),
                tensor("interferer_los"),
                tensor("interferer_mask"),
                tensor("height_m")[..., None],  # L+(1,) -> L+(1, 1): one height for every (slot, interferer)
            )
        return np.asarray(out.detach().cpu().numpy() if isinstance(out, torch.Tensor) else out, dtype=np.float64)

    def slots_from_observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Chosen slot from (batched) observation arrays, shape L."""
        return np.argmin(self.interference_w(observation), axis=-1)

    def select_slots(self, episode: Episode) -> IntArray:
        self._load(episode.config)
        return self.slots_from_observation(episode.observations).astype(np.intp)
