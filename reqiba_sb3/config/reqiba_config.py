"""The scenario configuration: one frozen, validated dataclass (paper Tables I and II).

Units: metres, seconds, watts. Angles are given in degrees only in fields ending in ``_deg``;
the derived properties (``beamwidth_rad``, ...) are in radians, as used inside the code.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config.bounds import check_memory
from reqiba_sb3.config.candidate_rule import CANDIDATE_RULES, CandidateRule
from reqiba_sb3.config.field_rules import Choice, Flag, Number, OptionalPath, positive, rule_of, setting

INITIAL_ASSOCIATIONS = ("random", "closest", "strongest")
#: Fast fading of every link's power (the paper's Appendix): none (the paper's Section III) or Nakagami-m.
FADING_MODELS = ("none", "nakagami")


@dataclass(frozen=True)
class ReqibaConfig:
    """Scenario of the paper (Section III, Table I) plus the REQIBA sizes of Table II.

    A pure value object: it reads no file. Every field is declared once, with its default and the rule
    of what it accepts (:mod:`reqiba_sb3.config.field_rules`), and validated at construction; an invalid
    value raises :class:`~reqiba_sb3.common.errors.ReqibaValueError` (a ``ValueError``) naming the field,
    the value and the allowed range. So is the whole, by arithmetic on the fields: a config whose
    episode would need more memory than :data:`~reqiba_sb3.config.bounds.MEMORY_BUDGET_BYTES`
    (2 GiB, estimated from the array sizes) is refused in microseconds, naming the field most
    responsible (:mod:`reqiba_sb3.config.bounds`).

    What needs the channel's formulas or a file is checked where it is used, when the env is built:
    channel numbers that overflow float64 or underflow the observation's power floor
    (:func:`reqiba_sb3.envs.limits.check_channel_limits`) and the IPNN weights file
    (:func:`reqiba_sb3.ipnn.inference.check_scenario_weights`).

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
        SINR, no duplicates, the serving BS always keeps a slot; ours, docs/model.md §11) or "lookahead"
        (the zeta BSs with the highest predicted value of a ``lookahead_steps``-step plan that switches
        to them now, no duplicates, the serving BS always keeps a slot; ours, docs/lookahead.md; needs
        ``lookahead_steps >= 1``). Given by name or as a ``CandidateRule``; stored as the ``CandidateRule``.
    :param fading: "none" (the paper's Section III: no fast fading; default) or "nakagami": every
        link's power (serving and interferers) at every step times an independent Gamma(m, 1/m)
        gain, the Nakagami-m fading of the paper's Appendix (:mod:`reqiba_sb3.envs.fading`). The
        observations stay fade-free (the UAV cannot see it); the reward is the rate of the faded SINR.
    :param nakagami_m_los: Nakagami shape m of line-of-sight links, > 0 (10: the authors' published code).
    :param nakagami_m_nlos: Nakagami shape m of non-line-of-sight links, > 0 (1, Rayleigh: the authors'
        published code).
    :param ipnn_weights: IPNN weights file (safetensors) used wherever this scenario needs the
        IPNN (the predicted-SINR and look-ahead candidate rules, the look-ahead rates, the REQIBA
        extractor); None = the file shipped in the package.
    :param lookahead_steps: K, steps of IPNN-predicted rates along the UAV's current velocity in the
        observation (``candidate_lookahead_rate``, ours: docs/lookahead.md); 0: no look-ahead.
    """

    area_m: float = setting(5000.0, positive())
    carrier_hz: float = setting(2e9, positive())
    building_density_per_km2: float = setting(300.0, positive())
    building_coverage: float = setting(0.5, Number("float", 0.0, 1.0, False, False))
    building_height_scale_m: float = setting(20.0, Number("float", 0.0))
    uav_speed_mps: float = setting(10.0, Number("float", 0.0))
    alpha_los: float = setting(2.1, positive())
    alpha_nlos: float = setting(4.0, positive())
    bs_power_w: float = setting(40.0, positive())
    near_field_loss_db: float = setting(-38.4, Number("float", -math.inf, 0.0, False, True))
    bs_antenna_elements: int = setting(8, Number("int", 1))
    noise_w: float = setting(8e-13, positive())
    handover_penalty: float = setting(0.5, Number("float", 0.0, 1.0, True, True))
    bs_height_m: float = setting(30.0, positive())
    bs_density_per_km2: float = setting(5.0, positive())
    uav_height_m: float = setting(100.0, positive())
    beamwidth_deg: float = setting(45.0, Number("float", 0.0, 90.0, False, True))
    episode_steps: int = setting(100, Number("int", 1))
    step_s: float = setting(1.0, positive())
    n_candidates: int = setting(10, Number("int", 2))
    n_interferers: int = setting(125, Number("int", 1))
    turn_probability: float = setting(0.0, Number("float", 0.0, 1.0, True, True))
    fixed_heading: bool = setting(False, Flag())
    initial_association: str = setting("random", Choice(INITIAL_ASSOCIATIONS))
    candidate_rule: CandidateRule = setting(CandidateRule.PAPER, Choice(CANDIDATE_RULES, CandidateRule))
    fading: str = setting("none", Choice(FADING_MODELS))
    nakagami_m_los: float = setting(10.0, positive())
    nakagami_m_nlos: float = setting(1.0, positive())
    ipnn_weights: str | None = setting(None, OptionalPath())
    lookahead_steps: int = setting(0, Number("int", 0))

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            # validated and normalised (ints stored as int, floats as float, the candidate rule as its enum)
            object.__setattr__(self, f.name, rule_of(f).check(f.name, getattr(self, f.name)))
        if self.n_candidates % 2:
            raise ReqibaValueError(
                f"n_candidates={self.n_candidates!r} is invalid: it must be even "
                "(zeta/2 closest + zeta/2 strongest candidates)"
            )
        if self.candidate_rule.plans_ahead and self.lookahead_steps < 1:
            raise ReqibaValueError(
                f"candidate_rule='lookahead' with lookahead_steps={self.lookahead_steps!r} is invalid: the "
                "look-ahead candidates need lookahead_steps >= 1"
            )
        if self.lookahead_steps > self.episode_steps:
            raise ReqibaValueError(
                f"lookahead_steps={self.lookahead_steps!r} is out of range: allowed 0..episode_steps="
                f"{self.episode_steps} (no step is predicted past the episode's end)"
            )
        # First the sizes (arithmetic only), so that the checks below never see absurd numbers.
        check_memory(self, field_defaults())
        expected_bs = self.bs_density_per_km2 * self.area_km2
        if expected_bs < self.n_candidates:
            raise ReqibaValueError(
                f"bs_density_per_km2={self.bs_density_per_km2!r} gives {expected_bs:g} base stations on average in "
                f"area_m={self.area_m!r}: allowed bs_density_per_km2 * area_km2 >= n_candidates={self.n_candidates}"
            )
        if round(self.area_m / self.building_pitch_m) < 1:  # the ITU-R P.1410 grid needs one cell per side
            raise ReqibaValueError(
                f"building_density_per_km2={self.building_density_per_km2!r} gives a building pitch of "
                f"{self.building_pitch_m:g} m, so no building cell in area_m={self.area_m!r}: allowed "
                f"building_density_per_km2 > {(500.0 / self.area_m) ** 2:g} (one cell of the building grid per side)"
            )
        half_path = 0.5 * (self.episode_steps - 1) * self.uav_speed_mps * self.step_s
        if half_path > self.area_m / 2:
            raise ReqibaValueError(
                f"uav_speed_mps={self.uav_speed_mps!r} with episode_steps={self.episode_steps!r} and "
                f"step_s={self.step_s!r} gives a {2 * half_path:g} m straight path, which does not fit in "
                f"area_m={self.area_m!r}: allowed (episode_steps-1)*uav_speed_mps*step_s <= area_m"
            )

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
    def building_pitch_m(self) -> float:
        """Pitch P = 1000 / sqrt(beta) of the ITU-R P.1410 building grid (m; docs/model.md §3)."""
        return 1000.0 / math.sqrt(self.building_density_per_km2)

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
        """Plain ``dict`` of the fields (YAML/JSON friendly: the candidate rule as its ``str`` value)."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ReqibaConfig:
        """Build from a mapping; unknown keys raise ``ReqibaValueError`` naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ReqibaValueError(f"unknown ReqibaConfig field(s) {unknown}: allowed fields are {sorted(names)}")
        return cls(**dict(values))

    def replace(self, **changes: Any) -> ReqibaConfig:
        """A copy with some fields changed (validated like the constructor)."""
        return ReqibaConfig.from_dict({**self.to_dict(), **changes})


@functools.cache
def field_defaults() -> dict[str, Any]:
    """The default value of every field (the paper's Tables I and II); do not modify the dict."""
    return {f.name: f.default for f in dataclasses.fields(ReqibaConfig)}


#: Allowed values of the fields that take one of a few names.
FIELD_CHOICES: dict[str, tuple[str, ...]] = {
    f.name: rule.values for f in dataclasses.fields(ReqibaConfig) if isinstance(rule := rule_of(f), Choice)
}


def _plain(value: Any) -> Any:
    """A field's value as a plain Python value (an enum as its value)."""
    return value.value if isinstance(value, Enum) else value
