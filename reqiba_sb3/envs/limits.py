"""Numeric limits of a scenario for the environment, checked when the env is built.

The channel must stay inside float64 and the float32 observation. Each quantity is evaluated
with the env's own formulas (float64, overflow to inf and underflow to 0 allowed), on the
configuration and, to find the allowed limit, on copies of it with one field changed:

- the UAV height and the observation's distance bound
  (:func:`~reqiba_sb3.envs.observations.distance_bound_m`: the area's diagonal plus the UAV's
  excursion) must fit a float32 (:data:`MAX_LENGTH_M`);
- the largest sum of received powers, the UAV gain eta
  (:func:`~reqiba_sb3.envs.channel.uav_antenna_gain`) times N BSs
  (:func:`~reqiba_sb3.config.bounds.bs_count_bound`) times the strongest received power
  (:func:`~reqiba_sb3.envs.channel.max_omni_power_w`), must stay below :data:`MAX_POWER_W` (1e300 W);
- the strongest received power must stay above :data:`MIN_POWER_W`, the observation's power
  floor (:data:`~reqiba_sb3.envs.observations.POWER_FLOOR_DBM`, -250 dBm), else every power
  underflows to it;
- the largest SINR (:func:`~reqiba_sb3.envs.channel.directional_sinr` of the strongest power
  without interference) must stay below :data:`MAX_POWER_W`.

Each refusal is a :class:`~reqiba_sb3.common.errors.ReqibaValueError` naming the field most responsible,
its value and its allowed limit with the other fields as given
(:func:`reqiba_sb3.config.bounds.refuse`), in well under a second. The env checks at construction;
so do the dataset generators, which build scenarios without an env. The memory of an episode is
checked by the config itself (:mod:`reqiba_sb3.config.bounds`).
"""

from __future__ import annotations

import functools

import numpy as np

from reqiba_sb3.common.checks import show_number
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig, field_defaults
from reqiba_sb3.config.bounds import bs_count_bound, refuse
from reqiba_sb3.envs import channel
from reqiba_sb3.envs.observations import POWER_FLOOR_DBM, distance_bound_m

#: Largest channel quantity allowed (W, or linear SINR): far from float64's 1.8e308, sums stay finite.
MAX_POWER_W = 1e300
#: Smallest "strongest received power" allowed (W): the observation's power floor, -250 dBm.
MIN_POWER_W = 10.0 ** ((POWER_FLOOR_DBM - 30.0) / 10.0)
#: Largest distance or height allowed (m): observations are float32 (max 3.4e38).
MAX_LENGTH_M = 1e38

_DISTANCE_FIELDS = ("area_m", "uav_speed_mps", "step_s", "episode_steps")
_POWER_FIELDS = (
    "bs_power_w",
    "bs_antenna_elements",
    "near_field_loss_db",
    "alpha_los",
    "alpha_nlos",
    "uav_height_m",
    "bs_height_m",
)


@functools.lru_cache(maxsize=64)
def check_channel_limits(config: ReqibaConfig) -> None:
    """``ReqibaValueError`` if a channel quantity of ``config`` overflows float64, underflows to the
    power floor, or a length does not fit the float32 observation (see the module docstring).
    Memoised per config.

    :param config: the scenario configuration.
    """
    if config.uav_height_m > MAX_LENGTH_M:
        raise ReqibaValueError(
            f"uav_height_m={show_number(config.uav_height_m)} is too large: the observation holds it as a float32: "
            f"allowed uav_height_m <= {MAX_LENGTH_M:g}"
        )
    problem = _channel_problem(config)
    if problem is not None:
        fields, what = problem
        refuse(config, field_defaults(), fields, lambda trial: _channel_problem(trial) is None, what)


def _channel_problem(config: ReqibaConfig) -> tuple[tuple[str, ...], str] | None:
    """The first numeric problem of ``config`` (or of a trial copy): (fields involved, what), or None."""
    with np.errstate(all="ignore"):
        distance = distance_bound_m(config)
        if not distance <= MAX_LENGTH_M:
            return _DISTANCE_FIELDS, (
                f"the largest BS-UAV distance {distance:.3g} m does not fit the float32 observation "
                f"(allowed <= {MAX_LENGTH_M:g} m)"
            )
        strongest = _strongest_power_w(config)
        eta = channel.uav_antenna_gain(np.float64(config.beamwidth_rad))
        total = eta * bs_count_bound(config) * strongest
        if not total < MAX_POWER_W:
            return (*_POWER_FIELDS, "beamwidth_deg"), (
                f"eta * N * p * N_t * c * d_min^-alpha, the largest sum of received powers, {_amount(total, ' W')} "
                f"and overflows the channel's float64 arithmetic (allowed < {MAX_POWER_W:g} W)"
            )
        if strongest < MIN_POWER_W:
            return _POWER_FIELDS, (
                f"the strongest received power p * N_t * c * d_min^-alpha is {strongest:.3g} W, below the "
                f"observation's floor of {MIN_POWER_W:g} W ({POWER_FLOOR_DBM:g} dBm): every power would underflow to it"
            )
        sinr = float(channel.directional_sinr(strongest, 0.0, config))
        if not sinr < MAX_POWER_W:
            return (*_POWER_FIELDS, "beamwidth_deg", "noise_w"), (
                f"the largest SINR eta * p * N_t * c * d_min^-alpha / noise_w {_amount(sinr, '')} and overflows "
                f"float64 (allowed < {MAX_POWER_W:g})"
            )
    return None


def _amount(x: float, unit: str) -> str:
    """``is 1.2e+301 W``, or ``is beyond float64`` where it is not finite."""
    return f"is {x:.3g}{unit}" if np.isfinite(x) else "is beyond float64"


def _strongest_power_w(config: ReqibaConfig) -> float:
    """:func:`~reqiba_sb3.envs.channel.max_omni_power_w`, inf where it does not fit a float."""
    try:
        return float(channel.max_omni_power_w(config))
    except OverflowError:  # an integer bs_antenna_elements too large for a float
        return float("inf")
