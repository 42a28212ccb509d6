"""Torch thread count for small networks.

The networks here are tiny (a few thousand parameters): one thread is fastest and run-to-run
reproducible, and on a shared machine more threads than free cores are much slower
(oversubscription; measured in docs/benchmarks.md).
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
