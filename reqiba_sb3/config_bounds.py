"""Resource and numeric bounds of a scenario configuration, checked by ``ReqibaConfig`` at construction.

Two checks, both pure arithmetic on the field values (microseconds; no array is allocated):

**Memory.** :func:`episode_memory_bytes` is an upper estimate of the peak memory the environment
allocates for one episode; a config above :data:`MEMORY_BUDGET_BYTES` (2 GiB, ours) is refused.
With T = ``episode_steps``, zeta = ``n_candidates``, xi = ``n_interferers``, n = building cells per
side and N = a high quantile of the Poisson BS count (:func:`bs_count_bound`), the estimate sums

=========================  =====================================  ==================================
array(s)                   elements                               bytes per element (measured peak)
=========================  =====================================  ==================================
per-step BS arrays         T x N (distances, bearings, LoS,       :data:`STEP_BS_BYTES` (~270)
                           powers, SINRs, orders, temporaries)
line-of-sight traversal    T x N rays x (n + 3) grid columns      :data:`LOS_COLUMN_BYTES` (<= 105)
candidate illumination     T x zeta x N                           :data:`CANDIDATE_BYTES` (~21)
observation arrays         T x zeta x xi (interferer lists)       :data:`OBSERVATION_BYTES` (~29)
building grid              n x n                                  :data:`GRID_BYTES` (~16)
directional SINR blocks    8 steps x N x N                        :data:`BLOCK_BYTES` (~25)
look-ahead (K > 0)         :func:`lookahead_memory_bytes`
=========================  =====================================  ==================================

The coefficients are the measured peaks (``tracemalloc``, the worst case of each term over varied
configs) with a margin; ``tests/test_config_bounds.py`` checks that the estimate stays above the
measured peak of an episode. The line-of-sight term is the worst case (rays that stay unblocked
across the grid); typical scenarios use ~1 KB per ray.

**Numbers.** The channel must stay inside float64 and the float32 observation: the strongest
possible received power ``p * N_t * c * d_min^-alpha_min`` (``d_min = max(|dgamma|, 1 m)``, the BS
right below the UAV) times the UAV gain eta and N BSs must stay below :data:`MAX_POWER_W`
(1e300 W), and its SINR against the noise too; it must stay above :data:`MIN_POWER_W`
(1e-28 W = -250 dBm, the observation's power floor), else every power underflows to the floor;
distances (up to the area's diagonal plus the UAV's excursion) and the UAV height must fit a
float32 (:data:`MAX_LENGTH_M`).

Each refusal is a ``ValueError`` naming the field most responsible (the one whose change from its
default moves the quantity most), its value, and the largest (or smallest) value of that field
allowed with the other fields as given.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

#: Peak memory allowed for one episode of the environment (bytes): 2 GiB (ours).
MEMORY_BUDGET_BYTES: int = 2 * 1024**3
#: Bytes per (step, BS) pair: the T x N float64/int64 arrays and their temporaries (measured ~270).
STEP_BS_BYTES = 320
#: Bytes per (step, BS) ray and building column of the line-of-sight traversal (measured <= 105).
LOS_COLUMN_BYTES = 128
#: Bytes per (step, candidate, BS) element of the candidate illumination (measured ~21).
CANDIDATE_BYTES = 32
#: Bytes per (step, candidate, interferer) element of the observation arrays (measured ~29).
OBSERVATION_BYTES = 40
#: Bytes per building cell (measured ~16).
GRID_BYTES = 24
#: Bytes per (step, BS, BS) element of an 8-step block of the directional SINR (measured ~25; the
#: predicted-SINR candidate rule sorts each block too).
BLOCK_BYTES = 64
#: Steps per block of the directional SINR of every BS (as ``envs/scenario.py`` computes it).
BLOCK_STEPS = 8
#: Largest channel quantity allowed (W, or linear SINR): far from float64's 1.8e308, sums stay finite.
MAX_POWER_W = 1e300
#: Smallest "strongest received power" allowed (W): -250 dBm, the observation's power floor.
MIN_POWER_W = 1e-28
#: Largest distance or height allowed (m): observations are float32 (max 3.4e38).
MAX_LENGTH_M = 1e38
#: Standard deviations above the mean of the bound on the Poisson BS count (plus 6 BSs).
_BS_COUNT_SIGMAS = 6.0
#: Bytes per (decision, look-ahead step, BS) of the look-ahead rates and their temporaries (float64 (T, K, N)).
LOOKAHEAD_BYTES = 40
_SIZE_FIELDS = (
    "lookahead_steps",
    "episode_steps",
    "bs_density_per_km2",
    "area_m",
    "building_density_per_km2",
    "n_candidates",
    "n_interferers",
)
_DISTANCE_FIELDS = ("area_m", "uav_speed_mps", "step_s", "episode_steps")


# ---------------------------------------------------------------------- replay buffers
def transition_bytes(stored_space: Any) -> int:
    """Bytes of one transition of an SB3 replay buffer that stores observations of ``stored_space``:
    the observation and the next observation, the action (int64), the reward, the done and the
    timeout flags (float32 each).

    :param stored_space: the space of the stored observations (a ``gymnasium.spaces.Dict`` or Box).
    """
    import numpy as np

    parts = stored_space.spaces.values() if hasattr(stored_space, "spaces") else [stored_space]
    obs = sum(int(np.prod(s.shape)) * np.dtype(s.dtype).itemsize for s in parts)
    return 2 * obs + 8 + 3 * 4


def check_replay_memory(
    buffer_size: int, per_transition: int, n_envs: int = 1, budget: int = MEMORY_BUDGET_BYTES
) -> None:
    """``ValueError`` if the replay buffer would exceed ``budget``.

    :param buffer_size: the ``buffer_size`` hyperparameter (transitions over all envs).
    :param per_transition: bytes per stored transition (:func:`transition_bytes`).
    :param n_envs: parallel envs (SB3 keeps ``max(buffer_size // n_envs, 1)`` rows of ``n_envs``).
    :param budget: bytes allowed (default :data:`MEMORY_BUDGET_BYTES`).
    """
    stored = max(buffer_size // n_envs, 1) * n_envs
    total = stored * per_transition
    if total > budget:
        limit = budget // per_transition
        where = " (reqiba_sb3.config_bounds.MEMORY_BUDGET_BYTES)" if budget == MEMORY_BUDGET_BYTES else ""
        raise ValueError(
            f"hyperparameter buffer_size={buffer_size} is too large: {stored} transitions of {per_transition} bytes "
            f"need {total / 2**30:.3g} GiB, above the {budget / 2**30:g} GiB budget{where}: "
            f"allowed buffer_size <= {limit}"
        )


# ---------------------------------------------------------------------- memory
def bs_count_bound(bs_density_per_km2: float, area_m: float, n_candidates: int) -> float:
    """High quantile of the BS count: ``mean + 6 sqrt(mean) + 6`` with ``mean = lambda * area_km2``
    (above the 1 - 1e-9 quantile of the Poisson law for every mean >= 1), at least zeta."""
    side_km = area_m / 1000.0
    mean = bs_density_per_km2 * side_km * side_km  # float products overflow to inf, never raise
    return max(mean + _BS_COUNT_SIGMAS * math.sqrt(mean) + 6.0, float(n_candidates))


def building_cells(building_density_per_km2: float, area_m: float) -> float:
    """Building cells per side n = area / pitch, pitch = 1000 / sqrt(beta) m (not rounded here)."""
    return area_m * math.sqrt(building_density_per_km2) / 1000.0 + 0.5


def episode_memory_bytes(values: Mapping[str, Any]) -> float:
    """Upper estimate of the peak memory of one episode (bytes; see the module docstring).

    :param values: the config's fields (a ``ReqibaConfig`` or its ``to_dict()``).
    """
    v = _get(values)
    steps = _as_float(v["episode_steps"])
    n_bs = bs_count_bound(v["bs_density_per_km2"], v["area_m"], v["n_candidates"])
    cells = building_cells(v["building_density_per_km2"], v["area_m"])
    zeta = _as_float(v["n_candidates"])
    xi = _as_float(v["n_interferers"])
    return (
        steps * n_bs * (STEP_BS_BYTES + LOS_COLUMN_BYTES * (cells + 3.0))
        + steps * zeta * n_bs * CANDIDATE_BYTES
        + steps * zeta * xi * OBSERVATION_BYTES
        + cells * cells * GRID_BYTES
        + min(steps, BLOCK_STEPS) * n_bs * n_bs * BLOCK_BYTES
        + lookahead_memory_bytes(v)
    )


def lookahead_memory_bytes(values: Mapping[str, Any]) -> float:
    """Upper estimate of the look-ahead's memory (bytes, 0 without it): the (T, K, N) rates
    (:data:`LOOKAHEAD_BYTES` each) and the per-step arrays of one chunk of extrapolated points, which
    ``envs/lookahead.py`` computes like the episode's own T positions, about T at a time (T rounded up
    to whole blocks of 8). Its line-of-sight traversal runs after the episode's, so only the extra rays
    of a chunk longer than T add to that term's peak.

    :param values: the config's fields (a ``ReqibaConfig`` or its ``to_dict()``).
    """
    v = _get(values)
    k = _as_float(v.get("lookahead_steps", 0))
    if k <= 0:
        return 0.0
    steps = _as_float(v["episode_steps"])
    chunk = 8.0 * math.ceil(steps / 8.0)
    n_bs = bs_count_bound(v["bs_density_per_km2"], v["area_m"], v["n_candidates"])
    cells = building_cells(v["building_density_per_km2"], v["area_m"])
    return (
        steps * k * n_bs * LOOKAHEAD_BYTES
        + chunk * n_bs * STEP_BS_BYTES
        + (chunk - steps) * n_bs * LOS_COLUMN_BYTES * (cells + 3.0)
    )


def check_memory(values: Mapping[str, Any], defaults: Mapping[str, Any]) -> None:
    """``ValueError`` if :func:`episode_memory_bytes` exceeds :data:`MEMORY_BUDGET_BYTES`.

    :param values: the config's fields.
    :param defaults: the default fields (to find the field most responsible).
    """
    estimate = episode_memory_bytes(values)
    if estimate <= MEMORY_BUDGET_BYTES:
        return

    def fits(changed: Mapping[str, Any]) -> bool:
        return episode_memory_bytes(changed) <= MEMORY_BUDGET_BYTES

    # The field whose return to its default shrinks the estimate most.
    culprit = min(_SIZE_FIELDS, key=lambda name: episode_memory_bytes({**_get(values), name: defaults[name]}))
    limit = _limit(values, defaults, culprit, fits)
    raise ValueError(
        f"{culprit}={_show(values[culprit])} is too large: one episode of this config would need "
        f"{_size_text(estimate)} of memory (T={_show(values['episode_steps'])} steps x up to "
        f"{_count(bs_count_bound(values['bs_density_per_km2'], values['area_m'], values['n_candidates']))} BSs, "
        f"n_candidates={_show(values['n_candidates'])}, n_interferers={_show(values['n_interferers'])}, "
        f"{_count(building_cells(values['building_density_per_km2'], values['area_m']))} building cells per side), "
        f"above the {MEMORY_BUDGET_BYTES / 2**30:g} GiB budget (reqiba_sb3.config_bounds.MEMORY_BUDGET_BYTES): "
        f"allowed {culprit} {limit} with the other fields as given"
    )


# ---------------------------------------------------------------------- numbers
def log10_strongest_power_w(values: Mapping[str, Any]) -> float:
    """log10 of the strongest received power ``p * N_t * c * d_min^-alpha_min`` (W), d_min = max(|dgamma|, 1 m)."""
    v = _get(values)
    d_min = max(abs(v["uav_height_m"] - v["bs_height_m"]), 1.0)
    alpha = min(v["alpha_los"], v["alpha_nlos"])
    return (
        math.log10(v["bs_power_w"])
        + math.log10(_as_float(v["bs_antenna_elements"]))
        + v["near_field_loss_db"] / 10.0
        - alpha * math.log10(d_min)
    )


def log10_uav_gain(values: Mapping[str, Any]) -> float:
    """log10 of the UAV's main-lobe gain eta = 16 pi / omega^2 (omega in rad)."""
    return math.log10(16.0 * math.pi) - 2.0 * math.log10(math.radians(_get(values)["beamwidth_deg"]))


def max_distance_m(values: Mapping[str, Any]) -> float:
    """Largest BS-UAV horizontal distance the observation can hold (m), as the env's space bounds it."""
    v = _get(values)
    length = (_as_float(v["episode_steps"]) - 1.0) * v["uav_speed_mps"] * v["step_s"]
    radius = 1.5 * length if v["turn_probability"] > 0 else 0.5 * length
    half_diagonal = v["area_m"] / math.sqrt(2.0)
    return half_diagonal + max(half_diagonal, radius)


_POWER_FIELDS = (
    "bs_power_w",
    "bs_antenna_elements",
    "near_field_loss_db",
    "alpha_los",
    "alpha_nlos",
    "uav_height_m",
    "bs_height_m",
)


def _log10_power_sum(v: Mapping[str, Any]) -> float:
    """log10 of eta * N * (strongest received power): the largest sum of received powers (W)."""
    n_bs = bs_count_bound(v["bs_density_per_km2"], v["area_m"], v["n_candidates"])
    return log10_uav_gain(v) + log10_strongest_power_w(v) + math.log10(n_bs)


def _log10_sinr(v: Mapping[str, Any]) -> float:
    """log10 of the largest SINR eta * (strongest received power) / noise_w."""
    return log10_uav_gain(v) + log10_strongest_power_w(v) - math.log10(v["noise_w"])


def _number_problem(v: Mapping[str, Any]) -> tuple[tuple[str, ...], str] | None:
    """The first numeric problem of the fields ``v``: (fields involved, what), or None."""
    log_max = math.log10(MAX_POWER_W)
    if max_distance_m(v) > MAX_LENGTH_M:
        return _DISTANCE_FIELDS, (
            f"the largest BS-UAV distance {max_distance_m(v):.3g} m does not fit the float32 observation "
            f"(allowed <= {MAX_LENGTH_M:g} m)"
        )
    if _log10_power_sum(v) >= log_max:
        return (*_POWER_FIELDS, "beamwidth_deg"), (
            f"eta * N * p * N_t * c * d_min^-alpha, the largest sum of received powers, is 1e{_log10_power_sum(v):.1f} "
            f"W and overflows the channel's float64 arithmetic (allowed < {MAX_POWER_W:g} W)"
        )
    strongest = log10_strongest_power_w(v)
    if strongest < math.log10(MIN_POWER_W):
        return _POWER_FIELDS, (
            f"the strongest received power p * N_t * c * d_min^-alpha is 1e{strongest:.1f} W, below the "
            f"observation's floor of {MIN_POWER_W:g} W (-250 dBm): every power would underflow to it"
        )
    if _log10_sinr(v) >= log_max:
        return (*_POWER_FIELDS, "beamwidth_deg", "noise_w"), (
            f"the largest SINR eta * p * N_t * c * d_min^-alpha / noise_w is 1e{_log10_sinr(v):.1f} and overflows "
            f"float64 (allowed < {MAX_POWER_W:g})"
        )
    return None


def check_numbers(values: Mapping[str, Any], defaults: Mapping[str, Any]) -> None:
    """``ValueError`` if a channel quantity overflows float64, underflows to the power floor, or a
    length does not fit the float32 observation (see the module docstring).

    :param values: the config's fields.
    :param defaults: the default fields (to find the field most responsible).
    """
    v = _get(values)
    if v["uav_height_m"] > MAX_LENGTH_M:
        raise ValueError(
            f"uav_height_m={_show(v['uav_height_m'])} is too large: the observation holds it as a float32: "
            f"allowed uav_height_m <= {MAX_LENGTH_M:g}"
        )
    problem = _number_problem(v)
    if problem is not None:
        fields, what = problem
        _refuse(v, defaults, fields, lambda c: _number_problem(c) is None, what)


# ---------------------------------------------------------------------- helpers
def _refuse(
    values: Mapping[str, Any],
    defaults: Mapping[str, Any],
    fields: tuple[str, ...],
    ok: Callable[[Mapping[str, Any]], bool],
    what: str,
) -> None:
    """Raise naming the field of ``fields`` most responsible for ``ok(values)`` being False."""
    changed = [f for f in fields if values[f] != defaults[f] and ok({**_get(values), f: defaults[f]})]
    candidates = changed or [f for f in fields if values[f] != defaults[f]] or list(fields)
    culprit = max(candidates, key=lambda f: abs(_log_ratio(values[f], defaults[f])))
    limit = _limit(values, defaults, culprit, ok)
    raise ValueError(
        f"{culprit}={_show(values[culprit])} is out of range for this channel: {what}; allowed {culprit} "
        f"{limit} with the other fields as given"
    )


def _limit(
    values: Mapping[str, Any], defaults: Mapping[str, Any], name: str, ok: Callable[[Mapping[str, Any]], bool]
) -> str:
    """``"<= x"`` or ``">= x"``: the boundary of ``ok`` for field ``name`` between its default (ok)
    and its current value (not ok), by bisection (geometric for positive values)."""
    good, bad = float(defaults[name]), _as_float(values[name])
    if not ok({**_get(values), name: defaults[name]}):
        return f"{'<' if bad > good else '>'} {_show(values[name])}, and other fields must change too"
    integer = isinstance(defaults[name], int) and not isinstance(defaults[name], bool)
    geometric = good > 0 and bad > 0
    for _ in range(200):
        mid = math.sqrt(good) * math.sqrt(bad) if geometric else (good + bad) / 2.0
        if integer:
            mid = float(math.floor(mid) if bad > good else math.ceil(mid))
        if mid in (good, bad):
            break
        trial = {**_get(values), name: int(mid) if integer else mid}
        if ok(trial):
            good = mid
        else:
            bad = mid
    sign = "<=" if _as_float(values[name]) > float(defaults[name]) else ">="
    if integer:
        return f"{sign} {int(good)}"
    shown = _round_toward_default(good, sign)
    return f"{sign} {shown:.4g}" if ok({**_get(values), name: shown}) else f"{sign} {good!r}"


def _round_toward_default(x: float, sign: str) -> float:
    """``x`` to 4 significant digits, rounded down for an upper limit and up for a lower one."""
    if x == 0 or not math.isfinite(x):
        return x
    scale = 10.0 ** (math.floor(math.log10(abs(x))) - 3)
    return (math.floor(x / scale) if sign == "<=" else math.ceil(x / scale)) * scale


def _log_ratio(value: Any, default: Any) -> float:
    a, b = _as_float(value), float(default)
    if a > 0 and b > 0:
        return math.log10(a) - math.log10(b)
    return (a - b) / 10.0  # near_field_loss_db: decibels -> decades


def _as_float(x: Any) -> float:
    """A field value as a float; integers too large for a float become 1e308 (they fail every bound)."""
    try:
        return float(x)
    except OverflowError:
        return 1e308 if x > 0 else -1e308


def _get(values: Mapping[str, Any]) -> dict[str, Any]:
    if hasattr(values, "to_dict"):
        return values.to_dict()  # type: ignore[no-any-return]
    return dict(values)


def _show(x: Any) -> str:
    """A value for a message: repr of floats and small ints, ``1.00e+400`` for huge ints."""
    if isinstance(x, int) and not isinstance(x, bool) and abs(x) >= 10**16:
        digits = str(abs(x))
        return f"{'-' if x < 0 else ''}{digits[0]}.{digits[1:3]}e+{len(digits) - 1}"
    if isinstance(x, float):
        return f"{x:.4g}" if (x != 0 and (abs(x) >= 1e6 or abs(x) < 1e-3)) else repr(round(x, 6))
    return repr(x)


def _size_text(n_bytes: float) -> str:
    if not math.isfinite(n_bytes) or n_bytes >= 1e30:
        return "more than 1e21 GiB"
    return f"about {n_bytes / 2**30:.3g} GiB"


def _count(x: float) -> str:
    return f"{x:.0f}" if x < 1e15 else f"{x:.3g}"
