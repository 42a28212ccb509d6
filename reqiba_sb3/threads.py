"""Torch thread count for small networks.

The networks here are tiny (a few thousand parameters): one thread is fastest and run-to-run
reproducible, and on a shared machine more threads can be 10-100x slower (oversubscription).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run the body with ``torch.set_num_threads(n)`` (``None``: leave it alone), then restore it."""
    if n is None:
        yield
        return
    import torch

    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"torch_threads={n!r} is invalid: allowed None or an integer >= 1")
    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
