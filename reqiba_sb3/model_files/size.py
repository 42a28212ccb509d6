"""How many bytes the networks of a model file's settings take, estimated before anything is built.

A model file's JSON gives the layer widths of its Q-networks and its IPNN; a crafted file may give
huge ones (``net_arch: [16000, 16000]`` is 2 GB of float32 weights). :func:`policy_bytes` counts,
from the settings alone, the float32 parameters of the dense layers the policy builds (the online
and the target network, each with its IPNN): the Q-head of :class:`~reqiba_sb3.policies.ReqibaPolicy`
(dueling: shared layers, then a value and an advantage stream; or a plain MLP) on the features of
:class:`~reqiba_sb3.policies.ReqibaExtractor`. The loader refuses a file whose estimate exceeds the
memory budget (:data:`reqiba_sb3.config.bounds.MEMORY_BUDGET_BYTES`, the one every config is held
to) or the tensors the file holds, before it builds the model.

The estimate must stay a lower bound of the real state dict: an option that builds fewer weights
than ``net_arch``/``stream_arch`` describe has to be counted here (the round-trip tests of
``tests/test_model_files.py`` fail otherwise). Ours, like the limits of :mod:`reqiba_sb3.model_files`.
"""

from __future__ import annotations

import inspect
import itertools
from collections.abc import Mapping, Sequence
from typing import Any

from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.config.bounds import MEMORY_BUDGET_BYTES

#: Bytes of one float32 parameter.
_FLOAT_BYTES = 4


def dense_parameters(widths: Sequence[int]) -> int:
    """Weights and biases of a chain of dense layers ``widths[0] -> widths[1] -> ...``."""
    return sum((a + 1) * b for a, b in itertools.pairwise(widths))


def features_dim(interference: str | None, n_candidates: int, n_interferers: int) -> int:
    """The width of :class:`~reqiba_sb3.policies.ReqibaExtractor`'s features (at least; 1 for another extractor)."""
    zeta, xi = n_candidates, n_interferers
    return {"ipnn": 3 * zeta + 2, "none": 2 * zeta + 2, "raw": 2 * zeta + 2 + 3 * zeta * xi}.get(interference or "", 1)


def policy_bytes(
    policy_kwargs: Mapping[str, Any], n_candidates: int, n_interferers: int, dueling_default: bool = True
) -> int:
    """Bytes of the online and target networks (float32) that ``policy_kwargs`` describe, at least
    (a width list not given counts as no layer).

    :param policy_kwargs: checked policy keyword arguments (``net_arch``, ``stream_arch``, ``dueling``,
        ``features_extractor_kwargs`` with ``interference`` and ``saved_ipnn``).
    :param n_candidates: zeta, the number of actions.
    :param n_interferers: xi.
    :param dueling_default: whether the policy's head is dueling when ``dueling`` is not given
        (ReqibaPolicy's is; SB3's DQN policies have none).
    """
    extractor = policy_kwargs.get("features_extractor_kwargs") or {}
    interference = extractor.get("interference", "ipnn")
    width = features_dim(interference, n_candidates, n_interferers)
    dueling = bool(policy_kwargs.get("dueling", dueling_default))
    shared = [width, *(policy_kwargs.get("net_arch") or [])]
    count = dense_parameters(shared)
    if dueling:
        stream = list(policy_kwargs.get("stream_arch") or [])
        count += dense_parameters([shared[-1], *stream, 1]) + dense_parameters([shared[-1], *stream, n_candidates])
    else:
        count += dense_parameters([shared[-1], n_candidates])
    record = extractor.get("saved_ipnn")
    if interference == "ipnn" and isinstance(record, Mapping) and isinstance(record.get("architecture"), Mapping):
        hidden = record["architecture"].get("hidden_sizes")
        if isinstance(hidden, list) and all(isinstance(h, int) and h > 0 for h in hidden):
            count += dense_parameters([3, *hidden, 1])
    return 2 * _FLOAT_BYTES * count


def check_policy_size(
    policy_class: type, policy_kwargs: Mapping[str, Any], config: ReqibaConfig, held_bytes: int, where: str
) -> None:
    """Refuse settings whose networks (:func:`policy_bytes`) exceed the tensors a file holds or the memory budget.

    :param policy_class: the policy to build (its ``dueling`` default decides the head when not given).
    :param policy_kwargs: its checked keyword arguments.
    :param config: the scenario (zeta, xi).
    :param held_bytes: bytes of the tensors the file holds.
    :param where: the file, for the message.
    :raises ReqibaFileError: naming both sizes.
    """

    dueling = inspect.signature(policy_class).parameters.get("dueling")
    default = dueling is not None and dueling.default is True
    need = policy_bytes(policy_kwargs, config.n_candidates, config.n_interferers, default)
    if need > min(held_bytes, MEMORY_BUDGET_BYTES):
        raise ReqibaFileError(
            f"{where}: the policy settings describe networks of at least {need} bytes, more than the "
            f"{held_bytes} bytes of tensors the file holds or the {MEMORY_BUDGET_BYTES}-byte memory budget: "
            "refused before building them"
        )
