"""The scenario's settings: :class:`ReqibaConfig` (the validated scenario, paper Tables I/II), its memory
bounds (:mod:`~reqiba_sb3.config.bounds`) and the learned variants' names (:mod:`~reqiba_sb3.config.variants`).
Imports nothing of the package but :mod:`reqiba_sb3.common`.
"""

from reqiba_sb3.config.reqiba_config import (
    CANDIDATE_RULES,
    FADING_MODELS,
    FIELD_CHOICES,
    INITIAL_ASSOCIATIONS,
    ReqibaConfig,
    field_defaults,
)

__all__ = [
    "CANDIDATE_RULES",
    "FADING_MODELS",
    "FIELD_CHOICES",
    "INITIAL_ASSOCIATIONS",
    "ReqibaConfig",
    "field_defaults",
]
