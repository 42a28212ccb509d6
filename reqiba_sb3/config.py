"""The scenario configuration: one frozen, validated dataclass (paper Tables I and II).

Units: metres, seconds, watts. Angles are given in degrees only in fields ending in ``_deg``;
the derived properties (``beamwidth_rad``, ...) are in radians, as used inside the code.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from reqiba_sb3.config_bounds import check_memory, check_numbers
from reqiba_sb3.errors import ReqibaValueError

INITIAL_ASSOCIATIONS = ("random", "closest", "strongest")
#: How the zeta candidate slots are chosen at each step (paper Section IV-B; docs/lookahead.md for "lookahead").
CANDIDATE_RULES = ("paper", "predicted_sinr", "lookahead")


@dataclass(frozen=True)
class ReqibaConfig:
    """Scenario of the paper (Section III, Table I) plus the REQIBA sizes of Table II.

    Every field is validated at construction; an invalid value raises ``ValueError`` naming the
    field, the value and the allowed range. So is the whole: a config whose episode would need more
    memory than :data:`~reqiba_sb3.config_bounds.MEMORY_BUDGET_BYTES` (2 GiB, estimated from the
    array sizes), or whose channel numbers overflow float64 or underflow the observation's power
    floor, is refused in microseconds, naming the field most responsible
    (:mod:`reqiba_sb3.config_bounds`).

    :param area_m: side of the square simulation area centred on the origin (m).
    :param carrier_hz: carrier frequency (Hz); informative, the path loss uses ``near_field_loss_db``.
    :param building_density_per_km2: ITU-R P.1410 building density beta (buildings / km^2).
    :param building_coverage: fraction delta of the ground covered by buildings, in (0, 1).
    :param building_height_scale_m: Rayleigh scale kappa of the building heights (m).
    :param uav_speed_mps: UAV horizontal speed (m/s).
    :param alpha_los: path-loss exponent of line-of-sight links.
    :param alpha_nlos: path-loss exponent of non-line-of-sight links.
    :param bs_power_w: base-station transmit power p (W).
    :param near_field_loss_db: near-field path loss c (dB, negative).
    :param bs_antenna_elements: elements N_t of each BS's vertical uniform linear array.
    :param noise_w: noise power sigma^2 (W).
    :param handover_penalty: tau in [0, 1]; the reward of a handover step is tau * log2(1+SINR).
    :param bs_height_m: base-station height gamma_G (m).
    :param bs_density_per_km2: Poisson intensity lambda of the base stations (BS / km^2).
    :param uav_height_m: UAV height gamma (m).
    :param beamwidth_deg: horizontal and vertical beamwidth omega of the UAV antenna (degrees).
    :param episode_steps: decisions T per episode.
    :param step_s: duration of one decision (s).
    :param n_candidates: zeta, candidate BSs per step (even: zeta/2 closest + zeta/2 strongest).
    :param n_interferers: xi, interferers listed per candidate in the observation.
    :param turn_probability: probability per step that the heading turns by +-30 degrees.
    :param fixed_heading: if True the heading is always 0 (the paper authors' set-up), otherwise
        it is drawn uniformly in [0, 2*pi) each episode.
    :param initial_association: association before the first decision: "random" (a random
        candidate of step 0), "closest" or "strongest".
    :param candidate_rule: "paper" (zeta/2 closest + zeta/2 strongest, duplicates kept; the
        paper's) or "predicted_sinr" (the zeta BSs with the highest IPNN-predicted directional
        SINR, no duplicates, the serving BS always keeps a slot; ours) or "lookahead" (the zeta BSs
        with the highest predicted value of a ``lookahead_steps``-step plan that switches to them now,
        no duplicates, the serving BS always keeps a slot; ours, docs/lookahead.md; needs
        ``lookahead_steps >= 1``).
    :param ipnn_weights: IPNN weights file (safetensors) used wherever this scenario needs the
        IPNN (the predicted-SINR candidate rule, the REQIBA extractor); None = the file shipped in
        the package.
    :param lookahead_steps: K, steps of IPNN-predicted rates along the UAV's current velocity in the
        observation (``candidate_lookahead_rate``, ours: docs/lookahead.md); 0: no look-ahead.
    """

    area_m: float = 5000.0
    carrier_hz: float = 2e9
    building_density_per_km2: float = 300.0
    building_coverage: float = 0.5
    building_height_scale_m: float = 20.0
    uav_speed_mps: float = 10.0
    alpha_los: float = 2.1
    alpha_nlos: float = 4.0
    bs_power_w: float = 40.0
    near_field_loss_db: float = -38.4
    bs_antenna_elements: int = 8
    noise_w: float = 8e-13
    handover_penalty: float = 0.5
    bs_height_m: float = 30.0
    bs_density_per_km2: float = 5.0
    uav_height_m: float = 100.0
    beamwidth_deg: float = 45.0
    episode_steps: int = 100
    step_s: float = 1.0
    n_candidates: int = 10
    n_interferers: int = 125
    turn_probability: float = 0.0
    fixed_heading: bool = False
    initial_association: str = "random"
    candidate_rule: str = "paper"
    ipnn_weights: str | None = None
    lookahead_steps: int = 0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            # validated and normalised (ints stored as int, floats as float)
            object.__setattr__(self, f.name, _validate(f.name, getattr(self, f.name)))
        if self.n_candidates % 2:
            raise ValueError(
                f"n_candidates={self.n_candidates!r} is invalid: it must be even "
                "(zeta/2 closest + zeta/2 strongest candidates)"
            )
        if self.candidate_rule == "lookahead" and self.lookahead_steps < 1:
            raise ReqibaValueError(
                f"candidate_rule='lookahead' with lookahead_steps={self.lookahead_steps!r} is invalid: the "
                "look-ahead candidates need lookahead_steps >= 1"
            )
        if self.lookahead_steps > self.episode_steps:
            raise ReqibaValueError(
                f"lookahead_steps={self.lookahead_steps!r} is out of range: allowed 0..episode_steps="
                f"{self.episode_steps} (no step is predicted past the episode's end)"
            )
        defaults = _defaults()
        # First the sizes (arithmetic only), so that the checks below never see absurd numbers.
        check_memory(self.to_dict(), defaults)
        expected_bs = self.bs_density_per_km2 * self.area_km2
        if expected_bs < self.n_candidates:
            raise ValueError(
                f"bs_density_per_km2={self.bs_density_per_km2!r} gives {expected_bs:g} base stations on average in "
                f"area_m={self.area_m!r}: allowed bs_density_per_km2 * area_km2 >= n_candidates={self.n_candidates}"
            )
        half_path = 0.5 * (self.episode_steps - 1) * self.uav_speed_mps * self.step_s
        if half_path > self.area_m / 2:
            raise ValueError(
                f"uav_speed_mps={self.uav_speed_mps!r} with episode_steps={self.episode_steps!r} and "
                f"step_s={self.step_s!r} gives a {2 * half_path:g} m straight path, which does not fit in "
                f"area_m={self.area_m!r}: allowed (episode_steps-1)*uav_speed_mps*step_s <= area_m"
            )
        check_numbers(self.to_dict(), defaults)
        self._check_ipnn_weights()

    def _check_ipnn_weights(self) -> None:
        """The IPNN weights file must be readable (and, when the env uses it for its candidates or
        the look-ahead, trained for this channel); memoised per file, so cheap after the first config."""
        env_uses_ipnn = self.candidate_rule != "paper" or self.lookahead_steps > 0
        if not env_uses_ipnn and self.ipnn_weights is None:
            return  # nothing of this config needs the IPNN (the shipped file is checked by the tests)
        from reqiba_sb3.ipnn.inference import load_numpy_ipnn

        load_numpy_ipnn(self.ipnn_weights, config=self if env_uses_ipnn else None)

    # ------------------------------------------------------------------ derived quantities
    @property
    def beamwidth_rad(self) -> float:
        """Beamwidth omega (rad)."""
        return math.radians(self.beamwidth_deg)

    @property
    def near_field_loss(self) -> float:
        """Near-field path loss c as a linear factor."""
        return 10.0 ** (self.near_field_loss_db / 10.0)

    @property
    def height_difference_m(self) -> float:
        """Delta gamma = uav_height_m - bs_height_m (m)."""
        return self.uav_height_m - self.bs_height_m

    @property
    def area_km2(self) -> float:
        """Simulation area (km^2)."""
        side_km = self.area_m / 1000.0
        return side_km * side_km

    @property
    def max_uav_radius_m(self) -> float:
        """Upper bound of the UAV's horizontal distance from the origin over any episode (m)."""
        length = (self.episode_steps - 1) * self.uav_speed_mps * self.step_s
        return 1.5 * length if self.turn_probability > 0 else 0.5 * length

    @property
    def episode_duration_s(self) -> float:
        """Duration of one episode, T * step_s (s)."""
        return self.episode_steps * self.step_s

    # ------------------------------------------------------------------ constructors / dicts
    @classmethod
    def paper(cls) -> ReqibaConfig:
        """The paper's baseline values (Tables I and II)."""
        return cls()

    def to_dict(self) -> dict[str, Any]:
        """Plain ``dict`` of the fields (YAML/JSON friendly)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ReqibaConfig:
        """Build from a mapping; unknown keys raise ``ValueError`` naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"unknown ReqibaConfig field(s) {unknown}: allowed fields are {sorted(names)}")
        return cls(**dict(values))

    def replace(self, **changes: Any) -> ReqibaConfig:
        """A copy with some fields changed (validated like the constructor)."""
        return ReqibaConfig.from_dict({**self.to_dict(), **changes})


_INF = math.inf
# field: (kind, low, high, low_inclusive, high_inclusive)
_RULES: dict[str, tuple[str, float, float, bool, bool]] = {
    "area_m": ("float", 0.0, _INF, False, False),
    "carrier_hz": ("float", 0.0, _INF, False, False),
    "building_density_per_km2": ("float", 0.0, _INF, False, False),
    "building_coverage": ("float", 0.0, 1.0, False, False),
    "building_height_scale_m": ("float", 0.0, _INF, True, False),
    "uav_speed_mps": ("float", 0.0, _INF, True, False),
    "alpha_los": ("float", 0.0, _INF, False, False),
    "alpha_nlos": ("float", 0.0, _INF, False, False),
    "bs_power_w": ("float", 0.0, _INF, False, False),
    "near_field_loss_db": ("float", -_INF, 0.0, False, True),
    "bs_antenna_elements": ("int", 1, _INF, True, False),
    "noise_w": ("float", 0.0, _INF, False, False),
    "handover_penalty": ("float", 0.0, 1.0, True, True),
    "bs_height_m": ("float", 0.0, _INF, False, False),
    "bs_density_per_km2": ("float", 0.0, _INF, False, False),
    "uav_height_m": ("float", 0.0, _INF, False, False),
    "beamwidth_deg": ("float", 0.0, 90.0, False, True),
    "episode_steps": ("int", 1, _INF, True, False),
    "step_s": ("float", 0.0, _INF, False, False),
    "n_candidates": ("int", 2, _INF, True, False),
    "n_interferers": ("int", 1, _INF, True, False),
    "turn_probability": ("float", 0.0, 1.0, True, True),
    "fixed_heading": ("bool", 0, 0, True, True),
    "initial_association": ("str", 0, 0, True, True),
    "candidate_rule": ("str", 0, 0, True, True),
    "ipnn_weights": ("path", 0, 0, True, True),
    "lookahead_steps": ("int", 0, _INF, True, False),
}
#: Allowed values of the ``"str"`` fields.
FIELD_CHOICES: dict[str, tuple[str, ...]] = {
    "initial_association": INITIAL_ASSOCIATIONS,
    "candidate_rule": CANDIDATE_RULES,
}


@functools.cache
def _defaults() -> dict[str, Any]:
    """The default value of every field."""
    return {f.name: f.default for f in dataclasses.fields(ReqibaConfig)}


def _range_text(low: float, high: float, low_inc: bool, high_inc: bool) -> str:
    left = "[" if low_inc else "("
    right = "]" if high_inc else ")"
    return f"{left}{low:g}, {high:g}{right}"


def _validate(name: str, value: Any) -> Any:
    """Check one field; return it normalised to its kind (raise ``ValueError`` otherwise)."""
    kind, low, high, low_inc, high_inc = _RULES[name]
    if kind == "bool":
        if not isinstance(value, bool | np.bool_):
            raise ValueError(f"{name}={value!r} is invalid: allowed values are True or False")
        return bool(value)
    if kind == "str":
        if value not in FIELD_CHOICES[name]:
            raise ValueError(f"{name}={value!r} is invalid: allowed values are {list(FIELD_CHOICES[name])}")
        return str(value)
    if kind == "path":
        if value is None:
            return None
        if isinstance(value, os.PathLike):
            value = os.fspath(value)
        if not isinstance(value, str) or not value:
            raise ValueError(
                f"{name}={value!r} is invalid: allowed None (the shipped file) or the path of a weights file"
            )
        return value
    allowed = _range_text(low, high, low_inc, high_inc)
    what = "an integer" if kind == "int" else "a number"
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name}={value!r} is invalid: expected {what} in {allowed}")
    if isinstance(value, float | np.floating):
        if math.isnan(value):
            raise ValueError(f"{name}={value!r} is invalid: NaN is not allowed, expected {what} in {allowed}")
        if kind == "int" and not float(value).is_integer():
            raise ValueError(f"{name}={value!r} is invalid: expected an integer in {allowed}")
    shown = _show_number(value)
    # Python compares ints and floats exactly, so huge ints (10**400) are range-checked without overflow.
    ok_low = value >= low if low_inc else value > low
    ok_high = value <= high if high_inc else value < high
    if not (ok_low and ok_high):
        raise ValueError(f"{name}={shown} is out of range: allowed {allowed}")
    if kind == "int":
        return int(value)
    try:
        return float(value)
    except OverflowError:
        raise ValueError(f"{name}={shown} is out of range: too large for a float64 (allowed {allowed})") from None


def _show_number(value: Any) -> str:
    """``repr`` of a value, except ints of more than 16 digits: ``1.00e+400``."""
    if isinstance(value, int | np.integer) and abs(int(value)) >= 10**16:
        digits = str(abs(int(value)))
        return f"{'-' if value < 0 else ''}{digits[0]}.{digits[1:3]}e+{len(digits) - 1}"
    return repr(value)
