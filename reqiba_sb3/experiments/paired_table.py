"""Paired comparison of schemes from ``reqiba evaluate`` outputs (``episodes.csv``), one directory per
scenario, each row by the one summary rule (:func:`~reqiba_sb3.evaluation.statistics.summarise`): each
scheme's throughput, its fraction of the exact optimum and its ratio to a reference scheme (ratios of means
over the episodes both played), its handovers per minute, each with its 95% bootstrap interval over the
episodes (resampled together for the scheme and the reference: a paired interval). Used for the
discount-factor check of REQIBA over predicted-SINR candidates (docs/results/predicted_gamma.md); nothing is
recomputed.

    python -m reqiba_sb3.cli.paired_table DIR [DIR ...] --reference ipnn_sinr [--labels 20 50 ...]
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from reqiba_sb3.common.errors import ReqibaFileError, ReqibaValueError, shorten
from reqiba_sb3.common.file_reading import read_csv
from reqiba_sb3.common.provenance import PROVENANCE_COLUMNS
from reqiba_sb3.evaluation.statistics import CI_NOTE, column_title, summarise
from reqiba_sb3.evaluation.tables import fmt_interval

#: The optimum over all BSs, as ``reqiba evaluate`` stores it beside every episode.
OPTIMUM_COLUMN = "optimum_throughput"


@dataclass(frozen=True)
class PairedRow:
    """One scheme in one scenario.

    :param scheme: the scheme's label in ``episodes.csv``.
    :param episodes: number of episodes (those the scheme and the reference both played).
    :param stats: its :data:`~reqiba_sb3.evaluation.statistics.STAT_COLUMNS`, the reference scheme's
        throughput as the reference (``normalised_throughput_*``: scheme / reference).
    """

    scheme: str
    episodes: int
    stats: dict[str, Any]

    @property
    def fraction_of_optimum(self) -> float:
        """Sum of its throughput / sum of the exact optimum's on the same episodes."""
        return float(self.stats["fraction_of_optimum_ratio_of_means"])

    @property
    def ratio_to_reference(self) -> float:
        """Sum of its throughput / sum of the reference's on the same episodes."""
        return float(self.stats["normalised_throughput_ratio_of_means"])

    @property
    def ratio_ci(self) -> tuple[float, float]:
        """The 95% bootstrap interval of :attr:`ratio_to_reference` (episodes drawn for both schemes at once)."""
        s = self.stats
        return float(s["normalised_throughput_ratio_of_means_ci95_low"]), float(
            s["normalised_throughput_ratio_of_means_ci95_high"]
        )

    @property
    def handovers_per_min(self) -> float:
        """Mean handover rate (1/min)."""
        return float(self.stats["handover_rate_per_min_mean"])


def read_episodes(path: str) -> dict[str, dict[int, dict[str, float]]]:
    """``episodes.csv`` as ``{scheme: {seed: {column: value}}}``.

    :param path: the file written by ``reqiba evaluate``.
    """
    if not os.path.lexists(path):
        raise ReqibaFileError(f"episodes file not found: {path}")
    needed = ("seed", "throughput", "handover_rate_per_min", OPTIMUM_COLUMN)
    try:
        rows = read_csv(path, "episodes file", required=("scheme",), numeric=needed)
    except ReqibaFileError as err:
        raise ReqibaFileError(f"{err} (it is not an episodes.csv of reqiba evaluate)") from None
    if not rows:
        raise ReqibaFileError(f"episodes file {path} has no rows: expected an episodes.csv of reqiba evaluate")
    out: dict[str, dict[int, dict[str, float]]] = {}
    for row in rows:
        seed = row["seed"]
        if not (seed.is_integer() and 0 <= seed < 2**63):
            raise ReqibaFileError(f"episodes file {path}: seed={shorten(seed)} is not a seed (an integer >= 0)")
        values = {k: _number(v, k, path) for k, v in row.items() if k not in ("scheme", "seed", *PROVENANCE_COLUMNS)}
        out.setdefault(row["scheme"], {})[int(seed)] = values
    return out


def _number(value: str | float, column: str, path: str) -> float:
    """A cell of the episodes file as a number (the columns :func:`read_episodes` asks for already are)."""
    if isinstance(value, float):
        return value
    try:
        return float(value)
    except ValueError:
        raise ReqibaFileError(f"episodes file {path}: {column}={shorten(value, 60)} is not a number") from None


def paired_rows(episodes: dict[str, dict[int, dict[str, float]]], reference: str) -> list[PairedRow]:
    """One :class:`PairedRow` per scheme, each paired with ``reference`` on the seeds both played.

    :param episodes: as returned by :func:`read_episodes`.
    :param reference: the scheme every other is compared with.
    """
    if reference not in episodes:
        raise ReqibaValueError(f"reference={reference!r} is not in the episodes: allowed {sorted(episodes)}")
    ref = episodes[reference]
    rows = []
    for scheme, by_seed in episodes.items():
        seeds = sorted(set(by_seed) & set(ref))
        records = [
            {
                "rate": by_seed[s].get("rate", math.nan),
                "handovers": by_seed[s].get("handovers", math.nan),
                "mean_sinr_db": by_seed[s].get("mean_sinr_db", math.nan),
                **by_seed[s],
                "reference_throughput": ref[s]["throughput"],
            }
            for s in seeds
        ]
        rows.append(PairedRow(scheme, len(seeds), summarise([records], reference="reference_throughput")))
    return rows


def markdown(tables: Sequence[tuple[str, list[PairedRow]]], reference: str) -> str:
    """A markdown table, one line per (scenario, scheme), robust statistics first, with the intervals.

    :param tables: (scenario label, its rows).
    :param reference: the reference scheme's label, for the header.
    """
    titles = [
        column_title("throughput_mean"),
        column_title("fraction_of_optimum_ratio_of_means"),
        column_title("handover_rate_per_min_mean"),
        column_title("normalised_throughput_ratio_of_means", reference),
    ]
    lines = [
        "| scenario | scheme | episodes | " + " | ".join(titles) + " |",
        "|---|---|--:|--:|--:|--:|--:|",
    ]
    for label, rows in tables:
        for r in rows:
            cells = [
                fmt_interval(r.stats, "throughput_mean", 1),
                fmt_interval(r.stats, "fraction_of_optimum_ratio_of_means", 3),
                fmt_interval(r.stats, "handover_rate_per_min_mean", 2),
                fmt_interval(r.stats, "normalised_throughput_ratio_of_means", 4),
            ]
            lines.append(f"| {label} | {r.scheme} | {r.episodes} | " + " | ".join(cells) + " |")
    return "\n".join([*lines, "", f"{CI_NOTE}; the interval of / {reference} is paired (the same episode draws)."])
