"""Sweep plots in the style of the paper's figures: one line with markers per scheme against the
swept parameter, normalised throughput in one PNG and handover rate in another. A learned scheme's
line is its value over the training seeds (per seed, then the mean over the seeds), with a shaded
band (``fill_between``) between the bounds of its 95% bootstrap interval over training seeds and
episodes (the ``*_ci95_low`` / ``*_ci95_high`` columns); the baselines' lines have no band (their
intervals over episodes are in the CSV).

Rendered with matplotlib's Agg canvas through :class:`matplotlib.figure.Figure` (no pyplot, no
global backend switch, no display needed) and written atomically.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.common.files import atomic_write
from reqiba_sb3.evaluation.schemes import scheme_label
from reqiba_sb3.experiments.sweep.definitions import NORMALISED_METRICS, SweepDefinition

#: Schemes drawn by default: the paper's (learned variants, IPNN, the prior solution, the four
#: heuristics), REQIBA over predicted-SINR candidates and ``ipnn_sinr`` (ours; docs/model.md §11), and two
#: reference bounds; ``random`` and the candidate-set optima only on request.
DEFAULT_PLOT_SCHEMES: tuple[str, ...] = (
    "ddqn_ipnn",
    "ddqn_none",
    "ddqn_raw",
    "ddqn_ipnn_predicted_sinr",
    "ipnn_sinr",
    "ipnn_only",
    "prior_supervised",
    "closest",
    "omni_sinr",
    "mean_distance",
    "angle",
    "genie_greedy",
    "optimum",
)
#: scheme -> (colour, marker, line style); the heuristics use the paper's colours.
STYLES: dict[str, tuple[str, str, str]] = {
    "ddqn_ipnn": ("tab:green", "o", "-"),
    "ddqn_none": ("tab:olive", "v", "-"),
    "ddqn_raw": ("tab:cyan", "^", "-"),
    "ddqn_ipnn_predicted_sinr": ("darkgreen", "o", "-"),
    "ddqn_none_predicted_sinr": ("darkolivegreen", "v", "-"),
    "ddqn_raw_predicted_sinr": ("darkcyan", "^", "-"),
    "ipnn_sinr": ("magenta", "s", "--"),
    "ipnn_only": ("black", "s", "-"),
    "prior_supervised": ("tab:brown", "D", "-"),
    "closest": ("tab:blue", "o", "-"),
    "omni_sinr": ("tab:red", "x", "-"),
    "mean_distance": ("tab:orange", "*", "-"),
    "angle": ("tab:purple", "P", "-"),
    "random": ("tab:pink", ".", ":"),
    "genie_greedy": ("tab:gray", "<", "--"),
    "genie_greedy_predicted_sinr": ("silver", "<", "--"),
    "optimum_candidates": ("tab:gray", ">", "-."),
    "optimum_candidates_predicted_sinr": ("silver", ">", "-."),
    "optimum": ("dimgray", "", "--"),
}
_METRIC_TITLES = {
    "ratio_of_means": "throughput / {ref} (ratio of means)",
    "mean": "throughput / {ref} (mean of ratios)",
    "median": "throughput / {ref} (median of ratios)",
}


def plot_sweep(
    definition: SweepDefinition,
    rows: Sequence[Mapping[str, Any]],
    out_dir: str | os.PathLike[str],
    *,
    metric: str = "ratio_of_means",
    protocol: str = "online",
    schemes: Sequence[str] | None = None,
    dpi: int = 120,
    stem: str | None = None,
    budget: str | None = None,
) -> dict[str, Path]:
    """Write ``<stem>_throughput.png`` and ``<stem>_handovers.png`` (``<stem>_heldout_...`` for the
    held-out protocol).

    :param definition: the sweep (axis label, name).
    :param rows: the sweep's :data:`~reqiba_sb3.experiments.sweep.aggregation.SWEEP_COLUMNS` rows.
    :param out_dir: output directory.
    :param metric: normalised-throughput statistic (key of ``NORMALISED_METRICS``); "ratio_of_means" and
        "mean" shade the learned schemes' 95% CIs, "median" has none.
    :param protocol: "online" (training episodes, the paper's) or "heldout".
    :param schemes: schemes to draw, in legend order (default :data:`DEFAULT_PLOT_SCHEMES` that have rows).
    :param dpi: resolution (dots per inch).
    :param stem: file stem (default: the sweep's name).
    :param budget: the training/evaluation budget, added to the titles.
    :return: {"throughput_png": path, "handovers_png": path}.
    """
    if metric not in NORMALISED_METRICS:
        raise ReqibaValueError(f"metric={metric!r} is unknown: allowed {list(NORMALISED_METRICS)}")
    mine = [r for r in rows if r["protocol"] == protocol]
    if not mine:
        raise ReqibaValueError(f"no rows with protocol={protocol!r} to plot for sweep {definition.name!r}")
    present = list(dict.fromkeys(r["scheme"] for r in mine))
    if schemes is None:
        names = [s for s in DEFAULT_PLOT_SCHEMES if s in present]
    else:
        missing = [s for s in schemes if s not in present]
        if missing:
            raise ReqibaValueError(
                f"plot schemes {missing} have no {protocol} results in this sweep: available {present}"
            )
        names = list(schemes)
    reference = scheme_label(str(mine[0]["reference"]))
    where = "training episodes (online)" if protocol == "online" else "held-out episodes (greedy)"
    column = NORMALISED_METRICS[metric]
    out = Path(out_dir)
    specs = (
        (
            "throughput_png",
            column,
            f"normalised throughput\n({_METRIC_TITLES[metric].format(ref=reference)})",
            column if metric != "median" else None,
            True,
        ),
        ("handovers_png", "handover_rate_per_min_mean", "handover rate (1/min)", "handover_rate_per_min_mean", False),
    )
    prefix = (stem or definition.name) + ("" if protocol == "online" else f"_{protocol}")
    title = f"{definition.name} sweep (paper {definition.figures.split(' (')[0]}), {where}"
    if budget:
        title += f"\n{budget}"
    if any(r.get("training_seeds") is not None for r in mine if r["scheme"] in names):
        title += "\nshaded: 95% bootstrap interval of the learned schemes (training seeds, then episodes)"
    paths = {}
    for kind, col, ylabel, band_col, reference_line in specs:
        fig = _figure(definition, mine, names, col, band_col, ylabel, title, reference_line)
        suffix = "throughput" if kind == "throughput_png" else "handovers"
        paths[kind] = atomic_write(
            out / f"{prefix}_{suffix}.png", functools.partial(fig.savefig, format="png", dpi=dpi)
        )
    return paths


def _figure(
    definition: SweepDefinition,
    rows: Sequence[Mapping[str, Any]],
    names: Sequence[str],
    column: str,
    band_column: str | None,
    ylabel: str,
    title: str,
    reference_line: bool,
) -> Any:
    fig = Figure(figsize=(8.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    for scheme in names:
        pts = sorted((float(r["value"]), r) for r in rows if r["scheme"] == scheme)
        if not pts:
            continue
        x = [v for v, _ in pts]
        y = [float(r[column]) for _, r in pts]
        color, marker, style = STYLES.get(scheme, ("tab:gray", "o", "-"))
        label = scheme_label(scheme)
        ax.plot(x, y, color=color, marker=marker, linestyle=style, label=label)
        learned = all(r.get("training_seeds") is not None for _, r in pts)
        if band_column is not None and learned:
            low = [float(r[f"{band_column}_ci95_low"]) for _, r in pts]
            high = [float(r[f"{band_column}_ci95_high"]) for _, r in pts]
            ax.fill_between(x, low, high, color=color, alpha=0.2, linewidth=0)
    if reference_line:
        ax.axhline(1.0, color="lightgray", linewidth=0.8, zorder=0)
    ax.set_xlabel(definition.label)
    ax.set_ylabel(ylabel)
    fig.suptitle(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    return fig
