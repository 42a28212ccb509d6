"""The Appendix report written out: ``sinr_cdf.md`` and its two figures."""

from __future__ import annotations

from pathlib import Path

from reqiba_sb3.common.files import write_text_atomic
from reqiba_sb3.experiments.appendix.plots import plot_cdfs, plot_coverage
from reqiba_sb3.experiments.appendix.results import AppendixResults, AppendixSettings
from reqiba_sb3.experiments.appendix.text import render


def write_report(
    out_dir: str | Path,
    settings: AppendixSettings,
    results: AppendixResults,
    fading_markdown: str | None = None,
) -> dict[str, Path]:
    """Write ``sinr_cdf.md``, ``sinr_cdf.png`` and ``coverage_vs_height.png`` into ``out_dir``."""
    out = Path(out_dir)
    paths = {
        "cdf_png": plot_cdfs(out / "sinr_cdf.png", settings, results),
        "coverage_png": plot_coverage(out / "coverage_vs_height.png", settings, results),
    }
    paths["markdown"] = write_text_atomic(out / "sinr_cdf.md", render(settings, results, fading_markdown))
    return paths
