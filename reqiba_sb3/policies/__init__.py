"""Torch parts of REQIBA: the interference prediction network and the features extractor."""

from reqiba_sb3.policies.extractors import INTERFERENCE_FLOOR_DBM, PRECOMPUTED_KEY, ReqibaExtractor
from reqiba_sb3.policies.ipnn import IPNN, IPNNWeightsError, default_weights_path

__all__ = [
    "INTERFERENCE_FLOOR_DBM",
    "IPNN",
    "PRECOMPUTED_KEY",
    "IPNNWeightsError",
    "ReqibaExtractor",
    "default_weights_path",
]
