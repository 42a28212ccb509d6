"""The paper's sweeps (Sections VI-VII, Figs. 3-15): which :class:`~reqiba_sb3.config.ReqibaConfig` field
each varies over which values, the evaluation protocols and the normalised-throughput statistics a table
or plot shows. Scheme ids and labels: :mod:`reqiba_sb3.evaluation.schemes`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig


@dataclass(frozen=True)
class SweepDefinition:
    """One of the paper's sweeps: a :class:`ReqibaConfig` field varied over a list of values.

    :param name: sweep name on the command line.
    :param field: the ``ReqibaConfig`` field varied.
    :param label: axis label (with units).
    :param values: default values (those of the paper's figure).
    :param paper_range: range the paper tests, (low, high), in the field's units.
    :param figures: the paper's figures it reproduces.
    """

    name: str
    field: str
    label: str
    values: tuple[float, ...]
    paper_range: tuple[float, float]
    figures: str


# fmt: off
#: Sweep name -> definition (paper Sections VI-VII).
SWEEPS: dict[str, SweepDefinition] = {
    d.name: d
    for d in (
        SweepDefinition(
            "height", "uav_height_m", "UAV height γ (m)", (20, 50, 100, 150, 200), (20, 200),
            "Figs. 3-6 (Figs. 3-4: --reference prior_supervised)",
        ),
        SweepDefinition(
            "bs_density", "bs_density_per_km2", "BS density λ (BS/km²)", (1, 2.5, 5, 7.5, 10), (1, 10), "Figs. 7-8"
        ),
        SweepDefinition(
            "building_density", "building_density_per_km2", "building density β (buildings/km²)",
            (100, 300, 500, 750, 1000), (100, 1000), "Figs. 9-10",
        ),
        SweepDefinition(
            "beamwidth", "beamwidth_deg", "UAV beamwidth ω (°)", (30, 45, 60, 75, 90), (30, 90), "Figs. 11-12"
        ),
        SweepDefinition(
            "handover_penalty", "handover_penalty", "handover penalty τ", (0, 0.25, 0.5, 0.75, 1), (0, 1), "Figs. 13-14"
        ),
        SweepDefinition(
            "turn_probability", "turn_probability", "turn probability per step", (0, 0.25, 0.5, 0.75, 1), (0, 1),
            "Fig. 15",
        ),
    )
}
# fmt: on

#: Evaluation protocols: on the training episodes (the paper's) and on held-out seeds (greedy).
PROTOCOLS = ("online", "heldout")
#: Which normalised-throughput column a plot or table shows.
NORMALISED_METRICS: dict[str, str] = {
    "ratio_of_means": "normalised_throughput_ratio_of_means",
    "mean": "normalised_throughput_mean_of_ratios",
    "median": "normalised_throughput_median_of_ratios",
}


def get_sweep(name: str) -> SweepDefinition:
    """The definition of sweep ``name`` (a key of :data:`SWEEPS`)."""
    try:
        return SWEEPS[name]
    except KeyError:
        raise ReqibaValueError(f"sweep={name!r} is unknown: allowed {sorted(SWEEPS)}") from None


def sweep_values(definition: SweepDefinition, values: Sequence[float] | None, base: ReqibaConfig) -> list[float]:
    """The values of a sweep (the definition's by default), each checked by building its config.

    :raises ValueError: naming the sweep, field and value when a value is not a valid config value.
    """
    vals = list(definition.values if values is None else values)
    if not vals:
        raise ReqibaValueError(f"sweep {definition.name!r}: no values given for {definition.field}")
    out = []
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise ReqibaValueError(f"sweep {definition.name!r}: value {v!r} for {definition.field} is not a number")
        try:
            base.replace(**{definition.field: float(v)})
        except ValueError as err:
            raise ReqibaValueError(
                f"sweep {definition.name!r}: value {v!r} is invalid for {definition.field}: {err}"
            ) from None
        out.append(float(v))
    dupes = sorted({v for v in out if out.count(v) > 1})
    if dupes:
        raise ReqibaValueError(f"sweep {definition.name!r}: repeated value(s) {dupes} for {definition.field}")
    return out


def format_value(v: Any) -> str:
    """Short text of a config or sweep value in names and tables: ``true``/``false`` for a bool, a float
    in ``%g`` form when that is exact (``50.0`` -> ``50``) else its ``repr``, anything else ``str``.

    :param v: the value (a JSON scalar, in its field's units).
    """
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        short = format(v, "g")
        return short if float(short) == v else repr(v)
    return str(v)
