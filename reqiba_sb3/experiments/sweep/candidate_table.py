"""The candidate-stage table (docs/results/beyond_the_paper.md): for each value of a finished sweep, each scheme's
held-out throughput as a fraction of the exact optimum over all BSs, on the same episodes, by the one
summary rule (:func:`~reqiba_sb3.evaluation.statistics.summarise`).

A scheme is read from the point files of its own candidate rule's scenario (the paper's rule, or
``candidate_rule="predicted_sinr"``: the same worlds; only the candidates, hence the random initial
association, differ) and divided by the optimum scored on those very episodes: per training seed the
ratio of mean throughputs over the held-out episodes, their mean over the seeds, with the 95% bootstrap
interval. Nothing is recomputed.

    python -m reqiba_sb3.cli.candidate_table results/sweeps height --preset fast --eval-episodes 100
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from reqiba_sb3.baselines import BASELINES
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.evaluation.statistics import CI_NOTE, column_title, summarise
from reqiba_sb3.evaluation.tables import fmt_interval
from reqiba_sb3.experiments.sweep.definitions import format_value, get_sweep, sweep_values
from reqiba_sb3.experiments.sweep.points import plan_points
from reqiba_sb3.experiments.sweep.settings import SweepSettings
from reqiba_sb3.experiments.sweep.store import PointStore

PREDICTED = "predicted_sinr"


@dataclass(frozen=True)
class Row:
    """One line of the table: a scheme (id in the point files) scored under a candidate rule.

    :param label: what the table calls it.
    :param candidate_rule: the rule of the scenario it is read from.
    :param scheme: its id in the point files (``ddqn_ipnn_predicted_sinr``, ``ipnn_sinr``, ...).
    """

    label: str
    candidate_rule: str
    scheme: str


#: The rows of docs/results/beyond_the_paper.md.
ROWS: tuple[Row, ...] = (
    Row("REQIBA, paper candidates (the paper's)", "paper", "ddqn_ipnn"),
    Row("REQIBA, predicted-SINR candidates (ours)", PREDICTED, "ddqn_ipnn_predicted_sinr"),
    Row("`ipnn_sinr`: greedy predicted SINR, all BSs (ours)", PREDICTED, "ipnn_sinr"),
    Row("Genie greedy, paper candidates", "paper", "genie_greedy"),
    Row("Genie greedy, predicted-SINR candidates", PREDICTED, "genie_greedy"),
    Row("Optimum over the paper candidates", "paper", "optimum_candidates"),
    Row("Optimum over the predicted-SINR candidates", PREDICTED, "optimum_candidates"),
    Row("Optimum over all BSs", "paper", "optimum"),
)


def held_out_row(store: PointStore, config: ReqibaConfig, settings: SweepSettings, scheme: str) -> dict[str, Any]:
    """The summary (:func:`~reqiba_sb3.evaluation.statistics.summarise`) of ``scheme``'s held-out episodes in the
    finished points of ``config`` (those of its candidate rule), each with the exact optimum scored on that
    episode: per training seed the ratio of means, their mean over the seeds, the two-level 95% interval
    (a baseline: one group, its episodes resampled).

    :raises ValueError: if a point of ``config`` is not finished or the scheme has no held-out records.
    """
    records = []
    for spec in plan_points(config, settings):
        if spec.config["candidate_rule"] != config.candidate_rule:
            continue
        out = store.load(spec)
        if out is None:
            raise ReqibaValueError(f"point {spec.name} is not finished: run the sweep first")
        records += [r for r in out.records if r["protocol"] == "heldout"]
    optimum = {r["episode"]: r["throughput"] for r in records if r["scheme"] == "optimum"}
    mine = [r for r in records if r["scheme"] == scheme]
    if not mine:
        raise ReqibaValueError(f"no held-out records of {scheme!r} in the points of {config.to_dict()}")
    groups: dict[Any, list[dict[str, Any]]] = {}
    for r in sorted(mine, key=lambda r: r["episode"]):
        groups.setdefault(r["train_seed"], []).append({**r, "optimum_throughput": optimum.get(r["episode"], math.nan)})
    learned = scheme not in BASELINES
    return summarise([groups[s] for s in sorted(groups, key=lambda s: -1 if s is None else s)],
                     resample_groups=learned, shared_episodes=True)  # fmt: skip


def candidate_table(
    out_dir: str | os.PathLike[str],
    sweep: str,
    settings: SweepSettings,
    values: Sequence[float] | None = None,
    rows: Sequence[Row] = ROWS,
    ratios: bool = True,
) -> str:
    """The Markdown table: fraction of the exact optimum (ratio of mean held-out throughputs on the same
    episodes) per row and value, the handover rates, and (``ratios``) the throughput of REQIBA over the
    predicted-SINR candidates relative to REQIBA over the paper's and to ``ipnn_sinr``.

    :param out_dir: the sweep's output directory (its ``points`` are read).
    :param sweep: the sweep's name (e.g. ``"height"``).
    :param settings: the settings the sweep ran with (they determine the point files).
    :param values: the swept values (default: the sweep's).
    :param rows: the rows (default :data:`ROWS`).
    :param ratios: add the two ratio lines (they need REQIBA under both rules and ``ipnn_sinr``).
    """
    definition = get_sweep(sweep)
    vals = sweep_values(definition, values, settings.base)
    store = PointStore(out_dir)

    def row(v: float, rule: str, scheme: str) -> dict[str, Any]:
        cfg = settings.base.replace(**{definition.field: v, "candidate_rule": rule})
        return held_out_row(store, cfg, settings, scheme)

    lines = [
        f"{column_title('fraction_of_optimum_ratio_of_means')} per value, then "
        f"{column_title('handover_rate_per_min_mean')}; {CI_NOTE}\n",
        "| scheme | " + " | ".join(format_value(v) for v in vals) + " | handovers / min |",
        "|---|" + "--:|" * len(vals) + "---|",
    ]
    for line in rows:
        stats = [row(v, line.candidate_rule, line.scheme) for v in vals]
        cells = " | ".join(fmt_interval(s, "fraction_of_optimum_ratio_of_means", 3) for s in stats)
        ho = ", ".join(f"{s['handover_rate_per_min_mean']:.1f}" for s in stats)
        lines.append(f"| {line.label} | {cells} | {ho} |")
    if not ratios:
        return "\n".join(lines) + "\n"

    def thr(v: float, rule: str, scheme: str) -> float:
        return float(row(v, rule, scheme)["throughput_mean"])

    learned = "ddqn_ipnn_predicted_sinr"
    paper = [thr(v, PREDICTED, learned) / thr(v, "paper", "ddqn_ipnn") for v in vals]
    greedy = [thr(v, PREDICTED, learned) / thr(v, PREDICTED, "ipnn_sinr") for v in vals]
    lines.append("| throughput: REQIBA predicted / REQIBA paper | " + " | ".join(f"{x:.2f}x" for x in paper) + " | |")
    lines.append("| throughput: REQIBA predicted / `ipnn_sinr` | " + " | ".join(f"{x:.3f}" for x in greedy) + " | |")
    return "\n".join(lines) + "\n"
