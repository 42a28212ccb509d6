"""glibc ``malloc`` settings for the env's short-lived arrays (ours; measured in docs/benchmarks.md).

An env reset builds a new world with many NumPy temporaries of 0.1-10 MB (the line-of-sight
traversal, the (T, zeta, N) candidate arrays). With glibc's defaults, blocks above the mmap
threshold (128 KB at first) are mapped and unmapped per allocation, and freed memory at the top of
the heap is given back to the system above 128 KB: every reset then touches fresh pages, and the
page faults cost as much as a good part of the arithmetic. :func:`tune_allocator` keeps such blocks
in the heap (mmap threshold 32 MiB, the most glibc's own dynamic threshold reaches on 64-bit
systems) and keeps up to 256 MiB of freed memory for reuse. Nothing computed changes: only where
the arrays live.

``reqiba`` commands and their sweep workers call it at start; a program of your own that builds
``Reqiba-v0`` may call it once (it affects the whole process) or set
``GLIBC_TUNABLES=glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=268435456``.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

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
