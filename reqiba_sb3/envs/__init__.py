"""The Gymnasium environment and the channel/geometry model it is built on (no torch here)."""

from reqiba_sb3.envs.buildings import BuildingGrid, los_reference
from reqiba_sb3.envs.observations import POWER_FLOOR_DBM, EpisodeObservations
from reqiba_sb3.envs.reqiba_env import EPISODE_INFO_KEY, ReqibaEnv
from reqiba_sb3.envs.scenario import Scenario

__all__ = [
    "EPISODE_INFO_KEY",
    "POWER_FLOOR_DBM",
    "BuildingGrid",
    "EpisodeObservations",
    "ReqibaEnv",
    "Scenario",
    "los_reference",
]
