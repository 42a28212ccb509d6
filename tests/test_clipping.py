"""clip_grad_norm: torch's clip_grad_norm_ bit for bit, below and above the bound, and its fallbacks."""

from __future__ import annotations

import pytest
import torch as th
from torch import nn

from reqiba_sb3.algorithms.clipping import clip_grad_norm


def params_with_grads(scale: float, dtypes: tuple[th.dtype, ...] = (th.float32,)) -> list[nn.Parameter]:
    gen = th.Generator().manual_seed(int(scale * 10) + len(dtypes))
    shapes = [(128, 32), (128,), (64, 128), (1,), (10, 64), (10,)]
    out = []
    for i, shape in enumerate(shapes):
        p = nn.Parameter(th.zeros(shape, dtype=dtypes[i % len(dtypes)]))
        p.grad = (th.randn(shape, generator=gen) * scale).to(p.dtype)
        out.append(p)
    out.append(nn.Parameter(th.zeros(3)))  # no gradient: skipped by both
    return out


@pytest.mark.parametrize("scale", [1e-4, 0.05, 3.0, 1e4])
@pytest.mark.parametrize("dtypes", [(th.float32,), (th.float32, th.float64)])
def test_clipping_is_torchs_bit_for_bit(scale: float, dtypes: tuple[th.dtype, ...]) -> None:
    ours, theirs = params_with_grads(scale, dtypes), params_with_grads(scale, dtypes)
    norm_ours = clip_grad_norm(ours, 10.0)
    norm_theirs = th.nn.utils.clip_grad_norm_(theirs, 10.0)
    assert norm_ours.dtype == norm_theirs.dtype and th.equal(norm_ours, norm_theirs)
    for a, b in zip(ours, theirs, strict=True):
        assert (a.grad is None and b.grad is None) or a.grad.numpy().tobytes() == b.grad.numpy().tobytes()
    clipped = norm_theirs.item() > 10.0
    assert clipped == (scale >= 3.0)  # both sides of the bound are exercised
