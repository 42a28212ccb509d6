"""The process: what every ``reqiba`` process sets up before it works (:func:`set_up_process`), glibc's
allocator settings (:func:`tune_allocator`) and the thread counts of torch and BLAS (ours).

:func:`set_up_process` runs first in the ``reqiba`` command (:mod:`reqiba_sb3.cli.main`), in the sweeps'
worker processes (:mod:`reqiba_sb3.experiments.sweep.backends`) and in the rl-zoo entry point
(:mod:`reqiba_sb3.zoo`): glibc's allocator tuned and NumPy's BLAS on one thread. Both are process-wide and
change nothing computed, only its speed (docs/benchmarks.md); importing the package does neither. A program
of your own that builds ``Reqiba-v0`` may call it once for the same.

Threads: the networks here are tiny (a few thousand parameters): one thread is fastest and run-to-run
reproducible, and on a shared machine more threads than free cores are much slower (oversubscription). The
env's matrix products are small too (the NumPy IPNN on ~12 500 links): a second OpenBLAS thread there only
spins and takes the core of another worker of a sweep.

Allocator: an env reset builds a new world with many NumPy temporaries of 0.1-10 MB (the line-of-sight
traversal, the (T, zeta, N) candidate arrays). With glibc's defaults, blocks above the mmap threshold (128 KB
at first) are mapped and unmapped per allocation, and freed memory at the top of the heap is given back to the
system above 128 KB: every reset then touches fresh pages. :func:`tune_allocator` keeps such blocks in the heap
(mmap threshold 32 MiB, the most glibc's own dynamic threshold reaches on 64-bit systems) and keeps up to
256 MiB of freed memory for reuse. Nothing computed changes: only where the arrays live. Without ``reqiba``,
``GLIBC_TUNABLES=glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=268435456`` does the same.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import sys
from collections.abc import Iterator

from threadpoolctl import threadpool_info, threadpool_limits

from reqiba_sb3.common.checks import check_int

#: ``mallopt`` parameters (glibc's ``malloc.h``)
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
#: Blocks below this many bytes come from the heap (32 MiB: glibc's dynamic threshold's maximum on 64-bit systems).
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024
#: Freed heap memory kept for reuse before it is returned to the system (bytes).
TRIM_THRESHOLD_BYTES = 256 * 1024 * 1024


def tune_allocator(
    mmap_threshold_bytes: int = MMAP_THRESHOLD_BYTES, trim_threshold_bytes: int = TRIM_THRESHOLD_BYTES
) -> bool:
    """Set glibc's mmap and trim thresholds for this process (see the module docstring).

    :param mmap_threshold_bytes: allocations of at least this size are mapped on their own.
    :param trim_threshold_bytes: free memory at the top of the heap kept before trimming.
    :return: True when both were set (Linux with glibc), False where there is no ``mallopt``
        (another C library or system) or it refused a value; nothing is changed then.
    """
    if not sys.platform.startswith("linux"):
        return False
    name = ctypes.util.find_library("c") or "libc.so.6"
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, mmap_threshold_bytes)) and bool(
        mallopt(M_TRIM_THRESHOLD, trim_threshold_bytes)
    )


@contextlib.contextmanager
def limit_torch_threads(n: int | None) -> Iterator[None]:
    """Run the body with ``torch.set_num_threads(n)`` (``None``: leave it alone), then restore it."""
    n = check_int("torch_threads", n, 1, allow_none=True)
    if n is None:
        yield
        return
    # Imported where used: torch, which importing this module must not (the torch-free import).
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
    threadpool_limits(limits=n, user_api="blas")
    return any(info.get("user_api") == "blas" for info in threadpool_info())


def set_up_process() -> dict[str, bool]:
    """Tune glibc's allocator and run BLAS on one thread, for the whole process.

    :return: ``{"allocator_tuned": ..., "one_blas_thread": ...}``, whether each took effect (False where
        there is no glibc ``mallopt`` or no BLAS library was found).
    """
    return {"allocator_tuned": tune_allocator(), "one_blas_thread": limit_blas_threads(1)}
