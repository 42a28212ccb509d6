"""The scenario's settings: :class:`ReqibaConfig` (the validated scenario, paper Tables I/II; each field's rule
in :mod:`~reqiba_sb3.config.field_rules`), its memory bounds (:mod:`~reqiba_sb3.config.bounds`), the candidate
rule (:class:`CandidateRule`) and the learned variants' names (:mod:`~reqiba_sb3.config.variants`).
Imports nothing of the package but :mod:`reqiba_sb3.common`.
"""

from reqiba_sb3.config.candidate_rule import CANDIDATE_RULES, CandidateRule
from reqiba_sb3.config.reqiba_config import (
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
    "CandidateRule",
    "ReqibaConfig",
    "field_defaults",
]
