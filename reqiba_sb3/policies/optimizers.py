"""Adam whose update runs over a few flat buffers instead of one tensor at a time, bit for bit torch's Adam.

On CPU, torch's ``foreach`` Adam calls its element-wise kernels once per parameter tensor (the foreach ops'
slow path): for the REQIBA Q-network's 10 small tensors that is ~80 kernel calls per gradient step, whose
call overhead dwarfs the arithmetic (docs/benchmarks.md). :class:`FlatAdam` keeps the first and second
moments of every parameter whose size is a multiple of :data:`ALIGNMENT` elements in one flat buffer each
(the optimizer state holds views of them), gathers those parameters and their gradients into two more flat
buffers, runs the very same foreach operations (lerp, mul, addcmul, sqrt, div, add, addcdiv) on the flat
buffers plus the other tensors as they are, and copies the parameters back: ~30 kernel calls instead.

Why it is the same bit for bit: each of those kernels computes every element alone with the same IEEE
operations, by a vectorised loop over whole blocks of 2 vectors and a scalar loop over a tensor's tail.
A parameter whose size is a multiple of :data:`ALIGNMENT` (64 floats: two AVX-512 vectors, twice) has no
tail, and in the flat buffer it starts at a multiple of :data:`ALIGNMENT`, so every one of its elements
goes through the vectorised loop in both layouts; the other tensors are updated on their own, as by torch.
Every flat buffer stays under :data:`SERIAL_ELEMENTS` elements or torch runs on one thread, so no kernel
is split over threads at other boundaries. Anything else (several parameter groups, AMSGrad, weight
decay, ``maximize``, ``capturable``, a tensor learning rate, sparse or non-CPU-float32 tensors, the first
step, which builds the state) takes torch's own ``Adam.step``. tests/test_optimizers.py trains with both
and compares every parameter and moment.

torch wraps every optimizer's ``step`` with its step hooks and a profiler ``record_function``, and opens one in
``zero_grad`` too: a cost at every gradient step even with nothing listening (docs/benchmarks.md).
:class:`FlatAdam` goes through them only when a step hook is registered or torch's profiler runs.

torch also marks ``Optimizer``'s ``add_param_group``, ``zero_grad``, ``state_dict`` and ``load_state_dict``
for ``torch.compile`` to leave alone (``torch._disable_dynamo``) and ``Adam.step`` with graph breaks: marks
that do nothing outside ``torch.compile``, but the first call of each imports ``torch._dynamo`` (with sympy
and torch.fx), seconds per process (docs/benchmarks.md), a large part of a short
``reqiba train`` run. :class:`FlatAdam` calls those methods' undecorated bodies (their ``__wrapped__``; the
grad mode of ``step`` set as its decorator sets it), so building, stepping, saving and loading it imports no
``torch._dynamo``. Under ``torch.compile`` (which nothing here uses) it is therefore not excluded from
tracing. This optimizer is ours.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, cast

import torch
from torch.optim.optimizer import (
    _global_optimizer_post_hooks,
    _global_optimizer_pre_hooks,
    _use_grad_for_differentiable,
)

#: Elements a parameter's size must be a multiple of to live in the flat buffers (see the module docstring).
ALIGNMENT = 64
#: torch's ``at::internal::GRAIN_SIZE``: element-wise kernels on fewer elements never split over threads.
SERIAL_ELEMENTS = 32768


def _observed(optimizer: torch.optim.Optimizer) -> bool:
    """Whether a step hook is registered (on ``optimizer`` or globally) or torch's profiler runs."""
    return bool(
        optimizer._optimizer_step_pre_hooks
        or optimizer._optimizer_step_post_hooks
        or _global_optimizer_pre_hooks
        or _global_optimizer_post_hooks
        or torch._C._autograd._profiler_enabled()
    )


def _probe() -> None:
    """Decorated below to recognise torch's compile-only decorators by their wrappers' code."""


#: Code of the wrappers made by ``torch._disable_dynamo`` and by ``_use_grad_for_differentiable`` (``Adam.step``).
_DISABLE_DYNAMO_CODE = torch._disable_dynamo(_probe).__code__
_USE_GRAD_CODE = _use_grad_for_differentiable(_probe).__code__


def _undecorated(method: Callable[..., Any]) -> Callable[..., Any]:
    """``method``'s body without ``torch._disable_dynamo`` (the module docstring); other methods as they are."""
    code = getattr(method, "__code__", None)
    # torch's decorators wrap with functools.wraps, which sets __wrapped__ (Callable does not declare it)
    return method.__wrapped__ if code is _DISABLE_DYNAMO_CODE else method  # type: ignore[attr-defined]


def _adam_step(optimizer: torch.optim.Adam, closure: Callable[[], float] | None) -> float | None:
    """``torch.optim.Adam.step`` without the step hooks, which the caller's own (hooked) ``step`` has run, and
    without the graph breaks of its grad-mode decorator (the module docstring): the same grad mode, the same body."""
    step = torch.optim.Adam.step
    if getattr(step, "hooked", False):  # torch wraps an optimizer class's step with its hooks once
        step = step.__wrapped__  # type: ignore[attr-defined]  # functools.wraps sets it (Callable does not declare it)
    if getattr(step, "__code__", None) is not _USE_GRAD_CODE:
        return step(optimizer, closure)
    with torch.set_grad_enabled(optimizer.defaults["differentiable"]):
        return step.__wrapped__(optimizer, closure)  # type: ignore[attr-defined]  # as above: functools.wraps


@dataclass
class _FlatLayout:
    """The flat buffers of one parameter group and the parameters they hold."""

    params: list[torch.Tensor]  # every parameter of the group, in order
    ids: tuple[int, ...]  # their ids
    flat: list[torch.Tensor]  # the parameters held in the flat buffers, in their order
    other: list[torch.Tensor]  # the others, updated tensor by tensor
    values: torch.Tensor  # the flat parameters' values (gathered before, copied back after the update)
    grads: torch.Tensor  # their gradients
    exp_avg: torch.Tensor  # their first moments (the state's exp_avg are views of it)
    exp_avg_sq: torch.Tensor  # their second moments (the state's exp_avg_sq are views of it)
    value_views: list[torch.Tensor]  # views of ``values`` shaped as the flat parameters
    state_pointers: tuple[int, ...]  # data pointers of the state's moments when the layout was built


class FlatAdam(torch.optim.Adam):
    """``torch.optim.Adam`` (with ``foreach=True``) whose step runs over flat buffers: the same parameters and
    optimizer state bit for bit, several times fewer kernel calls (the module docstring).

    Its state dict is Adam's (per-parameter ``step``, ``exp_avg``, ``exp_avg_sq``): it saves and loads as
    Adam's; after ``load_state_dict`` the flat buffers are rebuilt from the loaded state.

    :param params: parameters or parameter groups, as for ``torch.optim.Adam``.
    :param kwargs: ``torch.optim.Adam``'s keyword arguments; ``foreach`` defaults to True.
    """

    def __init__(self, params: Iterable[Any], **kwargs: Any) -> None:
        kwargs.setdefault("foreach", True)
        super().__init__(params, **kwargs)
        self._layout: _FlatLayout | None = None

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        self._layout = None

    # torch's methods without their torch.compile marks, whose first call imports torch._dynamo (the module docstring)
    def add_param_group(self, param_group: dict[str, Any]) -> None:
        """torch's ``add_param_group``."""
        _undecorated(torch.optim.Optimizer.add_param_group)(self, param_group)

    def state_dict(self) -> dict[str, Any]:
        """torch's ``state_dict`` (Adam's: it loads into ``torch.optim.Adam`` and back)."""
        return _undecorated(torch.optim.Optimizer.state_dict)(self)

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """torch's ``load_state_dict``; the flat buffers are rebuilt from the loaded state at the next step."""
        _undecorated(torch.optim.Optimizer.load_state_dict)(self, state_dict)

    # torch declares step as two overloads (no closure -> None, a closure -> its float); this is their union
    def step(self, closure: Callable[[], float] | None = None) -> float | None:  # type: ignore[override]
        """One Adam step (torch's, through the flat buffers where that is the same bit for bit), with torch's
        step hooks and profiler record when any hook is registered or a profiler runs."""
        if _observed(self):
            return self._observed_step(closure)
        return self._step(closure)

    # torch's Optimizer wraps an optimizer class's step, once, with its hooks and a profiler record_function
    # (a cost at every call, with nothing listening: docs/benchmarks.md); it leaves a step marked
    # "hooked" alone: this one calls that wrapper only when something listens.
    step.hooked = True  # type: ignore[attr-defined]  # torch's marker on a function object (functions declare none)

    def zero_grad(self, set_to_none: bool = True) -> None:
        """torch's ``zero_grad``; with ``set_to_none`` and nothing listening, without its profiler record."""
        if not set_to_none or _observed(self):
            _undecorated(torch.optim.Optimizer.zero_grad)(self, set_to_none)
            return
        for group in self.param_groups:
            for p in group["params"]:
                p.grad = None

    @torch.no_grad()
    def _step(self, closure: Callable[[], float] | None = None) -> float | None:
        layout = self._flat_layout()
        if layout is None:
            return _adam_step(self, closure)
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        group = self.param_groups[0]
        beta1, beta2 = group["betas"]
        lr, eps = group["lr"], group["eps"]
        # torch's _multi_tensor_adam on [flat buffers] + [the other tensors], operation for operation
        steps = [self.state[p]["step"] for p in layout.params]
        torch._foreach_add_(steps, torch.tensor(1.0), alpha=1.0)
        # p.grad is typed Tensor | None: _flat_layout returns a layout only when every parameter has its grad
        torch.cat([p.grad.reshape(-1) for p in layout.flat], out=layout.grads)  # type: ignore[union-attr]
        torch.cat([p.reshape(-1) for p in layout.flat], out=layout.values)
        values = [layout.values, *layout.other]
        grads = cast(list[torch.Tensor], [layout.grads, *(p.grad for p in layout.other)])  # all set (as above)
        exp_avgs = [layout.exp_avg, *(self.state[p]["exp_avg"] for p in layout.other)]
        exp_avg_sqs = [layout.exp_avg_sq, *(self.state[p]["exp_avg_sq"] for p in layout.other)]
        torch._foreach_lerp_(exp_avgs, grads, 1 - beta1)
        torch._foreach_mul_(exp_avg_sqs, beta2)
        torch._foreach_addcmul_(exp_avg_sqs, grads, grads, 1 - beta2)
        step = steps[0].item()
        step_size = (lr / (1 - beta1**step)) * -1
        bias_correction2_sqrt = (1 - beta2**step) ** 0.5
        denominators = torch._foreach_sqrt(exp_avg_sqs)
        torch._foreach_div_(denominators, bias_correction2_sqrt)
        torch._foreach_add_(denominators, eps)
        torch._foreach_addcdiv_(values, exp_avgs, denominators, step_size)
        torch._foreach_copy_(layout.flat, layout.value_views)
        return loss

    _observed_step = torch.optim.Optimizer.profile_hook_step(_step)

    def _flat_layout(self) -> _FlatLayout | None:
        """The flat buffers for this step, rebuilt when the parameters or the state's tensors changed; None
        when this step must be torch's own (the module docstring)."""
        if len(self.param_groups) != 1:
            return None
        group = self.param_groups[0]
        if (
            group["amsgrad"]
            or group["maximize"]
            or group["weight_decay"] != 0
            or group["capturable"]
            or group["differentiable"]
            or group["fused"]
            or not group["foreach"]
            or isinstance(group["lr"], torch.Tensor)
            or any(isinstance(beta, torch.Tensor) for beta in group["betas"])
        ):
            return None
        params: list[torch.Tensor] = group["params"]
        layout = self._layout
        if (
            layout is not None
            and layout.ids == tuple(map(id, params))
            and self._state_pointers(layout.flat) == layout.state_pointers
        ):
            return layout if all(p.grad is not None for p in params) else None
        self._layout = layout = self._build_layout(params)
        return layout

    def _state_pointers(self, flat: list[torch.Tensor]) -> tuple[int, ...]:
        return tuple(self.state[p][key].data_ptr() for p in flat for key in ("exp_avg", "exp_avg_sq"))

    def _build_layout(self, params: list[torch.Tensor]) -> _FlatLayout | None:
        """Flat buffers holding the current state of the aligned parameters (None: torch's step is used)."""
        for p in params:
            grad, state = p.grad, self.state.get(p, {})
            if grad is None or grad.is_sparse or not {"step", "exp_avg", "exp_avg_sq"} <= set(state):
                return None  # no gradient, or the first step (torch's step builds the state)
            if any(t.device.type != "cpu" or t.dtype != torch.float32 for t in (p, grad, state["exp_avg"])):
                return None
        if len({float(self.state[p]["step"]) for p in params}) != 1:
            return None
        flat = [p for p in params if p.numel() % ALIGNMENT == 0]
        size = sum(p.numel() for p in flat)
        if not flat or (size >= SERIAL_ELEMENTS and torch.get_num_threads() != 1):
            return None
        exp_avg = torch.cat([self.state[p]["exp_avg"].reshape(-1) for p in flat])
        exp_avg_sq = torch.cat([self.state[p]["exp_avg_sq"].reshape(-1) for p in flat])
        values = torch.empty(size)
        views, offset = [], 0
        for p in flat:
            n = p.numel()
            self.state[p]["exp_avg"] = exp_avg[offset : offset + n].view_as(p)
            self.state[p]["exp_avg_sq"] = exp_avg_sq[offset : offset + n].view_as(p)
            views.append(values[offset : offset + n].view_as(p))
            offset += n
        other = [p for p in params if p.numel() % ALIGNMENT != 0]
        return _FlatLayout(
            params=list(params),
            ids=tuple(map(id, params)),
            flat=flat,
            other=other,
            values=values,
            grads=torch.empty(size),
            exp_avg=exp_avg,
            exp_avg_sq=exp_avg_sq,
            value_views=views,
            state_pointers=self._state_pointers(flat),
        )
