"""Both normalised-throughput statistics of a claim from a sweep CSV: the ratio of means (RoM,
``normalised_throughput_ratio_of_means``) and the mean of per-episode ratios (MoR,
``normalised_throughput_mean_of_ratios``),
for a scheme and, optionally, its gain over the best of other schemes by each statistic.

The paper does not say which statistic it plots (docs/reproduction/ambiguities.md, A12); the verdict rule
of docs/reproduction.md judges every normalised-throughput claim on both, so both must be quoted::

    python -m reqiba_sb3.cli.claim_metrics docs/results/height.csv --scheme ddqn_ipnn \\
        --versus closest omni_sinr mean_distance angle

prints, per protocol and value, the scheme's RoM and MoR, the best of ``--versus`` by each statistic
and the gain over it (F5-C2: +74.2% RoM, +160% MoR at 100 m online). Both statistics divide by the
same reference on the same episodes, so the gain in RoM is the ratio of mean throughputs; the gain in
MoR is the ratio of the two schemes' MoRs (the CSV holds no per-episode values).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.common.file_reading import read_csv
from reqiba_sb3.evaluation.tables import fmt, markdown_table
from reqiba_sb3.experiments.sweep.definitions import PROTOCOLS

#: Statistic name -> its sweep CSV column.
STATISTICS: dict[str, str] = {
    "RoM": "normalised_throughput_ratio_of_means",
    "MoR": "normalised_throughput_mean_of_ratios",
}


def claim_rows(
    rows: Sequence[Mapping[str, str]], scheme: str, versus: Sequence[str] = (), protocols: Sequence[str] = PROTOCOLS
) -> list[dict[str, Any]]:
    """Per (protocol, value): the scheme's RoM and MoR and, with ``versus``, the best of those schemes by
    each statistic and the scheme's gain over it (a fraction: 0.742 is +74.2%).

    :param rows: rows of a sweep CSV (:data:`~reqiba_sb3.experiments.sweep.aggregation.SWEEP_COLUMNS`, as text).
    :param scheme: the scheme of the claim.
    :param versus: the schemes it is compared with (e.g. the four heuristics).
    :param protocols: the protocols to report.
    """
    cells = {(r["protocol"], float(r["value"]), r["scheme"]): r for r in rows}
    out = []
    for protocol in protocols:
        values = sorted({v for p, v, s in cells if p == protocol and s == scheme})
        for value in values:
            row: dict[str, Any] = {"protocol": protocol, "value": value}
            for name, column in STATISTICS.items():
                mine = float(cells[(protocol, value, scheme)][column])
                row[name] = mine
                if versus:
                    missing = [s for s in versus if (protocol, value, s) not in cells]
                    if missing:
                        raise ReqibaValueError(f"schemes {missing} have no {protocol} row at value {value:g}")
                    best = max(versus, key=lambda s: float(cells[(protocol, value, s)][column]))
                    other = float(cells[(protocol, value, best)][column])
                    row[f"{name} best"] = best
                    row[f"{name} gain"] = mine / other - 1.0
            out.append(row)
    if not out:
        raise ReqibaValueError(f"scheme {scheme!r} has no row in protocols {list(protocols)}")
    return out


def markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The :func:`claim_rows` as a Markdown table (gains in percent)."""
    versus = "RoM best" in rows[0]
    header = ["protocol", "value", "RoM", "MoR"] + (["RoM best", "RoM gain", "MoR best", "MoR gain"] if versus else [])
    body = []
    for r in rows:
        line = [r["protocol"], f"{r['value']:g}", fmt(r["RoM"]), fmt(r["MoR"])]
        if versus:
            line += [r["RoM best"], f"{100 * r['RoM gain']:+.1f}%", r["MoR best"], f"{100 * r['MoR gain']:+.1f}%"]
        body.append(line)
    return markdown_table(header, body, align_right_from=2)


def read_sweep_csv(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The rows of a ``reqiba sweep`` CSV (bounded reader: size, field length, the columns used present, the
    statistics numbers), for :func:`claim_rows`.

    :param path: the sweep's ``<sweep>.csv``.
    :raises ReqibaFileError: one line naming the file, the line and the column.
    """
    return read_csv(path, "sweep CSV", required=("protocol", "scheme"), numeric=("value", *STATISTICS.values()))
