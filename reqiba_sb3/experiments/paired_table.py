"""Paired comparison of schemes from ``reqiba evaluate`` outputs (``episodes.csv``), one directory per
scenario: each scheme's mean throughput as a fraction of the exact optimum's on the same episodes, its
ratio to a reference scheme with the 95% CI of the paired per-episode difference, and its handovers per
minute. Used for the discount-factor check of REQIBA over predicted-SINR candidates
(docs/results/predicted_gamma.md); nothing is recomputed.

    python -m reqiba_sb3.cli.paired_table DIR [DIR ...] --reference ipnn_sinr [--labels 20 50 ...]
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from reqiba_sb3.common.errors import ReqibaFileError, ReqibaValueError
from reqiba_sb3.evaluation.statistics import mean_ci

#: The optimum over all BSs, as ``reqiba evaluate`` stores it beside every episode.
OPTIMUM_COLUMN = "optimum_throughput"


@dataclass(frozen=True)
class PairedRow:
    """One scheme in one scenario.

    :param scheme: the scheme's label in ``episodes.csv``.
    :param episodes: number of episodes.
    :param fraction_of_optimum: mean throughput / mean exact-optimum throughput on the same episodes.
    :param ratio_to_reference: mean throughput / the reference scheme's mean throughput.
    :param difference_ci: (low, high) of the 95% CI of the mean paired difference (scheme - reference),
        as a fraction of the reference's mean throughput.
    :param handovers_per_min: mean handover rate (1/min).
    """

    scheme: str
    episodes: int
    fraction_of_optimum: float
    ratio_to_reference: float
    difference_ci: tuple[float, float]
    handovers_per_min: float


def read_episodes(path: str) -> dict[str, dict[int, dict[str, float]]]:
    """``episodes.csv`` as ``{scheme: {seed: {column: value}}}``.

    :param path: the file written by ``reqiba evaluate``.
    """
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except FileNotFoundError:
        raise ReqibaFileError(f"episodes file not found: {path}") from None
    needed = {"scheme", "seed", "throughput", "handover_rate_per_min", OPTIMUM_COLUMN}
    if not rows or not needed <= set(rows[0]):
        raise ReqibaFileError(f"{path} is not an episodes.csv of reqiba evaluate: needs columns {sorted(needed)}")
    out: dict[str, dict[int, dict[str, float]]] = {}
    for row in rows:
        values = {k: float(v) for k, v in row.items() if k not in ("scheme", "seed")}
        out.setdefault(row["scheme"], {})[int(row["seed"])] = values
    return out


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
        x = np.array([by_seed[s]["throughput"] for s in seeds])
        y = np.array([ref[s]["throughput"] for s in seeds])
        optimum = np.array([by_seed[s][OPTIMUM_COLUMN] for s in seeds])
        diff, half = mean_ci(x - y)
        scale = float(np.mean(y))
        low, high = (diff - half) / scale, (diff + half) / scale
        if math.isnan(half):  # a scheme compared with itself, or a single episode
            low = high = diff / scale
        rows.append(
            PairedRow(
                scheme=scheme,
                episodes=len(seeds),
                fraction_of_optimum=float(np.mean(x) / np.mean(optimum)),
                ratio_to_reference=float(np.mean(x) / scale),
                difference_ci=(low, high),
                handovers_per_min=float(np.mean([by_seed[s]["handover_rate_per_min"] for s in seeds])),
            )
        )
    return rows


def markdown(tables: Sequence[tuple[str, list[PairedRow]]], reference: str) -> str:
    """A markdown table, one line per (scenario, scheme).

    :param tables: (scenario label, its rows).
    :param reference: the reference scheme's label, for the header.
    """
    lines = [
        f"| scenario | scheme | episodes | fraction of optimum | / {reference} | paired 95% CI | handovers/min |",
        "|---|---|--:|--:|--:|--:|--:|",
    ]
    for label, rows in tables:
        for r in rows:
            ci = f"[{100 * r.difference_ci[0]:+.2f}%, {100 * r.difference_ci[1]:+.2f}%]"
            lines.append(
                f"| {label} | {r.scheme} | {r.episodes} | {r.fraction_of_optimum:.3f} | "
                f"{r.ratio_to_reference:.4f} | {ci} | {r.handovers_per_min:.2f} |"
            )
    return "\n".join(lines)
