"""Fleet association schemes and bounds: a :class:`FleetWorld` in, every UAV's BS at every step (N, T) out.

============================== ===================================================================================
name                           decision
============================== ===================================================================================
``independent <scheme>``       any single-UAV scheme (or trained model) applied to each UAV on its own flight,
                               blind to the others (ours: the paper's REQIBA run by every UAV)
``fleet_greedy``               per step, the joint assignment of the UAVs' candidates maximising the shared sum
                               of IPNN-predicted rates (no handover term; ours)
``fleet_lookahead_planner``    centralised receding horizon (Section VIII's centralised algorithm; the planner is
                               ours): at each step the exact joint DP over the next K steps of IPNN-predicted rates
                               along each UAV's current velocity, over each UAV's candidates of the step, loads and
                               handover penalty included; the first joint decision is taken
``fleet_optimum``              the exact joint DP over the whole episode's true rates over the candidate slots
                               (:mod:`reqiba_sb3.fleet.joint_dp`), O(T 2^N K^N); above ``max_states`` joint
                               states the named upper bound ``fleet_group_bound`` instead
============================== ===================================================================================

Every scheme is scored by :func:`score` (the sharing rule on the true rates of the links played).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from reqiba_sb3.baselines import AssociationScheme, Episode, PolicyScheme
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.envs import ReqibaEnv, channel
from reqiba_sb3.envs.lookahead import plan_values
from reqiba_sb3.envs.metrics import handover_flags
from reqiba_sb3.fleet.joint_dp import MAX_JOINT_STATES, JointPlan, joint_optimum, unique_options
from reqiba_sb3.fleet.metrics import FleetMetrics, fleet_metrics
from reqiba_sb3.fleet.parallel import LOAD_KEY, FleetParallelEnv
from reqiba_sb3.fleet.sharing import fleet_rewards
from reqiba_sb3.fleet.world import FleetWorld

IntArray = NDArray[np.intp]
FloatArray = NDArray[np.float64]

#: Default plan length of ``fleet_lookahead_planner`` (steps, the current one included): the single-UAV
#: planner's default (reqiba_sb3.baselines.lookahead_planner.DEFAULT_HORIZON), chosen there on validation seeds.
DEFAULT_HORIZON = 8
#: Joint states per planning step of ``fleet_lookahead_planner`` (ours): with more UAVs each keeps only its
#: k best options by its own plan value, k = floor(max_states ** (1/N)) (10 at N <= 3, 5 at N = 4, 4 at N = 6).
PLANNER_MAX_STATES = 4_096


def score(world: FleetWorld, bs_ids: IntArray) -> FleetMetrics:
    """The fleet totals of an episode played with the given BS sequences (true, possibly faded, rates).

    :param world: the episode.
    :param bs_ids: each UAV's serving BS at each step, shape (N, T).
    """
    bs = np.asarray(bs_ids)
    cfg = world.config
    rewards = fleet_rewards(world.rates_of(bs), bs, world.initial_bs, cfg.handover_penalty, world.fleet.sharing)
    flags = np.stack([handover_flags(row, int(b)) for row, b in zip(bs, world.initial_bs, strict=True)])
    return fleet_metrics(rewards, flags, cfg.step_s)


class FleetScheme(ABC):
    """A fleet association scheme; subclasses set :attr:`name` and implement :meth:`associate`."""

    name: ClassVar[str] = "fleet_scheme"

    @abstractmethod
    def associate(self, world: FleetWorld) -> IntArray:
        """Every UAV's serving BS at every step of ``world``, shape (N, T)."""

    @property
    def label(self) -> str:
        """The name used in result tables."""
        return self.name


class Independent(FleetScheme):
    """A single-UAV scheme applied to each UAV on its own flight, blind to the others.

    Observation-driven schemes (:class:`~reqiba_sb3.baselines.PolicyScheme`, e.g. a trained model) see each
    UAV's ``Reqiba-v0`` observation (the fleet env's without ``fleet_load``); the others get the UAV's
    single-UAV :class:`~reqiba_sb3.baselines.Episode` (its world and initial association).

    :param scheme: the single-UAV scheme.
    """

    def __init__(self, scheme: AssociationScheme) -> None:
        if not isinstance(scheme, AssociationScheme):
            raise ReqibaValueError(f"scheme must be a reqiba_sb3.baselines.AssociationScheme, got {type(scheme)}")
        self.scheme = scheme

    @property
    def label(self) -> str:
        return f"independent {self.scheme.label}"

    def associate(self, world: FleetWorld) -> IntArray:
        episodes = uav_episodes(world)
        if isinstance(self.scheme, PolicyScheme):
            return _policy_rollout(self.scheme, world, episodes)
        return np.stack([np.asarray(self.scheme.associate(ep), dtype=np.intp) for ep in episodes])


def uav_episodes(world: FleetWorld) -> list[Episode]:
    """Each UAV's single-UAV episode: its world and its initial association (its env is a fresh ``Reqiba-v0``)."""
    env = ReqibaEnv(world.config)
    return [
        Episode(sc, int(b), 0, env, given_scenario=True)
        for sc, b in zip(world.scenarios, world.initial_bs, strict=True)
    ]


def _policy_rollout(scheme: PolicyScheme, world: FleetWorld, episodes: list[Episode]) -> IntArray:
    for ep in episodes:
        scheme.start_episode(ep)
    env = FleetParallelEnv(world.config, world.fleet)
    obs, infos = env.reset(options={"world": world})
    out = np.empty((world.n_uavs, world.n_steps), dtype=np.intp)
    while env.agents:
        t = env.t
        actions = {}
        for agent in env.agents:
            single = {k: v for k, v in obs[agent].items() if k != LOAD_KEY}
            actions[agent] = int(scheme.predict(single, infos[agent]))
        obs, _, _, _, infos = env.step(actions)
        for i, agent in enumerate(env.possible_agents):
            out[i, t] = infos[agent]["bs_id"]
    return out


def candidate_options(world: FleetWorld, rates: str = "true") -> tuple[IntArray, FloatArray]:
    """Each UAV's distinct candidate BSs at each step (the rule's candidates) and their rates, (N, T, zeta).

    :param world: the episode.
    :param rates: ``"true"`` (log2(1 + the true directional SINR), what the rewards use) or ``"predicted"``
        (log2(1 + the IPNN-predicted SINR), what the UAVs can know).
    """
    ids, values = [], []
    for sc in world.scenarios:
        cand = sc.candidate_ids
        if rates == "true":
            r = channel.rate(sc.candidate_sinr)
        elif rates == "predicted":
            r = channel.rate(np.take_along_axis(sc.predicted_sinr, cand, axis=1))
        else:
            raise ReqibaValueError(f"rates={rates!r} is invalid: allowed 'true' or 'predicted'")
        u_ids, u_rates = unique_options(cand, r)
        ids.append(u_ids)
        values.append(u_rates)
    return np.stack(ids), np.stack(values)


class FleetGreedy(FleetScheme):
    """Per step, the joint assignment maximising the shared sum of IPNN-predicted rates (no handover term).

    Exact over the UAVs' candidates while K^N <= ``max_states``; above, each UAV keeps its k best candidates by
    predicted rate at each step, k = floor(max_states ** (1/N)) (ours).

    :param max_states: the largest joint grid searched per step (K^N).
    """

    name: ClassVar[str] = "fleet_greedy"

    def __init__(self, max_states: int = PLANNER_MAX_STATES) -> None:
        self.max_states = max_states

    def associate(self, world: FleetWorld) -> IntArray:
        ids, rates = candidate_options(world, "predicted")
        n, _, k = ids.shape
        keep = min(k, max(1, math.floor(self.max_states ** (1.0 / n) + 1e-9)))
        if keep < k:  # the best `keep` options of each UAV and step (padding, -1, has rate 0 and sorts last)
            order = np.argsort(np.where(ids >= 0, -rates, np.inf), axis=2, kind="stable")[:, :, :keep]
            ids = np.take_along_axis(ids, order, axis=2)
            rates = np.take_along_axis(rates, order, axis=2)
        # With tau = 1 the joint DP has no coupling between steps: it is the per-step joint argmax.
        return joint_optimum(
            ids, rates, world.initial_bs, 1.0, world.fleet.sharing, max(self.max_states, keep**n)
        ).bs_ids


class FleetOptimum(FleetScheme):
    """The exact joint optimum over the candidate slots (the bound no policy over the action space beats, under
    the paper's candidate rule; under the predicted rules the serving slot adds options, as for the single-UAV
    ``optimum_candidates``).

    Above ``max_states`` joint states (K^N) it returns :meth:`group_bound`'s plan and :attr:`last_exact` is False.

    :param max_states: the largest joint grid solved exactly.
    """

    name: ClassVar[str] = "fleet_optimum"

    def __init__(self, max_states: int = MAX_JOINT_STATES) -> None:
        self.max_states = max_states
        self.last_exact = True

    def solve(self, world: FleetWorld) -> JointPlan:
        """The exact plan (its value is the fleet objective on the DP's rates)."""
        ids, rates = candidate_options(world, "true")
        cfg = world.config
        return joint_optimum(ids, rates, world.initial_bs, cfg.handover_penalty, world.fleet.sharing, self.max_states)

    def value(self, world: FleetWorld) -> tuple[float, bool]:
        """The optimum's value if the grid fits (``(value, True)``), else ``(group_bound, False)``."""
        k = world.config.n_candidates
        if k**world.n_uavs <= self.max_states:
            return self.solve(world).value, True
        return self.group_bound(world), False

    def group_bound(self, world: FleetWorld) -> float:
        """``fleet_group_bound`` (ours), an upper bound of the joint optimum: the fleet split into groups of
        consecutive UAVs, each of the largest size g with K^g <= ``max_states``, and the exact joint optima of
        the groups summed. Valid because sharing a BS with fewer UAVs never earns less (``R / n`` falls with n),
        so every joint plan scores at least as much group by group; equal to the optimum with
        ``sharing="none"`` and when one group holds the whole fleet."""
        ids, rates = candidate_options(world, "true")
        k = world.config.n_candidates
        size = max(1, math.floor(math.log(self.max_states) / math.log(k) + 1e-12))
        total = 0.0
        cfg = world.config
        for start in range(0, world.n_uavs, size):
            g = slice(start, min(start + size, world.n_uavs))
            plan = joint_optimum(
                ids[g], rates[g], world.initial_bs[g], cfg.handover_penalty, world.fleet.sharing, self.max_states
            )
            total += plan.value
        return total

    def associate(self, world: FleetWorld) -> IntArray:
        k = world.config.n_candidates
        self.last_exact = k**world.n_uavs <= self.max_states
        if not self.last_exact:
            raise ReqibaValueError(
                f"fleet_optimum: K^N = {k}^{world.n_uavs} joint states exceed max_states={self.max_states}; "
                "use FleetOptimum.value (which falls back to the named fleet_group_bound)"
            )
        return self.solve(world).bs_ids


class FleetLookaheadPlanner(FleetScheme):
    """Centralised receding horizon over IPNN-predicted rates along each UAV's current velocity.

    At decision t, UAV i's options are its action set (its candidates of t, the serving slot included under
    the predicted rules), kept for the whole plan (what it can switch to now); their rates over the next K
    steps are ``Scenario.lookahead_rates`` (the UAV's past only). The exact joint DP (loads and handover
    penalty included, from the current associations) is solved over those K steps and its first joint decision
    is played. Above :data:`PLANNER_MAX_STATES` joint states each UAV keeps its k best options by its own
    single-UAV plan value (:func:`~reqiba_sb3.envs.lookahead.plan_values`; ours).

    :param horizon: K >= 1 (steps, the current one included).
    :param max_states: the joint grid per plan.
    """

    name: ClassVar[str] = "fleet_lookahead_planner"

    def __init__(self, horizon: int = DEFAULT_HORIZON, max_states: int = PLANNER_MAX_STATES) -> None:
        if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
            raise ReqibaValueError(f"horizon={horizon!r} is invalid: allowed an integer >= 1")
        self.horizon = horizon
        self.max_states = max_states

    def associate(self, world: FleetWorld) -> IntArray:
        cfg = world.config
        n, steps, zeta = world.n_uavs, world.n_steps, cfg.n_candidates
        tau, sharing = cfg.handover_penalty, world.fleet.sharing
        look = [sc.lookahead_rates(self.horizon) for sc in world.scenarios]  # (T, K, B) each
        values = [plan_values(r, tau) for r in look]
        keep = max(1, math.floor(self.max_states ** (1.0 / n) + 1e-9))
        keep = min(keep, zeta)
        serving = np.array(world.initial_bs, dtype=np.intp)
        out = np.empty((n, steps), dtype=np.intp)
        for t in range(steps):
            ids = np.full((n, self.horizon, keep), -1, dtype=np.intp)
            rates = np.zeros((n, self.horizon, keep))
            for i, sc in enumerate(world.scenarios):
                options = _action_set(sc.candidate_ids[t], int(serving[i]), cfg.candidate_rule)
                if options.size > keep:
                    worth = values[i].switch[t, options].copy()
                    worth[options == serving[i]] = values[i].stay[t, serving[i]]
                    options = options[np.sort(np.argsort(-worth, kind="stable")[:keep])]
                ids[i, :, : options.size] = options
                rates[i, :, : options.size] = look[i][t][:, options]
            plan = joint_optimum(ids, rates, serving, tau, sharing, max(self.max_states, keep**n))
            serving = plan.bs_ids[:, 0]
            out[:, t] = serving
        return out


def _action_set(candidates: IntArray, serving: int, rule: str) -> IntArray:
    """The distinct BSs a UAV can pick at a step: its candidates, and under the predicted rules the serving BS
    (the env's serving slot)."""
    _, first = np.unique(candidates, return_index=True)
    out = candidates[np.sort(first)]
    if rule != "paper" and serving not in out:
        out = np.concatenate([out[:-1], [serving]])
    return out.astype(np.intp)


#: The fleet schemes by name (independent ones are built with :class:`Independent`).
FLEET_SCHEMES: dict[str, type[FleetScheme]] = {
    cls.name: cls for cls in (FleetGreedy, FleetLookaheadPlanner, FleetOptimum)
}
