"""The fleet as a PettingZoo ``ParallelEnv``: N UAVs of one world pick their BSs simultaneously every step.

Paper Section VIII names "a fleet of UAVs on a joint mission"; the formation, the sharing rule and the
observation's fleet part are ours (:mod:`reqiba_sb3.fleet.config`, :mod:`reqiba_sb3.fleet.sharing`).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import EPISODE_INFO_KEY, EpisodeObservations, ReqibaEnv
from reqiba_sb3.envs.metrics import episode_summary
from reqiba_sb3.envs.observations import StepCandidates
from reqiba_sb3.envs.reqiba_env import checked_slot
from reqiba_sb3.fleet.config import FleetConfig, split_fields
from reqiba_sb3.fleet.metrics import fleet_metrics
from reqiba_sb3.fleet.sharing import other_loads
from reqiba_sb3.fleet.world import FleetWorld

#: Observation key added to ``Reqiba-v0``'s: per candidate, the other fleet UAVs that BS served at t-1.
LOAD_KEY = "fleet_load"
#: ``info`` key of every UAV on the last step: the fleet's totals (:class:`~reqiba_sb3.fleet.metrics.FleetMetrics`).
FLEET_EPISODE_KEY = "fleet_episode"


def agent_names(n_uavs: int) -> list[str]:
    """The agents ``uav_0 .. uav_{N-1}`` (``uav_0`` is the leader)."""
    return [f"uav_{i}" for i in range(n_uavs)]


class FleetParallelEnv(ParallelEnv):
    """N UAVs over one city (``Reqiba-v0``'s world), each choosing its BS among its own candidates every step.

    **World** (:class:`~reqiba_sb3.fleet.world.FleetWorld`): one ``Reqiba-v0`` world per episode; the leader
    ``uav_0`` starts and heads as in ``Reqiba-v0``, the followers uniformly in a disc of ``formation_spread_m``
    around its start with its heading; turns per UAV or for the formation (``turns``).

    **Actions**: ``Discrete(zeta)`` per agent, the slot of its own candidates (as ``Reqiba-v0``); every live agent
    acts every step.

    **Observation** of each agent: ``Reqiba-v0``'s for its own flight (any ``candidate_rule``, look-ahead
    included) plus ``fleet_load`` (zeta,) float32: per candidate, how many *other* fleet UAVs that BS served at
    the previous step (at the first decision: their initial associations), what the network knows (ours).

    **Reward** of each agent: its own shared, penalised throughput ``rho_i(t)``
    (:mod:`reqiba_sb3.fleet.sharing`). **Infos**: ``Reqiba-v0``'s step info for the agent's own link (``rate`` is
    unshared), plus ``share`` (how many fleet UAVs its BS serves this step) and ``fleet_sum`` (the fleet's
    reward this step); on the last step also ``Reqiba-v0``'s ``reqiba_episode`` (the agent's unshared summary)
    and ``fleet_episode`` (the fleet's totals, the same for every agent). After the last step ``agents`` is
    empty (every agent terminated together).

    ``reset(options={"world": world})`` plays a given :class:`FleetWorld` (its config and fleet fields must be
    this env's); other option keys are ignored with a warning (PettingZoo's API test passes one).

    :param config: the scenario; alternatively its fields as keyword arguments.
    :param fleet: the fleet fields; alternatively ``n_uavs``, ``formation_spread_m``, ``turns``, ``sharing`` as
        keyword arguments.
    :param render_mode: only None (no rendering).
    """

    metadata = {"render_modes": [], "name": "reqiba_fleet_v0", "is_parallelizable": True}  # noqa: RUF012

    def __init__(
        self,
        config: ReqibaConfig | None = None,
        fleet: FleetConfig | None = None,
        render_mode: str | None = None,
        **fields: Any,
    ) -> None:
        if (config is not None or fleet is not None) and fields:
            raise ReqibaValueError(f"pass either config/fleet or their fields, not both (got fields {sorted(fields)})")
        if config is None and fleet is None:
            fleet, config = split_fields(fields)
        else:
            config = config if config is not None else ReqibaConfig()
            fleet = fleet if fleet is not None else FleetConfig()
            if not isinstance(config, ReqibaConfig) or not isinstance(fleet, FleetConfig):
                raise ReqibaValueError("config must be a ReqibaConfig and fleet a FleetConfig")
            fleet.check_fits(config)
        if render_mode is not None:
            raise ReqibaValueError(f"render_mode={render_mode!r} is not supported: allowed None")
        single = ReqibaEnv(config)  # the single-UAV env's checks (channel limits, IPNN weights) and spaces
        self.config = config
        self.fleet = fleet
        self.render_mode = None
        self.possible_agents = agent_names(fleet.n_uavs)
        self.agents: list[str] = []
        self._action_space = single.action_space
        self._observation_space = spaces.Dict(
            {
                **single.observation_space.spaces,
                LOAD_KEY: spaces.Box(0.0, float(fleet.n_uavs - 1), (config.n_candidates,), np.float32),
            }
        )
        self.np_random, _ = seeding.np_random(None)
        self._seeded = False
        self.world: FleetWorld | None = None
        self._episodes: list[EpisodeObservations] = []
        self._current: list[StepCandidates] = []
        self._serving = np.zeros(fleet.n_uavs, dtype=np.intp)
        self._t = 0
        self._rewards = np.zeros((fleet.n_uavs, 0))
        self._sinr = np.zeros((fleet.n_uavs, 0))
        self._handover = np.zeros((fleet.n_uavs, 0), dtype=bool)

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Dict:
        """The observation space of ``agent`` (the same object for every agent and call)."""
        self._agent_index(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Discrete:
        """The action space of ``agent``, ``Discrete(zeta)`` (the same object for every agent and call)."""
        self._agent_index(agent)
        return self._action_space

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, dict[str, Any]]]:
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        options = dict(options or {})
        world = options.pop("world", None)
        if options:
            gym.logger.warn(f"reset options {sorted(options)} are ignored: the fleet env knows only 'world'")
        if world is None:
            world = FleetWorld.generate(self.config, self.fleet, self.np_random)
        elif not isinstance(world, FleetWorld) or world.config != self.config or world.fleet != self.fleet:
            raise ReqibaValueError("options['world'] must be a FleetWorld built with this env's config and fleet")
        self.world = world
        self._episodes = [EpisodeObservations.build(sc) for sc in world.scenarios]
        self._serving = np.array(world.initial_bs, dtype=np.intp)
        self._t = 0
        n, steps = self.fleet.n_uavs, self.config.episode_steps
        self._rewards = np.zeros((n, steps))
        self._sinr = np.zeros((n, steps))
        self._handover = np.zeros((n, steps), dtype=bool)
        self._current = [ep.step(0, int(b)) for ep, b in zip(self._episodes, self._serving, strict=True)]
        self.agents = list(self.possible_agents)
        observations = self._observations()
        infos = {a: dict(c.info) for a, c in zip(self.agents, self._current, strict=True)}
        return observations, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("step() called on a finished episode (or before reset()): call reset() first")
        missing = [a for a in self.agents if a not in actions]
        unknown = sorted(set(actions) - set(self.agents))
        if missing or unknown:
            raise ReqibaValueError(
                f"actions must hold one slot for every live agent: missing {missing}, unknown {unknown}"
            )
        cfg = self.config
        t = self._t
        tau = cfg.handover_penalty
        equal = self.fleet.sharing == "equal"
        bs, sinr = [], []
        for agent, current in zip(self.agents, self._current, strict=True):
            slot = self._slot(agent, actions[agent])
            bs.append(int(current.ids[slot]))
            sinr.append(float(current.info["candidate_sinr"][slot]))
        previous = self._serving.tolist()
        share = [bs.count(b) for b in bs]
        rewards = {}
        step_info = []
        for i, agent in enumerate(self.agents):
            rate = math.log2(1.0 + sinr[i])  # channel.rate on a Python float, as Reqiba-v0
            handover = bs[i] != previous[i]
            shared = rate / share[i] if equal else rate
            reward = shared * (tau if handover else 1.0)
            rewards[agent] = reward
            self._rewards[i, t], self._sinr[i, t], self._handover[i, t] = reward, sinr[i], handover
            sinr_db = 10.0 * math.log10(sinr[i]) if sinr[i] > 0 else -math.inf
            step_info.append({"bs_id": bs[i], "handover": handover, "sinr_db": sinr_db, "rate": rate, "step": t + 1})
        self._serving = np.array(bs, dtype=np.intp)
        self._t = t + 1
        terminated = self._t >= cfg.episode_steps
        nxt = t if terminated else self._t
        self._current = [ep.step(nxt, b) for ep, b in zip(self._episodes, bs, strict=True)]
        fleet_sum = sum(rewards.values())
        infos = {}
        for i, agent in enumerate(self.agents):
            info = self._current[i].info  # a fresh dict of this step (EpisodeObservations.step)
            info.update(step_info[i], share=share[i], fleet_sum=fleet_sum)
            infos[agent] = info
        if terminated:
            totals = fleet_metrics(self._rewards, self._handover, cfg.step_s).to_dict()
            for i, agent in enumerate(self.agents):
                sc = self._world.scenarios[i]
                infos[agent][EPISODE_INFO_KEY] = episode_summary(
                    sc, self._sinr[i], self._handover[i], int(self._world.initial_bs[i])
                )
                infos[agent][FLEET_EPISODE_KEY] = totals
        observations = self._observations()
        terminations = dict.fromkeys(self.agents, bool(terminated))
        truncations = dict.fromkeys(self.agents, False)
        if terminated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self) -> None:
        gym.logger.warn("the fleet env does not render (render_mode=None)")

    def close(self) -> None:
        pass

    # ------------------------------------------------------------------ properties
    @property
    def t(self) -> int:
        """Index of the next decision (0..T)."""
        return self._t

    @property
    def serving_bs(self) -> np.ndarray:
        """Each UAV's current association, shape (N,) (a copy)."""
        return self._serving.copy()

    def candidates(self) -> list[StepCandidates]:
        """Each UAV's candidates of the next decision (the observation's slots, their BS ids and info)."""
        return list(self._current)

    # ------------------------------------------------------------------ internals
    @property
    def _world(self) -> FleetWorld:
        """The world of the episode being played (set by ``reset``)."""
        if self.world is None:
            raise RuntimeError("no episode is being played: call reset() first")
        return self.world

    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        if len(self._current) == 1:
            loads: list[np.ndarray] | np.ndarray = [np.zeros(self.config.n_candidates, dtype=np.float32)]
        else:
            loads = other_loads(np.stack([c.ids for c in self._current]), self._serving)
        out = {}
        for i, agent in enumerate(self.possible_agents):
            obs = self._current[i].observation  # a fresh dict of this step (EpisodeObservations.step)
            obs[LOAD_KEY] = loads[i]
            out[agent] = obs
        return out

    def _agent_index(self, agent: str) -> int:
        try:
            return self.possible_agents.index(agent)
        except ValueError:
            raise ReqibaValueError(f"agent={agent!r} is unknown: allowed {self.possible_agents}") from None

    def _slot(self, agent: str, action: Any) -> int:
        return checked_slot(action, self.config.n_candidates, f"action of {agent}")


def parallel_env(n_uavs: int = 3, **fields: Any) -> FleetParallelEnv:
    """The fleet as a PettingZoo ``ParallelEnv``.

    :param n_uavs: number of UAVs N.
    :param fields: ``formation_spread_m`` (m), ``turns``, ``sharing`` and any ``ReqibaConfig`` field.
    """
    return FleetParallelEnv(n_uavs=n_uavs, **fields)


def env(n_uavs: int = 3, **fields: Any) -> Any:
    """The fleet as a PettingZoo AEC env (the agents act in turn), through PettingZoo's ``parallel_to_aec``.

    :param n_uavs: number of UAVs N.
    :param fields: as :func:`parallel_env`.
    """
    return parallel_to_aec(parallel_env(n_uavs=n_uavs, **fields))
