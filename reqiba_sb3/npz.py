"""Reading ``.npz`` files of plain arrays, the one reader of the datasets a user may hand us.

:func:`read_npz` loads with ``allow_pickle=False`` (nothing a file holds can run code) and turns
every failure into a :class:`~reqiba_sb3.errors.ReqibaFileError` naming the file: a missing array,
pickled data (refused, never loaded), a truncated or foreign file. The callers (the IPNN dataset,
the prior-classifier dataset) check what the arrays must hold.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from reqiba_sb3.errors import ReqibaFileError


def read_npz(path: Path, names: Sequence[str], what: str, written_by: str) -> dict[str, np.ndarray]:
    """The arrays ``names`` of the ``.npz`` file ``path``.

    :param path: the file (it must exist: each caller reports a missing file its own way).
    :param names: the arrays to read.
    :param what: the kind of file, for messages (e.g. ``"IPNN dataset file"``).
    :param written_by: the command that writes such files, for messages (e.g. ``"reqiba ipnn-dataset"``).
    :raises ReqibaFileError: ``<what> '<path>' lacks the array '<name>'``, or ``... is unreadable (not
        a readable .npz...)``: pickled data (never loaded), a truncated file or another format.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: np.asarray(data[name]) for name in names}
    except KeyError as err:
        raise ReqibaFileError(
            f"{what} '{path}' lacks the array {err}: allowed a file written by `{written_by}`"
        ) from None
    except Exception as err:  # zipfile and numpy format errors of a damaged or foreign file
        if "allow_pickle" in str(err):  # numpy's hint would be to unpickle: never
            raise ReqibaFileError(
                f"{what} '{path}' is unreadable (not a readable .npz): not a file of plain arrays (pickled data "
                f"is never loaded): allowed a file written by `{written_by}`"
            ) from None
        raise ReqibaFileError(f"{what} '{path}' is unreadable (truncated, or not a readable .npz): {err}") from None
