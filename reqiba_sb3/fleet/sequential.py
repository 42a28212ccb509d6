"""The centralised controller (paper Section VIII: "a centralised algorithm that offloads the connectivity
decisions from the individual UAVs", with its "latency challenges") as a single-agent Gymnasium env.

Within each step the controller decides the UAVs one after another (``uav_0`` first); each decision sees the
BSs the UAVs before it already got in this step (``fleet_chosen``). One env step is one UAV's decision, so an
episode has ``episode_steps * n_uavs`` decisions, and one policy (one DoubleDQN) makes all of them.

Latency (the paper names it; the model is ours): with ``decision_delay_steps`` d the UAVs' reports reach the
controller d steps late, so the decision for step t is taken on the channel observation of step
``max(0, t - d)``: its candidates, powers, distances, LoS, interferers and look-ahead rates. What the controller
decided itself is not delayed: the serving flags (the current association marked on those candidates), the
loads (``fleet_load``: the others' current associations) and ``fleet_chosen``; the final-step flag is the
controller's clock (step t). The chosen slot names a BS of the old candidates, which then serves at step t with
its true step-t rate.

Reward (ours): the marginal change of the fleet objective among the UAVs decided so far in the step,
``F(0..k) - F(0..k-1)`` with ``F`` the sum of the decided UAVs' shared, penalised rewards
(:mod:`reqiba_sb3.fleet.sharing`); so a decision that joins a busy BS pays for the others' lost share, and the
decisions of a step sum to the fleet's reward of the step.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from reqiba_sb3.common.checks import check_int
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import EpisodeObservations, channel
from reqiba_sb3.fleet.config import FleetConfig, split_fields
from reqiba_sb3.fleet.metrics import fleet_metrics
from reqiba_sb3.fleet.parallel import FLEET_EPISODE_KEY, LOAD_KEY, FleetParallelEnv
from reqiba_sb3.fleet.schemes import FleetScheme
from reqiba_sb3.fleet.sharing import shared_rewards
from reqiba_sb3.fleet.world import FleetWorld

#: Observation key: per candidate, how many UAVs decided before this one in the step got that BS.
CHOSEN_KEY = "fleet_chosen"


class CentralisedFleetEnv(gym.Env[dict[str, np.ndarray], np.int64]):
    """One controller deciding every UAV of the fleet in turn (module docstring).

    Observation: the fleet env's (``Reqiba-v0``'s plus ``fleet_load``) for the UAV being decided, plus
    ``fleet_chosen`` (zeta,) float32. Action: ``Discrete(zeta)``, a slot of that observation's candidates.
    ``info``: ``uav`` and ``step`` of the decision just taken, ``bs_id``; on the last decision ``fleet_episode``
    (:class:`~reqiba_sb3.fleet.metrics.FleetMetrics`). ``reset(options={"world": world})`` plays a given world.

    :param config: the scenario (or its fields as keyword arguments, with the fleet's).
    :param fleet: the fleet fields.
    :param decision_delay_steps: d >= 0, the age of the channel observations (steps), < ``episode_steps``.
    """

    metadata = {"render_modes": []}  # noqa: RUF012
    action_space: spaces.Discrete
    # ignore: gymnasium types spaces.Dict as a Space of dict[str, Space], not of the dicts of arrays it samples
    observation_space: spaces.Dict  # type: ignore[assignment]

    def __init__(
        self,
        config: ReqibaConfig | None = None,
        fleet: FleetConfig | None = None,
        decision_delay_steps: int = 0,
        **fields: Any,
    ) -> None:
        parallel = FleetParallelEnv(config, fleet, **fields)  # the fields' checks and the observation space
        self.config, self.fleet = parallel.config, parallel.fleet
        self.delay = check_int(
            "decision_delay_steps", decision_delay_steps, 0, self.config.episode_steps - 1, note="(steps)"
        )
        self.action_space = parallel.action_space("uav_0")
        self.observation_space = spaces.Dict(
            {
                **parallel.observation_space("uav_0").spaces,
                CHOSEN_KEY: spaces.Box(0.0, float(self.fleet.n_uavs - 1), (self.config.n_candidates,), np.float32),
            }
        )
        self._parallel = parallel
        self.world: FleetWorld | None = None
        self._episodes: list[EpisodeObservations] = []
        self._done = True

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        world = options.pop("world", None)
        if options:
            raise ReqibaValueError(f"unknown reset option(s) {sorted(options)}: allowed ['world']")
        if world is None:
            world = FleetWorld.generate(self.config, self.fleet, self.np_random)
        elif not isinstance(world, FleetWorld) or world.config != self.config or world.fleet != self.fleet:
            raise ReqibaValueError("options['world'] must be a FleetWorld built with this env's config and fleet")
        self.world = world
        self._episodes = [EpisodeObservations.build(sc) for sc in world.scenarios]
        n, steps = world.n_uavs, world.n_steps
        self._serving = np.array(world.initial_bs, dtype=np.intp)
        self._t, self._k = 0, 0
        self._chosen: list[int] = []
        self._rates: list[float] = []
        self._handover: list[bool] = []
        self._rewards = np.zeros((n, steps))
        self._flags = np.zeros((n, steps), dtype=bool)
        self._bs = np.zeros((n, steps), dtype=np.intp)
        self._done = False
        obs = self._observation()
        return obs, {"uav": 0, "step": 0}

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("step() called on a finished episode (or before reset()): call reset() first")
        k, t = self._k, self._t
        slot = self._parallel._slot(f"uav_{k}", action)  # the fleet env's action check and message
        bs = int(self._current.ids[slot])
        sc = self._world.scenarios[k]
        rate = float(channel.rate(sc.directional_sinr_at(np.asarray(t), np.asarray(bs))))
        before = self._partial_value()
        self._chosen.append(bs)
        self._rates.append(rate)
        self._handover.append(bs != int(self._serving[k]))
        reward = self._partial_value() - before
        info: dict[str, Any] = {"uav": k, "step": t, "bs_id": bs}
        self._k += 1
        if self._k == self._world.n_uavs:  # the step is decided: play it
            cfg = self.config
            step_rewards = shared_rewards(
                self._rates, self._chosen, self._handover, cfg.handover_penalty, self.fleet.sharing
            )
            self._rewards[:, t], self._flags[:, t], self._bs[:, t] = step_rewards, self._handover, self._chosen
            self._serving = np.array(self._chosen, dtype=np.intp)
            self._chosen, self._rates, self._handover = [], [], []
            self._k, self._t = 0, t + 1
        terminated = self._t >= self._world.n_steps
        if terminated:
            self._done = True
            info[FLEET_EPISODE_KEY] = fleet_metrics(self._rewards, self._flags, self.config.step_s).to_dict()
            obs = self._last_obs
        else:
            obs = self._observation()
        return obs, float(reward), terminated, False, info

    @property
    def played_bs(self) -> np.ndarray:
        """Every UAV's BS at every decided step so far, shape (N, T) (a copy)."""
        return self._bs.copy()

    @property
    def _world(self) -> FleetWorld:
        """The world of the episode being played (set by ``reset``)."""
        if self.world is None:
            raise RuntimeError("no episode is being played: call reset() first")
        return self.world

    def _partial_value(self) -> float:
        if not self._chosen:
            return 0.0
        tau = self.config.handover_penalty
        return float(np.sum(shared_rewards(self._rates, self._chosen, self._handover, tau, self.fleet.sharing)))

    def _observation(self) -> dict[str, np.ndarray]:
        k, t = self._k, self._t
        seen = max(0, t - self.delay)
        current = self._episodes[k].step(seen, int(self._serving[k]))
        self._current = current
        obs = current.observation
        obs["final_step"] = np.array([1.0 if t == self._world.n_steps - 1 else 0.0], dtype=np.float32)
        others = np.delete(self._serving, k)
        obs[LOAD_KEY] = (current.ids[:, None] == others[None, :]).sum(axis=1).astype(np.float32)
        chosen = np.asarray(self._chosen, dtype=np.intp)
        obs[CHOSEN_KEY] = (current.ids[:, None] == chosen[None, :]).sum(axis=1).astype(np.float32)
        self._last_obs = {key: value.copy() for key, value in obs.items()}
        return obs


def make_centralised_env(n_uavs: int = 3, decision_delay_steps: int = 0, **fields: Any) -> CentralisedFleetEnv:
    """The centralised controller's env.

    :param n_uavs: number of UAVs N.
    :param decision_delay_steps: the age of the channel observations (steps).
    :param fields: the fleet's and the scenario's fields.
    """
    fleet, config = split_fields({"n_uavs": n_uavs, **fields})
    return CentralisedFleetEnv(config, fleet, decision_delay_steps)


class CentralisedPolicyScheme(FleetScheme):
    """A trained centralised controller (greedy actions) playing a world.

    :param model: anything with SB3's ``predict`` on one Dict observation.
    :param decision_delay_steps: the controller's d.
    :param label: the name in tables.
    """

    name = "fleet_centralised_policy"

    def __init__(self, model: Any, decision_delay_steps: int = 0, label: str | None = None) -> None:
        self.model = model
        self.delay = decision_delay_steps
        self._label = label or self.name

    @property
    def label(self) -> str:
        return self._label

    def associate(self, world: FleetWorld) -> np.ndarray:
        env = CentralisedFleetEnv(world.config, world.fleet, self.delay)
        obs, _ = env.reset(options={"world": world})
        done = False
        while not done:
            action, _ = self.model.predict(obs, deterministic=True)
            obs, _, done, _, _ = env.step(int(action))
        return env.played_bs
