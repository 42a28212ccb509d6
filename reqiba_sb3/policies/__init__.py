"""Torch parts of REQIBA: the interference prediction network, the features extractor, the dueling
Q-network and the SB3 DQN policy."""

from reqiba_sb3.policies.dqn_policy import ReqibaPolicy
from reqiba_sb3.policies.extractors import FROZEN_KEYS, INTERFERENCE_FLOOR_DBM, PRECOMPUTED_KEY, ReqibaExtractor
from reqiba_sb3.policies.ipnn import IPNN, IPNNWeightsError, default_weights_path
from reqiba_sb3.policies.q_networks import DuelingQNetwork

__all__ = [
    "FROZEN_KEYS",
    "INTERFERENCE_FLOOR_DBM",
    "IPNN",
    "PRECOMPUTED_KEY",
    "DuelingQNetwork",
    "IPNNWeightsError",
    "ReqibaExtractor",
    "ReqibaPolicy",
    "default_weights_path",
]
