"""Training algorithms: Double DQN with the paper's schedules, and the replay buffers it picks."""

from reqiba_sb3.algorithms.buffers import (
    FrozenFeatureReplayBuffer,
    TrimmedReplayBuffer,
    replay_bytes_per_transition,
)
from reqiba_sb3.algorithms.double_dqn import DoubleDQN
from reqiba_sb3.algorithms.exploration import ExponentialEpsilon

__all__ = [
    "DoubleDQN",
    "ExponentialEpsilon",
    "FrozenFeatureReplayBuffer",
    "TrimmedReplayBuffer",
    "replay_bytes_per_transition",
]
