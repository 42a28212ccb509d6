"""The fleet's own fields: how many UAVs, their formation, their turns and how a BS shares its time.

Whose each choice is (paper Section VIII names "a fleet of UAVs on a joint mission"; the rest is ours):

- ``n_uavs``: the fleet of Section VIII. Every UAV flies at the scenario's ``uav_height_m``.
- ``formation_spread_m`` (ours): the leader starts and heads as in ``Reqiba-v0``; follower i starts at
  ``leader_start + r_i (cos a_i, sin a_i)`` with ``r_i = spread * sqrt(U)``, ``a_i = 2 pi U'`` (uniform in the
  disc), with the leader's heading.
- ``turns`` (ours): ``"formation"`` (the whole formation turns together: every UAV keeps its offset from the
  leader) or ``"per_uav"`` (each UAV draws its own +-30 deg turns with the scenario's ``turn_probability``).
- ``sharing`` (ours): ``"equal"``, a BS that serves n fleet UAVs in a step gives each 1/n of its time
  (rate ``R / n``); ``"none"``, every UAV gets its single-UAV rate (no fleet coupling).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from reqiba_sb3.common.checks import check_int, check_number
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig

#: The allowed values of :attr:`FleetConfig.sharing`.
SHARING_RULES = ("equal", "none")
#: The allowed values of :attr:`FleetConfig.turns`.
TURN_MODES = ("formation", "per_uav")
#: Largest fleet (ours: the joint state of the exact optimum grows as K**N; 16 UAVs keep one step's
#: observations of the fleet under a few MB at Table I).
MAX_UAVS = 16


@dataclass(frozen=True)
class FleetConfig:
    """The fleet fields, validated at construction (errors name the field, the value and what is allowed).

    :param n_uavs: number of UAVs N (1..:data:`MAX_UAVS`).
    :param formation_spread_m: radius of the disc around the leader's start the followers start in (m, >= 0).
    :param turns: ``"formation"`` or ``"per_uav"`` (see the module docstring).
    :param sharing: ``"equal"`` or ``"none"`` (see the module docstring).
    """

    n_uavs: int = 3
    formation_spread_m: float = 50.0
    turns: str = "formation"
    sharing: str = "equal"

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_uavs", check_int("n_uavs", self.n_uavs, 1, MAX_UAVS, note="(UAVs)"))
        spread = check_number("formation_spread_m", self.formation_spread_m, "float", 0.0, math.inf, True, False)
        object.__setattr__(self, "formation_spread_m", float(spread))
        for name, allowed in (("turns", TURN_MODES), ("sharing", SHARING_RULES)):
            value = getattr(self, name)
            if not isinstance(value, str) or value not in allowed:
                raise ReqibaValueError(f"{name}={value!r} is invalid: allowed {list(allowed)}")

    def check_fits(self, config: ReqibaConfig) -> None:
        """Refuse a spread that takes a follower beyond the observation's distance bound.

        A follower is at most ``formation_spread_m`` (formation turns) or ``formation_spread_m`` plus the
        scenario's largest excursion (per-UAV turns) from where the leader's rule could put it; the
        observation's distances are bounded for UAVs within ``max(area_m / sqrt(2), max_uav_radius_m)`` of the
        centre (``reqiba_sb3.envs.observations.distance_bound_m``).

        :param config: the scenario.
        :raises ReqibaValueError: naming ``formation_spread_m``, its value and the largest allowed.
        """
        limit = max(config.area_m / math.sqrt(2.0), config.max_uav_radius_m) - config.max_uav_radius_m
        if self.n_uavs > 1 and self.formation_spread_m > limit:
            raise ReqibaValueError(
                f"formation_spread_m={self.formation_spread_m!r} is out of range for area_m={config.area_m!r}: "
                f"allowed 0..{limit:g} m (followers must stay within the observation's distance bound)"
            )

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dict."""
        return asdict(self)


#: Names of the fleet's fields (the other keyword arguments of the fleet envs are ``ReqibaConfig`` fields).
FLEET_FIELDS = ("n_uavs", "formation_spread_m", "turns", "sharing")


def split_fields(fields: dict[str, Any]) -> tuple[FleetConfig, ReqibaConfig]:
    """Split keyword arguments into the fleet's fields and the scenario's (``ReqibaConfig``) fields.

    :param fields: any mix of :data:`FLEET_FIELDS` and ``ReqibaConfig`` field names.
    :return: (fleet, scenario), both validated; unknown names raise ``ReqibaValueError`` from ``ReqibaConfig``.
    """
    fleet = {k: v for k, v in fields.items() if k in FLEET_FIELDS}
    scenario = {k: v for k, v in fields.items() if k not in FLEET_FIELDS}
    fleet_cfg = FleetConfig(**fleet)
    config = ReqibaConfig.from_dict(scenario)
    fleet_cfg.check_fits(config)
    return fleet_cfg, config
