"""The memory budget of a scenario configuration, checked by ``ReqibaConfig`` at construction.

Pure arithmetic on the field values (microseconds; no array is allocated). The numeric limits of
the channel (float64 overflow, the observation's power floor, float32 lengths) need the env's
formulas and are checked when the env is built (:mod:`reqiba_sb3.envs.limits`); both report the
field most responsible and its allowed limit through :func:`refuse`.

**Memory.** :func:`episode_memory_bytes` is an upper estimate of the peak memory the environment
allocates for one episode; a config above :data:`MEMORY_BUDGET_BYTES` (2 GiB, ours) is refused.
With T = ``episode_steps``, zeta = ``n_candidates``, xi = ``n_interferers``, n = building cells per
side (area / ``building_pitch_m``) and N = a high quantile of the Poisson BS count
(:func:`bs_count_bound`), the estimate sums

=========================  =====================================  ==================================
array(s)                   elements                               bytes per element
=========================  =====================================  ==================================
per-step BS arrays         T x N (distances, bearings, LoS,       :data:`STEP_BS_BYTES`
                           powers, SINRs, orders, temporaries)
line-of-sight traversal    T x N rays x (n + 3) grid columns      :data:`LOS_COLUMN_BYTES`
candidate illumination     T x zeta x N                           :data:`CANDIDATE_BYTES`
observation arrays         T x zeta x xi (interferer lists)       :data:`OBSERVATION_BYTES`
building grid              n x n                                  :data:`GRID_BYTES`
directional SINR blocks    :data:`SINR_BLOCK_STEPS` steps x N x N :data:`BLOCK_BYTES`
look-ahead (K > 0)         :func:`lookahead_memory_bytes`
=========================  =====================================  ==================================

The coefficients are the measured peaks (``tracemalloc``, the worst case of each term over varied
configs; the measurements: docs/benchmarks.md) with a margin; ``tests/test_config_bounds.py``
checks that the estimate stays above the measured peak of an episode. The line-of-sight term is
the worst case (rays that stay unblocked across the grid).

**Replay buffers.** :func:`check_replay_memory` holds a replay buffer to the same budget.

Each refusal is a :class:`~reqiba_sb3.common.errors.ReqibaValueError` naming the field most responsible
(the one whose change from its default moves the quantity most), its value, and the largest (or
smallest) value of that field allowed with the other fields as given.

This module imports nothing from the package but :mod:`reqiba_sb3.common.checks` and
:mod:`reqiba_sb3.common.errors` (the config imports it).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from reqiba_sb3.common.checks import show_number
from reqiba_sb3.common.errors import ReqibaValueError

#: Peak memory allowed for one episode of the environment (bytes): 2 GiB (ours).
MEMORY_BUDGET_BYTES: int = 2 * 1024**3
#: Bytes per (step, BS) pair: the T x N float64/int64 arrays and their temporaries.
STEP_BS_BYTES = 320
#: Bytes per (step, BS) ray and building column of the line-of-sight traversal.
LOS_COLUMN_BYTES = 128
#: Bytes per (step, candidate, BS) element of the candidate illumination.
CANDIDATE_BYTES = 32
#: Bytes per (step, candidate, interferer) element of the observation arrays.
OBSERVATION_BYTES = 40
#: Bytes per building cell.
GRID_BYTES = 24
#: Bytes per (step, BS, BS) element of a block of the directional SINR (the predicted-SINR
#: candidate rule sorts each block too).
BLOCK_BYTES = 64
#: Steps per block in which the env computes (T, N, N) illuminations (``envs/scenario.py``), so that
#: their memory is bounded by this many steps (ours).
SINR_BLOCK_STEPS = 8
#: Bytes per (window entry, step, BS) of the temporaries of the sector sums (``envs/channel.py``), whose blocks
#: of steps take at most the memory of a directional SINR block (ours; tracemalloc peak of ``SectorWindows.sums``,
#: outputs included: 18-31 bytes per entry over the default, a dense, a 90-degree and a 40 BS/km^2 scenario).
WINDOW_BYTES = 48
#: Standard deviations above the mean of the bound on the Poisson BS count (plus 6 BSs).
_BS_COUNT_SIGMAS = 6.0
#: Bytes per (decision, look-ahead step, BS) of the look-ahead rates and their temporaries (float64 (T, K, N)).
LOOKAHEAD_BYTES = 40
#: Extrapolated points the look-ahead computes together (``envs/lookahead.py``; ours).
LOOKAHEAD_BLOCK_POINTS = 8
_SIZE_FIELDS = (
    "lookahead_steps",
    "episode_steps",
    "bs_density_per_km2",
    "area_m",
    "building_density_per_km2",
    "n_candidates",
    "n_interferers",
)

#: A scenario configuration (``ReqibaConfig``; this module does not import it).
Config = Any


# ---------------------------------------------------------------------- replay buffers
def transition_bytes(stored_space: Any) -> int:
    """Bytes of one transition of an SB3 replay buffer that stores observations of ``stored_space``:
    the observation and the next observation, the action (int64), the reward, the done and the
    timeout flags (float32 each).

    :param stored_space: the space of the stored observations (a ``gymnasium.spaces.Dict`` or Box).
    """
    parts = stored_space.spaces.values() if hasattr(stored_space, "spaces") else [stored_space]
    obs = sum(int(np.prod(s.shape)) * np.dtype(s.dtype).itemsize for s in parts)
    return 2 * obs + 8 + 3 * 4


def check_replay_memory(
    buffer_size: int, per_transition: int, n_envs: int = 1, budget: int = MEMORY_BUDGET_BYTES
) -> None:
    """``ReqibaValueError`` if the replay buffer would exceed ``budget``.

    :param buffer_size: the ``buffer_size`` hyperparameter (transitions over all envs).
    :param per_transition: bytes per stored transition (:func:`transition_bytes`).
    :param n_envs: parallel envs (SB3 keeps ``max(buffer_size // n_envs, 1)`` rows of ``n_envs``).
    :param budget: bytes allowed (default :data:`MEMORY_BUDGET_BYTES`).
    """
    stored = max(buffer_size // n_envs, 1) * n_envs
    total = stored * per_transition
    if total > budget:
        limit = budget // per_transition
        where = " (reqiba_sb3.config.bounds.MEMORY_BUDGET_BYTES)" if budget == MEMORY_BUDGET_BYTES else ""
        raise ReqibaValueError(
            f"hyperparameter buffer_size={buffer_size} is too large: {stored} transitions of {per_transition} bytes "
            f"need {total / 2**30:.3g} GiB, above the {budget / 2**30:g} GiB budget{where}: "
            f"allowed buffer_size <= {limit}"
        )


# ---------------------------------------------------------------------- memory of one episode
def bs_count_bound(config: Config) -> float:
    """High quantile of the BS count: ``mean + 6 sqrt(mean) + 6`` with ``mean = lambda * area_km2``
    (above the 1 - 1e-9 quantile of the Poisson law for every mean >= 1), at least zeta (ours)."""
    mean = config.bs_density_per_km2 * config.area_km2  # float products overflow to inf, never raise
    return max(mean + _BS_COUNT_SIGMAS * math.sqrt(mean) + 6.0, as_float(config.n_candidates))


def building_cells(config: Config) -> float:
    """Building cells per side, area / pitch (not rounded here, so that it never overflows)."""
    return config.area_m / config.building_pitch_m + 0.5


def episode_memory_bytes(config: Config) -> float:
    """Upper estimate of the peak memory of one episode (bytes; see the module docstring).

    :param config: the scenario (a ``ReqibaConfig``).
    """
    steps = as_float(config.episode_steps)
    n_bs = bs_count_bound(config)
    cells = building_cells(config)
    zeta = as_float(config.n_candidates)
    xi = as_float(config.n_interferers)
    return (
        steps * n_bs * (STEP_BS_BYTES + LOS_COLUMN_BYTES * (cells + 3.0))
        + steps * zeta * n_bs * CANDIDATE_BYTES
        + steps * zeta * xi * OBSERVATION_BYTES
        + cells * cells * GRID_BYTES
        + min(steps, SINR_BLOCK_STEPS) * n_bs * n_bs * BLOCK_BYTES
        + lookahead_memory_bytes(config)
    )


def lookahead_memory_bytes(config: Config) -> float:
    """Upper estimate of the look-ahead's memory (bytes, 0 without it; docs/lookahead.md): the
    (T, K, N) rates (:data:`LOOKAHEAD_BYTES` each) and the per-step arrays of one chunk of extrapolated
    points, which ``envs/lookahead.py`` computes like the episode's own T positions, about T at a time
    (T rounded up to whole blocks of :data:`LOOKAHEAD_BLOCK_POINTS`). Its line-of-sight traversal runs
    after the episode's, so only the extra rays of a chunk longer than T add to that term's peak.

    :param config: the scenario (a ``ReqibaConfig``).
    """
    k = as_float(config.lookahead_steps)
    if k <= 0:
        return 0.0
    steps = as_float(config.episode_steps)
    chunk = LOOKAHEAD_BLOCK_POINTS * math.ceil(steps / LOOKAHEAD_BLOCK_POINTS)
    n_bs = bs_count_bound(config)
    cells = building_cells(config)
    return (
        steps * k * n_bs * LOOKAHEAD_BYTES
        + chunk * n_bs * STEP_BS_BYTES
        + (chunk - steps) * n_bs * LOS_COLUMN_BYTES * (cells + 3.0)
    )


def check_memory(config: Config, defaults: Mapping[str, Any]) -> None:
    """``ReqibaValueError`` if :func:`episode_memory_bytes` exceeds :data:`MEMORY_BUDGET_BYTES`.

    :param config: the scenario (its fields validated one by one).
    :param defaults: the default value of every field (to find the field most responsible).
    """
    estimate = episode_memory_bytes(config)
    if estimate <= MEMORY_BUDGET_BYTES:
        return

    def fits(trial: Config) -> bool:
        return episode_memory_bytes(trial) <= MEMORY_BUDGET_BYTES

    # The field whose return to its default shrinks the estimate most.
    culprit = min(_SIZE_FIELDS, key=lambda name: episode_memory_bytes(with_field(config, name, defaults[name])))
    limit = field_limit(config, defaults, culprit, fits)
    raise ReqibaValueError(
        f"{culprit}={show_number(getattr(config, culprit))} is too large: one episode of this config would need "
        f"{_size_text(estimate)} of memory (T={show_number(config.episode_steps)} steps x up to "
        f"{_count(bs_count_bound(config))} BSs, n_candidates={show_number(config.n_candidates)}, "
        f"n_interferers={show_number(config.n_interferers)}, {_count(building_cells(config))} building cells "
        f"per side), above the {MEMORY_BUDGET_BYTES / 2**30:g} GiB budget "
        f"(reqiba_sb3.config.bounds.MEMORY_BUDGET_BYTES): allowed {culprit} {limit} with the other fields as given"
    )


# ---------------------------------------------------------------------- the field responsible
def refuse(
    config: Config,
    defaults: Mapping[str, Any],
    fields: tuple[str, ...],
    ok: Callable[[Config], bool],
    what: str,
) -> None:
    """Raise ``ReqibaValueError`` naming the field of ``fields`` most responsible for ``ok(config)``
    being False (among those changed from their default, the one whose return to its default makes
    it True, else the one changed most), with its allowed limit (:func:`field_limit`).

    :param config: the refused scenario.
    :param defaults: the default value of every field.
    :param fields: the fields the quantity depends on.
    :param ok: the check, evaluated on copies of ``config`` with one field changed.
    :param what: what is wrong, for the message.
    """

    def changed(name: str) -> bool:
        return getattr(config, name) != defaults[name]

    fixes = [f for f in fields if changed(f) and ok(with_field(config, f, defaults[f]))]
    candidates = fixes or [f for f in fields if changed(f)] or list(fields)
    culprit = max(candidates, key=lambda f: abs(_log_ratio(getattr(config, f), defaults[f])))
    limit = field_limit(config, defaults, culprit, ok)
    raise ReqibaValueError(
        f"{culprit}={show_number(getattr(config, culprit))} is out of range for this channel: {what}; allowed "
        f"{culprit} {limit} with the other fields as given"
    )


def field_limit(config: Config, defaults: Mapping[str, Any], name: str, ok: Callable[[Config], bool]) -> str:
    """``"<= x"`` or ``">= x"``: the boundary of ``ok`` for field ``name`` between its default (ok)
    and its value in ``config`` (not ok), by bisection (geometric for positive values).

    :param config: the refused scenario.
    :param defaults: the default value of every field.
    :param name: the field.
    :param ok: the check, evaluated on copies of ``config`` with ``name`` changed.
    """
    value = getattr(config, name)
    good, bad = float(defaults[name]), as_float(value)
    if not ok(with_field(config, name, defaults[name])):
        return f"{'<' if bad > good else '>'} {show_number(value)}, and other fields must change too"
    integer = isinstance(defaults[name], int) and not isinstance(defaults[name], bool)
    geometric = good > 0 and bad > 0
    for _ in range(200):
        mid = math.sqrt(good) * math.sqrt(bad) if geometric else (good + bad) / 2.0
        if integer:
            mid = float(math.floor(mid) if bad > good else math.ceil(mid))
        if mid in (good, bad):
            break
        if ok(with_field(config, name, int(mid) if integer else mid)):
            good = mid
        else:
            bad = mid
    sign = "<=" if as_float(value) > float(defaults[name]) else ">="
    if integer:
        return f"{sign} {show_number(int(good))}"
    shown = _round_toward_default(good, sign)
    return f"{sign} {shown:.4g}" if ok(with_field(config, name, shown)) else f"{sign} {good!r}"


def with_field(config: Config, name: str, value: Any) -> Config:
    """A copy of the frozen ``config`` with one field set, without validation (the trial values of
    :func:`field_limit`, whose derived properties are those of the real config)."""
    trial = copy.copy(config)
    object.__setattr__(trial, name, value)
    return trial


def as_float(x: Any) -> float:
    """A field value as a float; integers too large for a float become +-1e308 (they fail every bound)."""
    try:
        return float(x)
    except OverflowError:
        return 1e308 if x > 0 else -1e308


def _round_toward_default(x: float, sign: str) -> float:
    """``x`` to 4 significant digits, rounded down for an upper limit and up for a lower one."""
    if x == 0 or not math.isfinite(x):
        return x
    scale = 10.0 ** (math.floor(math.log10(abs(x))) - 3)
    return (math.floor(x / scale) if sign == "<=" else math.ceil(x / scale)) * scale


def _log_ratio(value: Any, default: Any) -> float:
    a, b = as_float(value), float(default)
    if a > 0 and b > 0:
        return math.log10(a) - math.log10(b)
    return (a - b) / 10.0  # near_field_loss_db: decibels -> decades


def _size_text(n_bytes: float) -> str:
    if not math.isfinite(n_bytes) or n_bytes >= 1e30:
        return "more than 1e21 GiB"
    return f"about {n_bytes / 2**30:.3g} GiB"


def _count(x: float) -> str:
    return f"{x:.0f}" if x < 1e15 else f"{x:.3g}"
