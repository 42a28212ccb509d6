"""One BLAS thread for the env's IPNN evaluations, whatever the process has set (ours).

The env evaluates the NumPy IPNN (:mod:`reqiba_sb3.ipnn.inference`) on a few thousand links at a time:
matrix products far too small for a second OpenBLAS thread to pay. In a process that has not limited
its BLAS (a plain ``gymnasium.make("Reqiba-v0")``; ``reqiba`` commands and sweep workers run BLAS on
one thread, :mod:`reqiba_sb3.common.process`), OpenBLAS starts its threads on those products and they
spin after each one, so that on a busy machine the whole reset runs several times slower
(docs/lookahead.md, "Speed"). And its threaded matrix-vector product splits the rows at a place
that changes the last bits of a few rows of large batches (e.g. 14 404 rows: T x N links), so the
values would depend on the process's thread count. :func:`one_blas_thread` runs a block of code with
NumPy's BLAS on one thread, then restores the process's setting: the env computes the same values,
those of a ``reqiba`` command, in every process.
"""

from __future__ import annotations

import contextlib
import functools
import threading
from collections.abc import Iterator
from typing import Any

from threadpoolctl import ThreadpoolController

_LOCK = threading.Lock()
#: [number of blocks inside one_blas_thread, the limiter that restores the process's setting]
_STATE: list[Any] = [0, None]


@functools.cache
def _blas_controller() -> Any:
    """threadpoolctl's view of the BLAS libraries loaded in this process (NumPy's is loaded by now)."""
    return ThreadpoolController().select(user_api="blas")


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the body with the loaded BLAS libraries on one thread, then restore their thread counts.

    Nested and concurrent uses (envs in several Python threads) share one limit, restored when the last
    one ends; BLAS calls of other threads in the meantime also run on one thread (slower, never different).
    """
    with _LOCK:
        if _STATE[0] == 0:
            _STATE[1] = _blas_controller().limit(limits=1)
        _STATE[0] += 1
    try:
        yield
    finally:
        with _LOCK:
            _STATE[0] -= 1
            if _STATE[0] == 0:
                limiter, _STATE[1] = _STATE[1], None
                limiter.restore_original_limits()
