"""The two figures of ``reqiba appendix``: SINR CDFs at three heights, closest-BS coverage against height.

Rendered with matplotlib's Agg canvas through :class:`matplotlib.figure.Figure` (no pyplot) and
written atomically, as the sweep plots.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from reqiba_sb3.common.files import atomic_write

if TYPE_CHECKING:
    from reqiba_sb3.experiments.appendix.results import AppendixResults, AppendixSettings

#: (serving distance index, LoS) -> colour
_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def plot_cdfs(path: Path, settings: AppendixSettings, results: AppendixResults, dpi: int = 120) -> Path:
    """One panel per height: analytic CDFs (lines), Monte Carlo (markers), the env's links (dashed) and
    the analytic CDF averaged over those links' distances (dotted)."""
    heights = settings.heights_m
    fig = Figure(figsize=(4.2 * len(heights), 4.2), layout="constrained")
    axes = fig.subplots(1, len(heights), sharey=True, squeeze=False)[0]
    y = np.asarray(settings.thresholds_db)
    every = slice(None, None, 3)
    for ax, height in zip(axes, heights, strict=True):
        k = 0
        for r_s in settings.distances_m:
            for los in (True, False):
                curve = results.curves[height, r_s, los]
                colour = _COLOURS[k % len(_COLOURS)]
                k += 1
                name = f"{r_s:g} m {'LoS' if los else 'NLoS'}"
                ax.plot(y, curve["analytic"], color=colour, label=f"{name}: analytic")
                ax.plot(y[every], curve["monte_carlo"][every], "o", color=colour, markersize=3.5, fillstyle="none")
                if "env" in curve:
                    ax.plot(y, curve["env"], "--", color=colour, linewidth=1.0)
                    ax.plot(y, curve["band"], ":", color=colour, linewidth=1.2)
        ax.set_title(f"UAV height {height:g} m", fontsize=10)
        ax.set_xlabel("SINR threshold y (dB)")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("P(SINR < y)")
    axes[-1].plot([], [], "ko", fillstyle="none", markersize=3.5, label="Monte Carlo (markers)")
    axes[-1].plot([], [], "k--", linewidth=1.0, label="env's links (dashed)")
    axes[-1].plot([], [], "k:", linewidth=1.2, label="analytic at the env links' distances")
    axes[-1].legend(loc="lower right", fontsize=7)
    fig.suptitle("Appendix: CDF of the instantaneous directional SINR, Nakagami m = 10 (LoS), 1 (NLoS)", fontsize=10)
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))


def plot_coverage(path: Path, settings: AppendixSettings, results: AppendixResults, dpi: int = 120) -> Path:
    """Closest-BS coverage probability against height: analytic (lines) and the env (markers)."""
    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    ax = fig.add_subplot()
    heights = [r["height"] for r in results.coverage_rows]
    for k, y in enumerate(settings.coverage_thresholds_db):
        colour = _COLOURS[k % len(_COLOURS)]
        ax.plot(heights, [r["analytic"][k] for r in results.coverage_rows], color=colour, label=f"analytic, {y:g} dB")
        ax.plot(heights, [r["env"][k] for r in results.coverage_rows], "s--", color=colour, markersize=4,
                linewidth=0.8, label=f"env (its grid), {y:g} dB")  # fmt: skip
    ax.set_xlabel("UAV height (m)")
    ax.set_ylabel("P(SINR >= y), closest BS")
    ax.set_ylim(0.0, 1.0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Closest-BS coverage with Nakagami fading (m = 10 LoS, 1 NLoS)", fontsize=10)
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))
