"""How many bytes a policy takes, measured before it is allocated: the policy is built on torch's meta device.

A model file's JSON, a settings file or ``train(policy_kwargs=...)`` gives the layer widths of the
Q-networks and of the IPNN, the features extractor (``ReqibaExtractor``, SB3's ``FlattenExtractor`` or
``CombinedExtractor``) and the head (``architecture``); a crafted or mistyped value may describe
gigabytes (``net_arch: [16000, 16000]`` is 2 GB of float32 weights, a ``FlattenExtractor`` on the
interferer lists of a large scenario 30 GB). :func:`policy_bytes` does not estimate from the settings:
it builds the very policy class with the very keyword arguments on the ``meta`` device (tensors with
shapes and dtypes but no storage: microseconds, no memory) and sums the bytes of its parameters and
buffers (the online and the target network, each with its IPNN). So no extractor, head or option
can escape the count. The optimizer is replaced by SGD for that build (it allocates nothing on
construction; the optimizer settings are checked on their own, :func:`check_optimizer`).

:func:`check_policy_size` refuses settings whose policy exceeds a budget (the memory budget every
config is held to, :data:`reqiba_sb3.config.bounds.MEMORY_BUDGET_BYTES`, and for a model file the
bytes of tensors it holds). Training holds gradients and the optimizer's moments too:
:data:`TRAINING_COPIES` copies of the networks must fit. Ours, like the limits of
:mod:`reqiba_sb3.model_files`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from typing import Any

from reqiba_sb3.common.errors import ReqibaError, ReqibaFileError, ReqibaValueError, cut

__all__ = [
    "TRAINING_COPIES",
    "check_optimizer",
    "check_policy_size",
    "meta_policy",
    "module_bytes",
    "policy_bytes",
]

#: Copies of the policy's bytes that training holds: the networks, the gradients and Adam's two moments.
TRAINING_COPIES = 4
#: Exceptions torch and the policy constructors raise on settings they cannot build.
_BUILD_ERRORS = (TypeError, ValueError, AssertionError, RuntimeError, NotImplementedError, KeyError, IndexError)


def meta_policy(policy_class: type, observation_space: Any, action_space: Any, policy_kwargs: Mapping[str, Any]) -> Any:
    """``policy_class(observation_space, action_space, ..., **policy_kwargs)`` built on the meta device: its
    parameters and buffers have shapes and dtypes but no storage (nothing is allocated for them).

    :param policy_class: the policy class to build (an SB3 ``BasePolicy`` subclass).
    :param observation_space: the env's observation space.
    :param action_space: the env's action space.
    :param policy_kwargs: checked keyword arguments (classes already decoded).
    :raises ReqibaValueError: the constructors refuse the settings (one line: the constructor's message).
    """
    # Imported where used: torch, which importing this module must not (the torch-free import).
    import torch as th

    kwargs = {**policy_kwargs, "optimizer_class": _NoOptimizer}  # no torch optimizer (it imports torch._dynamo)
    kwargs.pop("optimizer_kwargs", None)
    meta = type(f"Meta{policy_class.__name__}", (policy_class,), {"device": property(lambda self: th.device("meta"))})
    try:
        with warnings.catch_warnings(), th.device("meta"):
            warnings.simplefilter("ignore")  # "copying from a non-meta parameter ... is a no-op"
            return meta(observation_space, action_space, _constant, **kwargs)
    except ReqibaError:
        raise  # the project's own check (e.g. IPNN weights of another channel) says it best
    except _BUILD_ERRORS as err:
        raise ReqibaValueError(
            f"the settings do not build a model: {type(err).__name__}: {cut(str(err), 150)}"
        ) from None


def policy_bytes(
    policy_class: type, observation_space: Any, action_space: Any, policy_kwargs: Mapping[str, Any]
) -> int:
    """Bytes of the parameters and buffers of the policy :func:`meta_policy` builds.

    Parameters as :func:`meta_policy`.
    """
    return module_bytes(meta_policy(policy_class, observation_space, action_space, policy_kwargs))


def module_bytes(module: Any) -> int:
    """Bytes of a module's parameters and buffers (each tensor counted once)."""
    seen: dict[int, Any] = {}
    for tensor in (*module.parameters(), *module.buffers()):
        seen.setdefault(id(tensor), tensor)
    return sum(t.numel() * t.element_size() for t in seen.values())


class _NoOptimizer:
    """Stands for the optimizer in a meta-device build: takes the parameters and keywords, holds nothing."""

    def __init__(self, params: Any, **kwargs: Any) -> None:
        self.param_groups: list[dict[str, Any]] = []


def _constant(_: float) -> float:
    return 1e-3


def check_policy_size(
    policy_class: type,
    policy_kwargs: Mapping[str, Any],
    env: Any,
    budget: int,
    where: str,
    held_bytes: int | None = None,
    copies: int = 1,
) -> int:
    """Refuse settings whose policy (:func:`policy_bytes`, times ``copies``) exceeds ``budget`` or the
    tensors a model file holds.

    :param policy_class: the policy to build.
    :param policy_kwargs: its checked keyword arguments.
    :param env: the env (its observation and action spaces).
    :param budget: most bytes allowed (times ``copies``).
    :param where: the file or the setting, for the message.
    :param held_bytes: bytes of the tensors a model file holds (None: not from a file).
    :param copies: copies of the networks that will be held (:data:`TRAINING_COPIES` for training).
    :return: the policy's bytes.
    :raises ReqibaFileError: (``held_bytes`` given) naming both sizes; else :class:`ReqibaValueError`.
    """
    error: Callable[[str], Exception] = ReqibaFileError if held_bytes is not None else ReqibaValueError
    try:
        need = policy_bytes(policy_class, env.observation_space, env.action_space, policy_kwargs)
    except ReqibaValueError as err:
        raise error(f"{where}: {err}") from None
    return check_bytes(need, budget, where, held_bytes, copies)


def check_bytes(need: int, budget: int, where: str, held_bytes: int | None = None, copies: int = 1) -> int:
    """Refuse networks of ``need`` bytes (times ``copies``) over ``budget`` or over ``held_bytes``.

    Parameters as :func:`check_policy_size`.
    """
    error: Callable[[str], Exception] = ReqibaFileError if held_bytes is not None else ReqibaValueError
    if held_bytes is not None and need > held_bytes:
        raise error(
            f"{where}: the policy settings describe networks of {need} bytes, more than the {held_bytes} bytes "
            "of tensors the file holds: refused before building them"
        )
    if need * copies > budget:
        times = f" x {copies} (networks, gradients, optimizer state)" if copies > 1 else ""
        raise error(
            f"{where}: the policy settings describe networks of {need} bytes{times}, more than the {budget}-byte "
            "memory budget: refused before building them (smaller net_arch, stream_arch or IPNN hidden sizes)"
        )
    return need


def check_optimizer(policy_kwargs: Mapping[str, Any], where: str) -> None:
    """Build the policy's optimizer over one CPU parameter, so options torch refuses (``fused`` with
    ``foreach`` or ``differentiable``, unknown keywords, a negative ``lr``) are one line before training.

    :param policy_kwargs: checked policy keyword arguments (``optimizer_class``, ``optimizer_kwargs``).
    :param where: the setting or file, for the message.
    :raises ReqibaValueError: naming the optimizer and torch's message.
    """
    # Imported where used: torch, which importing this module must not (the torch-free import).
    import torch as th

    # Imported where used: the policies import torch, which importing this module must not.
    from reqiba_sb3.policies.dqn_policy import optimizer_used

    cls = policy_kwargs.get("optimizer_class", th.optim.Adam)
    options = dict(policy_kwargs.get("optimizer_kwargs") or {})
    used, used_options = optimizer_used(cls, options)  # what ReqibaPolicy builds (FlatAdam for Adam)
    try:
        # a torch.optim.Optimizer subclass, which takes lr (the base class's constructor takes defaults instead)
        used([th.zeros(1, requires_grad=True)], lr=1e-3, **used_options)  # type: ignore[call-arg]
    except _BUILD_ERRORS as err:
        raise ReqibaValueError(
            f"{where}: optimizer {getattr(cls, '__name__', cls)} refuses optimizer_kwargs {cut(repr(options), 100)}: "
            f"{type(err).__name__}: {cut(str(err), 120)}"
        ) from None
