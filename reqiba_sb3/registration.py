"""Registers ``Reqiba-v0`` with Gymnasium. Imports neither torch nor the environment module."""

from __future__ import annotations

import gymnasium as gym

ENV_ID = "Reqiba-v0"
ENTRY_POINT = "reqiba_sb3.envs:ReqibaEnv"


def register_envs() -> None:
    """Register ``Reqiba-v0`` (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point=ENTRY_POINT, disable_env_checker=False)
