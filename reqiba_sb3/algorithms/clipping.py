"""Gradient-norm clipping: ``torch.nn.utils.clip_grad_norm_`` without its per-call grouping, the same operations.

torch groups the gradients by device and dtype at every call (Python bookkeeping at every gradient step,
measured in docs/benchmarks.md for the 10 tensors of the REQIBA Q-network), then runs, for the one group of CPU float32
gradients that a DoubleDQN gradient step has: the 2-norm of each gradient (``_foreach_norm``), the 2-norm of
their stack, ``max_norm / (norm + 1e-6)`` clamped at 1, and one ``_foreach_mul_``. :func:`clip_grad_norm`
runs those operations directly when the gradients form that one group, and calls torch's function otherwise
(tests/test_fast_paths.py trains against torch's clipping; ours).
"""

from __future__ import annotations

from collections.abc import Iterable

import torch


@torch.no_grad()
def clip_grad_norm(parameters: Iterable[torch.Tensor], max_norm: float) -> torch.Tensor:
    """``torch.nn.utils.clip_grad_norm_(parameters, max_norm)`` (2-norm): scale the gradients in place so that
    their joint 2-norm is at most ``max_norm``; the same values bit for bit.

    :param parameters: tensors whose ``.grad`` is clipped (those without a gradient are skipped).
    :param max_norm: the largest joint 2-norm of the gradients after clipping.
    :return: the joint 2-norm of the gradients before clipping (a 0-dim tensor).
    """
    parameters = list(parameters)
    grads = [p.grad for p in parameters if p.grad is not None]
    one_group = bool(grads) and all(
        type(g) is torch.Tensor and g.device.type == "cpu" and g.dtype == grads[0].dtype and not g.is_sparse
        for g in grads
    )
    if not one_group:
        return torch.nn.utils.clip_grad_norm_(parameters, max_norm)
    total_norm = torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads, 2.0)), 2.0)
    clip_coef = float(max_norm) / (total_norm + 1e-6)
    torch._foreach_mul_(grads, torch.clamp(clip_coef, max=1.0))
    return total_norm
