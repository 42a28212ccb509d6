"""Orders of per-step rows with ties broken by index: ``np.argsort(x, axis=-1, kind="stable")``, faster (ours).

The env sorts rows of about a hundred values many times per reset (BSs by distance, by power, by
bearing, by predicted SINR). NumPy's stable sort of such rows is much slower than its
default sort (introsort; docs/benchmarks.md). A row without ties has a single sorting permutation, which both sorts
find; :func:`stable_argsort` therefore sorts with the faster one and checks the sorted rows for
ties (and for NaN, which equals nothing and would hide them), and sorts again with the stable sort
when it finds any. The result is always the stable sort's.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def stable_argsort(x: ArrayLike) -> NDArray[np.intp]:
    """``np.argsort(x, axis=-1, kind="stable")``: each row's indices in increasing order of value, equal
    values in increasing order of index (NaN last, as NumPy sorts them).

    :param x: a real (float, integer or bool) array of any shape; rows along the last axis.
    :return: int array of the shape of ``x``.
    """
    a = np.asarray(x)
    if a.ndim == 0 or a.shape[-1] < 2:
        return np.argsort(a, axis=-1, kind="stable")
    order = np.argsort(a, axis=-1)
    rows = a.reshape(-1, a.shape[-1])
    ordered = np.take(rows, order.reshape(rows.shape) + rows.shape[1] * np.arange(rows.shape[0])[:, None])
    ties = bool(np.any(ordered[..., 1:] == ordered[..., :-1]))
    if not ties and a.dtype.kind in "fc":
        ties = bool(np.isnan(ordered[..., -1]).any())  # NaNs sort last; NaN == NaN is False
    return np.argsort(a, axis=-1, kind="stable") if ties else order
