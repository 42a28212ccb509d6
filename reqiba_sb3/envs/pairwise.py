"""NumPy's pairwise summation along a short axis, as whole-array additions (ours).

``np.sum(x, axis=-1)`` of a C-contiguous array adds each row's K entries with NumPy's pairwise
summation (``pairwise_sum`` in NumPy's ``loops_utils.h.src``): fewer than 8 entries one after the
other from 0; up to 128 entries in 8 running sums (entry i into sum i mod 8, for the largest multiple
of 8 entries), combined as ``((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))``, then the remaining
entries one after the other; more than 128 entries split in two halves (the first a multiple of 8
long) summed alike and added. For many rows of a few dozen entries (the sector windows of every BS at
every step) NumPy runs that loop once per row. :func:`column_sums` makes the same additions in the
same order with one vectorised operation per entry or pair of sums, over all rows at once: the same
results bit for bit (``tests/test_pairwise.py`` compares them with ``np.sum`` for K = 1 ... 300), several
times faster for short rows.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Entries up to which NumPy's pairwise summation runs one block of 8 running sums (``PW_BLOCKSIZE``).
BLOCK = 128


def column_sums(terms: FloatArray) -> FloatArray:
    """``np.sum(terms.T, axis=1)`` for a C-contiguous copy of ``terms.T``: each column of ``terms`` summed
    with NumPy's pairwise summation, bit for bit (the module docstring).

    :param terms: float64 array of shape (K, M): M sums of K terms each, the terms of a sum down a column.
    :return: shape (M,), the sums.
    """
    terms = np.asarray(terms, dtype=np.float64)
    if terms.ndim != 2:
        raise ValueError(f"column_sums: terms must have shape (K, M), got {terms.shape}")
    out = np.empty(terms.shape[1])
    _pairwise(terms, out)
    return out


def _pairwise(a: FloatArray, out: FloatArray) -> None:
    n = a.shape[0]
    if n < 8:
        out[...] = 0.0
        for i in range(n):
            out += a[i]
        return
    if n <= BLOCK:
        r = a[:8].copy()
        stop = n - n % 8
        for i in range(8, stop, 8):
            r += a[i : i + 8]
        np.add(r[0::2], r[1::2], out=r[0::2])  # s0 + s1, s2 + s3, s4 + s5, s6 + s7
        np.add(r[0::4], r[2::4], out=r[0::4])  # (s0 + s1) + (s2 + s3), (s4 + s5) + (s6 + s7)
        np.add(r[0], r[4], out=out)
        for i in range(stop, n):
            out += a[i]
        return
    half = n // 2
    half -= half % 8
    right = np.empty_like(out)
    _pairwise(a[:half], out)
    _pairwise(a[half:], right)
    out += right
