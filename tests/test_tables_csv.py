"""CSV cells of NumPy scalars are plain numbers (NumPy 2's repr is ``np.float64(...)``)."""

from __future__ import annotations

import csv
import io

import numpy as np

from reqiba_sb3.evaluation.tables import csv_text


def test_numpy_scalars_are_written_as_numbers() -> None:
    rows = [{"a": np.float64(99.58), "b": np.int64(3), "c": 0.1, "d": None}]
    text = csv_text(rows, ["a", "b", "c", "d"])
    assert "np." not in text
    (row,) = list(csv.DictReader(io.StringIO(text)))
    assert float(row["a"]) == 99.58 and int(row["b"]) == 3 and float(row["c"]) == 0.1 and row["d"] == ""
