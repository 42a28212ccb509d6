"""The Appendix report written out: ``sinr_cdf.md`` and its two figures."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

from reqiba_sb3.common.files import write_text_atomic
from reqiba_sb3.common.provenance import provenance_fields, provenance_line
from reqiba_sb3.experiments.appendix.plots import plot_cdfs, plot_coverage
from reqiba_sb3.experiments.appendix.results import AppendixResults, AppendixSettings
from reqiba_sb3.experiments.appendix.text import render

#: Behaviour of the report as the settings hash sees it (bump when its numbers change meaning).
APPENDIX_BEHAVIOUR = {"report": {"format": 1}}


def write_report(
    out_dir: str | Path,
    settings: AppendixSettings,
    results: AppendixResults,
    fading_markdown: str | None = None,
) -> dict[str, Path]:
    """Write ``sinr_cdf.md`` (ending with its provenance line: the settings and the fading section hashed),
    ``sinr_cdf.png`` and ``coverage_vs_height.png`` into ``out_dir``."""
    out = Path(out_dir)
    paths = {
        "cdf_png": plot_cdfs(out / "sinr_cdf.png", settings, results),
        "coverage_png": plot_coverage(out / "coverage_vs_height.png", settings, results),
    }
    hashed = {
        **{f.name: getattr(settings, f.name) for f in dataclasses.fields(settings) if f.name != "base"},
        "base": settings.base.to_dict(),
        "fading_section_sha256": hashlib.sha256((fading_markdown or "").encode()).hexdigest(),
    }
    fields = provenance_fields(hashed, APPENDIX_BEHAVIOUR)
    text = render(settings, results, fading_markdown).rstrip("\n") + "\n\n" + provenance_line(fields) + "\n"
    paths["markdown"] = write_text_atomic(out / "sinr_cdf.md", text)
    return paths
