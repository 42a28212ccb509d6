"""Training algorithms: Double DQN with the paper's schedules, the replay buffers it picks, its per-episode
frozen-stage cache, and the VecEnv ``make_model`` trains on."""

from reqiba_sb3.algorithms.buffers import (
    FrozenFeatureReplayBuffer,
    TrimmedReplayBuffer,
    replay_bytes_per_transition,
)
from reqiba_sb3.algorithms.double_dqn import DoubleDQN
from reqiba_sb3.algorithms.episode_stage import EpisodeStageCache
from reqiba_sb3.algorithms.exploration import ExponentialEpsilon
from reqiba_sb3.algorithms.vec_env import ReqibaVecEnv

__all__ = [
    "DoubleDQN",
    "EpisodeStageCache",
    "ExponentialEpsilon",
    "FrozenFeatureReplayBuffer",
    "ReqibaVecEnv",
    "TrimmedReplayBuffer",
    "replay_bytes_per_transition",
]
