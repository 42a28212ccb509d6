"""Centralised fleet REQIBA (paper Section VIII's centralised algorithm, with its latency): one DoubleDQN as the
controller of :class:`~reqiba_sb3.fleet.sequential.CentralisedFleetEnv`, deciding the UAVs one after another.

The env is a plain single-agent Gymnasium env, so SB3 takes it through its own ``DummyVecEnv`` (no PettingZoo
wrapper is involved); the policy is :class:`~reqiba_sb3.policies.ReqibaPolicy` with
:class:`~reqiba_sb3.fleet.extractor.FleetExtractor` (loads and choices already made as share features).
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.vec_env import DummyVecEnv

from reqiba_sb3.algorithms import DoubleDQN
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.fleet.config import FleetConfig
from reqiba_sb3.fleet.sequential import CentralisedFleetEnv
from reqiba_sb3.fleet.shared_policy import policy_kwargs
from reqiba_sb3.training.presets import preset


def make_centralised_model(
    config: ReqibaConfig,
    fleet: FleetConfig,
    *,
    decision_delay_steps: int = 0,
    preset_name: str = "fast",
    seed: int = 0,
    overrides: dict[str, Any] | None = None,
    tensorboard_log: str | None = None,
) -> DoubleDQN:
    """A DoubleDQN controlling the whole fleet (its env seeded with ``seed``).

    :param config: the scenario.
    :param fleet: the fleet fields.
    :param decision_delay_steps: the age of the controller's channel observations (steps).
    :param preset_name: the hyperparameter preset (:mod:`reqiba_sb3.training.presets`); its episode-based
        settings count controller episodes (one per fleet episode).
    :param seed: the model's and the env's seed.
    :param overrides: DoubleDQN keyword arguments over the preset's.
    :param tensorboard_log: TensorBoard directory, or None.
    """
    _, kwargs = preset(preset_name)
    env = DummyVecEnv([lambda: CentralisedFleetEnv(config, fleet, decision_delay_steps)])
    return DoubleDQN(
        "ReqibaPolicy",
        env,
        policy_kwargs=policy_kwargs(config),
        seed=seed,
        tensorboard_log=tensorboard_log,
        **{**kwargs, **(overrides or {})},
    )
