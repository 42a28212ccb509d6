"""A fleet of UAVs on a joint mission (paper Section VIII's future work; docs/fleet.md).

- :func:`parallel_env` / :func:`env`: the PettingZoo env (parallel / AEC), :class:`FleetParallelEnv`.
- :class:`FleetWorld`: one episode's world and flights; :class:`FleetConfig`: the fleet's fields.
- :mod:`reqiba_sb3.fleet.sharing`: the sharing rule; :mod:`reqiba_sb3.fleet.joint_dp`: the exact joint optimum.
- :mod:`reqiba_sb3.fleet.schemes`: independent schemes, ``fleet_greedy``, ``fleet_lookahead_planner``,
  ``fleet_optimum``; :mod:`reqiba_sb3.fleet.sequential`: the centralised controller's env;
  :mod:`reqiba_sb3.fleet.shared_policy`: one policy for every UAV (SB3 VecEnv adapter).

Needs the ``fleet`` extra (``pip install "reqiba-sb3[fleet]"``: PettingZoo, SuperSuit).
"""

from __future__ import annotations

from reqiba_sb3.fleet.config import FleetConfig
from reqiba_sb3.fleet.parallel import FLEET_EPISODE_KEY, LOAD_KEY, FleetParallelEnv, agent_names, env, parallel_env
from reqiba_sb3.fleet.world import FleetWorld

__all__ = [
    "FLEET_EPISODE_KEY",
    "LOAD_KEY",
    "FleetConfig",
    "FleetParallelEnv",
    "FleetWorld",
    "agent_names",
    "env",
    "parallel_env",
]
