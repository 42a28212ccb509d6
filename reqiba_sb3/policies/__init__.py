"""Torch parts of REQIBA: the interference prediction network, the features extractor and its frozen
stage, the dueling Q-network and the SB3 DQN policy."""

from reqiba_sb3.ipnn.network import IPNN
from reqiba_sb3.ipnn.weights import IPNNWeightsError, default_weights_path
from reqiba_sb3.policies.dqn_policy import ReqibaPolicy, features_extractor_of
from reqiba_sb3.policies.extractors import INTERFERENCE_FLOOR_DBM, INTERFERENCE_MODES, ReqibaExtractor
from reqiba_sb3.policies.frozen_stage import FROZEN_KEYS, PRECOMPUTED_KEY, FrozenStage, reduce_observations
from reqiba_sb3.policies.q_networks import DuelingQNetwork

__all__ = [
    "FROZEN_KEYS",
    "INTERFERENCE_FLOOR_DBM",
    "INTERFERENCE_MODES",
    "IPNN",
    "PRECOMPUTED_KEY",
    "DuelingQNetwork",
    "FrozenStage",
    "IPNNWeightsError",
    "ReqibaExtractor",
    "ReqibaPolicy",
    "default_weights_path",
    "features_extractor_of",
    "reduce_observations",
]
