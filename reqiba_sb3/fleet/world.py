"""One fleet episode's world: the paper's BSs and buildings, one flight per UAV, the initial associations.

Every UAV's channel is the single-UAV :class:`~reqiba_sb3.envs.Scenario` of its own flight (the same BSs,
buildings and formulas as ``Reqiba-v0``). The per-(step, BS) geometry of the whole fleet (horizontal offsets,
distances, bearings, elevations, exact line of sight, omni powers) is computed in one batch, by a scenario
whose trajectory is all the fleet's positions, and each UAV's scenario is given its rows: every one of those
arrays is computed element by element, so the rows are bit for bit what the UAV's own scenario would compute
(tested against ``Reqiba-v0``), at the cost of one call instead of N.

Random stream (ours). ``generate`` draws, from the episode's generator: the leader's world exactly as
``Reqiba-v0``'s ``reset`` does (BSs, buildings, trajectory, fading), then per follower its start offset, its
turns (``turns="per_uav"``) and its fading gains, then the initial associations, the leader's first (as
``Reqiba-v0`` draws it). So ``n_uavs=1`` is ``Reqiba-v0``'s episode bit for bit, and the leader's world and
flight do not depend on the fleet's size.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from gymnasium.utils import seeding
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.common.checks import check_int
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs.buildings import BuildingGrid
from reqiba_sb3.envs.fading import FadingGains, sample_gains
from reqiba_sb3.envs.scenario import Scenario
from reqiba_sb3.fleet.config import FleetConfig
from reqiba_sb3.fleet.formation import follower_flight, follower_offset

IntArray = NDArray[np.intp]
FloatArray = NDArray[np.float64]

#: The scenario's per-(step, BS) geometry computed for the whole fleet at once (cached properties of Scenario).
BATCHED_ARRAYS = ("horizontal_m", "bearing_rad", "elevation_rad", "los", "omni_power_w")


@dataclass(frozen=True)
class FleetWorld:
    """The world of one fleet episode.

    :param fleet: the fleet fields.
    :param scenarios: one single-UAV scenario per UAV (UAV 0, the leader, first), all with the same config,
        BSs and buildings.
    :param initial_bs: each UAV's association before the first decision, shape (N,) (BS ids).
    """

    fleet: FleetConfig
    scenarios: tuple[Scenario, ...]
    initial_bs: IntArray

    def __post_init__(self) -> None:
        if len(self.scenarios) != self.fleet.n_uavs:
            raise ReqibaValueError(f"scenarios has {len(self.scenarios)} flights: expected n_uavs={self.fleet.n_uavs}")
        first = self.scenarios[0]
        for sc in self.scenarios[1:]:
            if sc.config != first.config or sc.grid is not first.grid or not np.array_equal(sc.bs_xy, first.bs_xy):
                raise ReqibaValueError("every UAV's scenario must share the config, the BSs and the building grid")
        init = np.asarray(self.initial_bs)
        if init.shape != (self.fleet.n_uavs,) or not np.issubdtype(init.dtype, np.integer):
            raise ReqibaValueError(f"initial_bs must be ({self.fleet.n_uavs},) integer BS ids, got {init.shape}")
        if np.any(init < 0) or np.any(init >= first.n_bs):
            raise ReqibaValueError(f"initial_bs has ids outside 0..{first.n_bs - 1}: {init.tolist()}")
        init = init.astype(np.intp)
        init.setflags(write=False)
        object.__setattr__(self, "initial_bs", init)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def generate(cls, config: ReqibaConfig, fleet: FleetConfig, rng: np.random.Generator) -> FleetWorld:
        """A random fleet episode drawn from ``rng`` (order in the module docstring).

        :param config: the scenario.
        :param fleet: the fleet fields (``fleet.check_fits(config)`` is assumed done).
        :param rng: the episode's generator.
        """
        leader = Scenario.generate(config, rng)
        flights = [(leader.trajectory, leader.headings)]
        fading = [leader.fading]
        for _ in range(1, fleet.n_uavs):
            offset = follower_offset(fleet.formation_spread_m, rng)
            flights.append(
                follower_flight(config, leader.trajectory, leader.headings, offset, fleet.turns == "per_uav", rng)
            )
            fading.append(sample_gains(config, (leader.n_steps, leader.n_bs), rng))
        scenarios = batched_scenarios(config, leader.bs_xy, leader.grid, flights, fading)
        initial = np.array([initial_association(sc, rng) for sc in scenarios], dtype=np.intp)
        return cls(fleet, scenarios, initial)

    @classmethod
    def from_seed(cls, config: ReqibaConfig, fleet: FleetConfig, seed: int) -> FleetWorld:
        """The world the fleet env's ``reset(seed=seed)`` draws (Gymnasium's seeding of the generator).

        :param config: the scenario.
        :param fleet: the fleet fields.
        :param seed: the reset seed (an int >= 0).
        """
        rng, _ = seeding.np_random(check_int("seed", seed, 0))
        return cls.generate(config, fleet, rng)

    @classmethod
    def from_arrays(
        cls,
        config: ReqibaConfig,
        fleet: FleetConfig,
        bs_xy: ArrayLike,
        building_heights: ArrayLike,
        trajectories: ArrayLike,
        initial_bs: ArrayLike,
    ) -> FleetWorld:
        """A hand-built fleet episode (checked as :meth:`Scenario.from_arrays` checks one flight; no fading).

        :param config: the scenario (``fading="none"``).
        :param fleet: the fleet fields (its ``n_uavs`` is the number of flights).
        :param bs_xy: BS positions, shape (B, 2) (m).
        :param building_heights: the grid's heights (n, n) (m).
        :param trajectories: each UAV's positions, shape (N, T, 2) (m).
        :param initial_bs: each UAV's association before the first decision, shape (N,).
        """
        traj = np.asarray(trajectories, dtype=np.float64)
        if traj.ndim != 3 or traj.shape[0] != fleet.n_uavs:
            raise ReqibaValueError(
                f"trajectories must have shape (n_uavs={fleet.n_uavs}, episode_steps, 2), got {traj.shape}"
            )
        checked = [Scenario.from_arrays(config, bs_xy, building_heights, t) for t in traj]
        flights = [(sc.trajectory, sc.headings) for sc in checked]
        scenarios = batched_scenarios(config, checked[0].bs_xy, checked[0].grid, flights, [None] * fleet.n_uavs)
        return cls(fleet, scenarios, np.asarray(initial_bs))

    # ------------------------------------------------------------------ sizes
    @property
    def config(self) -> ReqibaConfig:
        """The scenario configuration."""
        return self.scenarios[0].config

    @property
    def n_uavs(self) -> int:
        """Number of UAVs N."""
        return len(self.scenarios)

    @property
    def n_steps(self) -> int:
        """Number of decisions T."""
        return self.scenarios[0].n_steps

    def rates_of(self, bs_ids: ArrayLike) -> FloatArray:
        """Penalty-free, unshared rate ``log2(1 + SINR)`` of each UAV's link to the given BS at each step.

        :param bs_ids: the serving BS of each UAV at each step, shape (N, T).
        :return: shape (N, T) (bit/s/Hz).
        """
        s = np.asarray(bs_ids)
        if s.shape != (self.n_uavs, self.n_steps):
            raise ReqibaValueError(f"bs_ids must have shape ({self.n_uavs}, {self.n_steps}), got {s.shape}")
        steps = np.arange(self.n_steps)
        return np.stack(
            [np.log2(1.0 + sc.directional_sinr_at(steps, sc.checked_ids(s[i]))) for i, sc in enumerate(self.scenarios)]
        )


def initial_association(scenario: Scenario, rng: np.random.Generator) -> int:
    """The association before the first decision, by the config's ``initial_association``, as ``Reqiba-v0``.

    ``"random"`` draws one integer from ``rng`` (a random candidate slot of step 0); the others draw nothing.

    :param scenario: the UAV's world.
    :param rng: the episode's generator.
    """
    mode = scenario.config.initial_association
    if mode == "random":
        return int(scenario.candidate_ids[0, rng.integers(scenario.config.n_candidates)])
    if mode == "closest":
        return int(scenario.closest_ids[0])
    return int(scenario.power_order[0, 0])


def batched_scenarios(
    config: ReqibaConfig,
    bs_xy: FloatArray,
    grid: BuildingGrid,
    flights: Sequence[tuple[FloatArray, FloatArray]],
    fading: Sequence[FadingGains | None],
) -> tuple[Scenario, ...]:
    """One scenario per flight, whose geometry (:data:`BATCHED_ARRAYS`) is computed for all flights at once.

    :param config: the scenario configuration.
    :param bs_xy: BS positions, shape (B, 2) (m).
    :param grid: the building grid.
    :param flights: each UAV's (positions (T, 2) m, headings (T,) rad).
    :param fading: each UAV's fading gains (None without fading).
    """
    steps = flights[0][0].shape[0]
    points = np.concatenate([xy for xy, _ in flights])
    plain = config if config.fading == "none" else config.replace(fading="none")
    batch = Scenario(plain, bs_xy, grid, points)
    offsets = batch._offsets  # the cached x and y offsets the other arrays derive from
    arrays = {name: getattr(batch, name) for name in BATCHED_ARRAYS}
    out = []
    for i, ((xy, headings), gains) in enumerate(zip(flights, fading, strict=True)):
        rows = slice(i * steps, (i + 1) * steps)
        sc = Scenario(config, bs_xy, grid, xy, headings, gains)
        # Scenario's cached properties live in its __dict__: these rows are what it would compute itself.
        sc.__dict__["_offsets"] = (offsets[0][rows], offsets[1][rows])
        for name, value in arrays.items():
            sc.__dict__[name] = value[rows]
        out.append(sc)
    return tuple(out)
