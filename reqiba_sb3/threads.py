"""Torch and NumPy (BLAS) thread counts for small networks and small matrices.

The networks here are tiny (a few thousand parameters): one thread is fastest and run-to-run
reproducible, and on a shared machine more threads than free cores are much slower
(oversubscription; measured in docs/benchmarks.md). The env's matrix products are small too
(the NumPy IPNN on ~12 500 links): a second OpenBLAS thread there only spins, ~1.6x the CPU time
of a training run for the same wall time (docs/benchmarks.md), and takes the core of another worker
of a sweep. ``reqiba`` commands and sweep workers therefore run BLAS on one thread
(:func:`limit_blas_threads`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from reqiba_sb3.checks import check_int


@contextlib.contextmanager
def limit_torch_threads(n: int | None) -> Iterator[None]:
    """Run the body with ``torch.set_num_threads(n)`` (``None``: leave it alone), then restore it."""
    if check_int("torch_threads", n, 1, allow_none=True) is None:
        yield
        return
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def limit_blas_threads(n: int = 1) -> bool:
    """Limit the BLAS libraries loaded in this process (NumPy's OpenBLAS, ...) to ``n`` threads, from now
    on (threadpoolctl; nothing computed changes: one thread sums in the same order here).

    :param n: threads, >= 1.
    :return: True when a BLAS library was found and limited.
    """
    check_int("blas_threads", n, 1)
    from threadpoolctl import threadpool_info, threadpool_limits

    threadpool_limits(limits=n, user_api="blas")
    return any(info.get("user_api") == "blas" for info in threadpool_info())
