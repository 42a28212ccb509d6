"""Result tables: atomic CSV/text writers and a Markdown formatter."""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from reqiba_sb3.common.files import write_text_atomic
from reqiba_sb3.common.text import csv_cell, markdown_cell


def csv_text(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    """CSV text of ``rows`` with the given columns (floats with full precision, missing as empty)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_csv_value(row.get(c)) for c in columns])
    return buf.getvalue()


def write_csv_atomic(path: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> Path:
    """Write ``rows`` as CSV atomically (see :func:`write_text_atomic`)."""
    return write_text_atomic(path, csv_text(rows, columns))


def markdown_table(header: Sequence[str], body: Sequence[Sequence[str]], align_right_from: int = 1) -> str:
    """A GitHub-flavoured Markdown table; columns from ``align_right_from`` on are right-aligned; every cell
    neutralised (:func:`~reqiba_sb3.common.text.markdown_cell`: a ``|`` in a file name stays in its cell)."""
    header = [markdown_cell(str(h)) for h in header]
    body = [[markdown_cell(str(c)) for c in row] for row in body]
    widths = [max(len(str(h)), *(len(str(r[i])) for r in body)) if body else len(str(h)) for i, h in enumerate(header)]

    def line(cells: Sequence[str]) -> str:
        parts = [
            str(c).rjust(w) if i >= align_right_from else str(c).ljust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        ]
        return "| " + " | ".join(parts) + " |"

    rule = (
        "|"
        + "|".join(("-" * (w + 1) + ":") if i >= align_right_from else ("-" * (w + 2)) for i, w in enumerate(widths))
        + "|"
    )
    return "\n".join([line(header), rule, *(line(r) for r in body)]) + "\n"


def fmt(value: float, digits: int = 3) -> str:
    """A number with ``digits`` decimals, or ``-`` for NaN/None."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}"


def fmt_interval(row: Mapping[str, Any], name: str, digits: int = 3) -> str:
    """``value [low, high]`` of statistic ``name`` of a summary row (its ``_ci95_low``/``_ci95_high``
    columns), or just the value when the interval is missing or has no width (a single episode)."""
    value = row[name]
    low, high = row.get(f"{name}_ci95_low"), row.get(f"{name}_ci95_high")
    if low is None or high is None or _missing(low) or _missing(high) or (low == high == value):
        return fmt(value, digits)
    return f"{fmt(value, digits)} [{fmt(low, digits)}, {fmt(high, digits)}]"


def _missing(value: Any) -> bool:
    try:
        return math.isnan(float(value))
    except (TypeError, ValueError):
        return True


def _csv_value(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float):  # NumPy floats too: their repr is "np.float64(...)" since NumPy 2
        return repr(float(value))
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, str):  # a label from a file name: no formula, no control character, UTF-8
        return csv_cell(value)
    return value
