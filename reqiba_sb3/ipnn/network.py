"""The interference prediction network (IPNN, paper Section IV.C.1; docs/model.md §10).

A small regression MLP mapping one interferer's (horizontal distance, LoS flag, UAV height) to
its omni-equivalent received power in dBm (the UAV antenna gain eta is applied by the caller).
Paper architecture: 3 inputs -> 10 -> 20 (linear) -> 20 (tanh) -> 1 output; the 10-unit layer is
linear too (Keras' default activation). The default here is ours: the "elevation" features (log
3-D distance, LoS, elevation angle) and 3 -> 32 -> 32 (tanh) -> 1 (see
:mod:`reqiba_sb3.ipnn.weights` for why); ``IPNN(PAPER_HIDDEN_SIZES, PAPER_ACTIVATIONS, "paper")``
is the paper's network on the paper's inputs. Input and output scaling live inside the module, as
buffers saved with the weights.

Weights files are safetensors (no pickle) with string metadata: format tag, architecture,
the scenario configuration of the training data and the training record (seed, dataset size,
held-out errors); the format has one owner, :mod:`reqiba_sb3.ipnn.weights`, which
:meth:`IPNN.load` reads through (it raises :class:`IPNNWeightsError` naming the file, the problem
and what is allowed). :mod:`reqiba_sb3.ipnn.inference` evaluates the same file without torch.

Every IPNN of an architecture record (a weights file's, the record a saved policy carries) is built
by :meth:`IPNN.from_architecture`, so the features and BS height travel with the layers, and
:func:`ipnn_digest` covers the architecture and the tensors.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.ipnn.weights import (
    DEFAULT_ACTIVATIONS,
    DEFAULT_FEATURES,
    DEFAULT_HIDDEN_SIZES,
    DISTANCE_REF_M,
    N_FEATURES,
    USES_BS_HEIGHT,
    architecture_from,
    check_architecture,
    default_weights_path,
    read_weights,
    write_weights,
)

#: torch module of each activation name of :data:`reqiba_sb3.ipnn.weights.ACTIVATION_NAMES`.
ACTIVATIONS: dict[str, type[nn.Module]] = {"linear": nn.Identity, "tanh": nn.Tanh, "relu": nn.ReLU}


class IPNN(nn.Module):
    """Per-interferer received-power regressor.

    Inputs: horizontal distance r (m), LoS flag (0/1), UAV height h (m). The layers see a fixed
    feature transform of them (:data:`reqiba_sb3.ipnn.weights.FEATURE_SETS`), then the fitted affine
    scaling held in the ``input_shift``/``input_scale`` buffers. Output: received power (dBm),
    un-scaled by the ``output_shift``/``output_scale`` buffers.

    :param hidden_sizes: units of each hidden layer (default ours: 32, 32; the paper's is 10, 20, 20,
        :data:`PAPER_HIDDEN_SIZES`).
    :param activations: activation after each hidden layer, one of ``"linear"``, ``"tanh"``,
        ``"relu"`` (default ours: tanh, tanh; the paper's: linear, linear, tanh).
    :param features: ``"elevation"`` (default, ours: log 3-D distance, LoS, elevation angle) or
        ``"paper"`` (log horizontal distance, LoS, height).
    :param bs_height_m: BS height (m) of the elevation features; None means the default config's
        (30 m). Must match the config the network is trained on and saved with.
    """

    # The affine scaling buffers (register_buffer in __init__), declared for the type checker.
    input_shift: torch.Tensor
    input_scale: torch.Tensor
    output_shift: torch.Tensor
    output_scale: torch.Tensor

    def __init__(
        self,
        hidden_sizes: Sequence[int] = DEFAULT_HIDDEN_SIZES,
        activations: Sequence[str] = DEFAULT_ACTIVATIONS,
        features: str = DEFAULT_FEATURES,
        bs_height_m: float | None = None,
    ) -> None:
        super().__init__()
        if bs_height_m is None and features in USES_BS_HEIGHT:
            bs_height_m = ReqibaConfig().bs_height_m
        arch = check_architecture(hidden_sizes, activations, features, bs_height_m)
        self.hidden_sizes: tuple[int, ...] = tuple(arch["hidden_sizes"])
        self.activations: tuple[str, ...] = tuple(arch["activations"])
        self.features: str = arch["features"]
        self.bs_height_m: float | None = arch["bs_height_m"]
        layers: list[nn.Module] = []
        width = N_FEATURES
        for size, act in zip(self.hidden_sizes, self.activations, strict=True):
            layers += [nn.Linear(width, size), ACTIVATIONS[act]()]
            width = size
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers)
        # Affine scaling of the features and of the output; fitted on the training data.
        self.register_buffer("input_shift", torch.zeros(N_FEATURES))
        self.register_buffer("input_scale", torch.ones(N_FEATURES))
        self.register_buffer("output_shift", torch.tensor(-100.0))
        self.register_buffer("output_scale", torch.tensor(30.0))
        #: Metadata of the file the weights came from (empty for a fresh network).
        self.metadata: dict[str, Any] = {}

    # ------------------------------------------------------------------ architecture
    @property
    def architecture(self) -> dict[str, Any]:
        """``{"features", "bs_height_m", "hidden_sizes", "activations"}`` (as stored in weights files)."""
        return {
            "features": self.features,
            "bs_height_m": self.bs_height_m,
            "hidden_sizes": list(self.hidden_sizes),
            "activations": list(self.activations),
        }

    @classmethod
    def from_architecture(cls, architecture: object) -> IPNN:
        """A fresh network of an architecture record (:attr:`architecture`; tensors still to be set).

        The one constructor of every IPNN read back (:meth:`load`, a saved policy's extractor).

        :param architecture: ``{"hidden_sizes", "activations", "features", "bs_height_m"}``.
        :raises ValueError: a missing key or an invalid value (:func:`~reqiba_sb3.ipnn.weights.architecture_from`).
        """
        arch = architecture_from(architecture)
        return cls(arch["hidden_sizes"], arch["activations"], arch["features"], arch["bs_height_m"])

    def freeze(self) -> IPNN:
        """Stop gradients to every parameter and switch to eval mode (returns ``self``)."""
        self.requires_grad_(False)
        self.eval()
        return self

    # ------------------------------------------------------------------ computation
    def raw_features(self, distance_m: torch.Tensor, los: torch.Tensor, height_m: torch.Tensor) -> torch.Tensor:
        """Unscaled features of :attr:`features`, shape ``(..., 3)``.

        :raises ValueError: a distance that is negative or not finite, or a height that is not finite.
        """
        dtype = self.output_shift.dtype
        device = self.output_shift.device
        r, flag, h = torch.broadcast_tensors(
            torch.as_tensor(distance_m, dtype=dtype, device=device),
            torch.as_tensor(los, dtype=dtype, device=device),
            torch.as_tensor(height_m, dtype=dtype, device=device),
        )
        if not bool(torch.all(torch.isfinite(r) & (r >= 0))):
            raise ReqibaValueError("distance_m must be finite and >= 0 m (found a negative, NaN or infinite distance)")
        if not bool(torch.all(torch.isfinite(h))):
            raise ReqibaValueError("height_m must be finite (found NaN or infinity)")
        if self.features == "paper":
            return torch.stack([torch.log10(1.0 + r / DISTANCE_REF_M), flag, h], dim=-1)
        dg = (h - self.bs_height_m).abs()
        return torch.stack([torch.log10(1.0 + torch.hypot(r, dg) / DISTANCE_REF_M), flag, torch.atan2(dg, r)], dim=-1)

    def forward(self, distance_m: torch.Tensor, los: torch.Tensor, height_m: torch.Tensor) -> torch.Tensor:
        """Predicted omni-equivalent received power (dBm).

        :param distance_m: horizontal BS-UAV distances (m), any shape.
        :param los: line-of-sight flags (1/0), broadcastable with ``distance_m``.
        :param height_m: UAV height(s) (m), broadcastable with ``distance_m``.
        :return: the broadcast shape of the inputs (dBm).
        :raises ValueError: a distance that is negative or not finite, or a height that is not finite.
        """
        raw = self.raw_features(distance_m, los, height_m)
        x = (raw - self.input_shift) / self.input_scale
        return self.output_shift + self.output_scale * self.net(x).squeeze(-1)

    def interference_w(
        self, distance_m: torch.Tensor, los: torch.Tensor, mask: torch.Tensor, height_m: torch.Tensor
    ) -> torch.Tensor:
        """Aggregate interference of each row: predicted powers (W) summed over the real entries.

        The network runs only on the entries with ``mask > 0.5``, so the cost grows with the
        number of real interferers, not with the padded size. A row without real entries is
        exactly 0 W.

        :param distance_m: interferer distances (m), shape ``(..., xi)`` (e.g. ``(B, zeta, xi)``).
        :param los: LoS flags, same shape.
        :param mask: 1 on real entries, 0 on empty ones, same shape.
        :param height_m: UAV height (m), broadcastable to ``distance_m`` (e.g. ``(B, 1, 1)``).
        :return: shape ``(...)`` (W), the omni-equivalent interference (no UAV gain eta).
        """
        dtype = self.output_shift.dtype
        device = self.output_shift.device
        d = torch.as_tensor(distance_m, dtype=dtype, device=device)
        flag = torch.as_tensor(los, dtype=dtype, device=device)
        real = torch.as_tensor(mask, device=device) > 0.5
        h = torch.as_tensor(height_m, dtype=dtype, device=device)
        try:  # NumPy's shape arithmetic: torch.broadcast_shapes imports torch's symbolic shapes (sympy), slowly
            shape = np.broadcast_shapes(d.shape, flag.shape, real.shape, h.shape)
        except ValueError:
            raise ReqibaValueError(
                f"interference_w: distance_m {tuple(d.shape)}, los {tuple(flag.shape)}, mask {tuple(real.shape)} "
                f"and height_m {tuple(h.shape)} do not broadcast together"
            ) from None
        if shape != d.shape:
            raise ReqibaValueError(
                f"interference_w: distance_m has shape {tuple(d.shape)} but the inputs broadcast to {tuple(shape)}; "
                "los and mask must have the shape of distance_m and height_m must broadcast to it"
            )
        where = torch.nonzero(real.expand(shape).reshape(-1)).squeeze(1)  # flat indices of the real entries

        def pick(x: torch.Tensor) -> torch.Tensor:
            return x.expand(shape).reshape(-1).index_select(0, where)

        power = torch.zeros(d.numel(), dtype=dtype, device=device)
        if where.numel():
            dbm = self(pick(d), pick(flag), pick(h))
            power.index_copy_(0, where, torch.pow(10.0, (dbm - 30.0) / 10.0))
        return power.reshape(shape).sum(dim=-1)

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike[str], config: ReqibaConfig, training: Mapping[str, Any]) -> Path:
        """Write the weights and metadata to a safetensors file (atomically).

        :param path: destination (``.safetensors``).
        :param config: scenario configuration of the training data.
        :param training: JSON-friendly record (seed, dataset size, held-out errors, ...).
        """
        tensors = {k: v.detach().cpu().numpy() for k, v in self.state_dict().items()}
        return write_weights(path, tensors, self.architecture, config, training)

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        config: ReqibaConfig | Mapping[str, Any] | None = None,
        architecture: Mapping[str, Sequence[Any]] | None = None,
    ) -> IPNN:
        """Read a weights file written by :meth:`save`.

        :param path: the ``.safetensors`` file.
        :param config: if given, the file's training config must match it on :data:`CHANNEL_FIELDS`.
        :param architecture: if given (some of the keys of :attr:`architecture`), the file must have
            these values.
        :raises IPNNWeightsError: the file is missing, truncated/unreadable, not IPNN weights, of
            another architecture, or of another config; the message names the file and the problem.
        """
        weights = read_weights(path, config=config, architecture=architecture)
        model = cls.from_architecture(weights.architecture)
        model.load_state_dict({k: torch.from_numpy(v.copy()) for k, v in weights.tensors.items()}, strict=True)
        model.metadata = weights.metadata
        return model

    @classmethod
    def pretrained(
        cls, path: str | os.PathLike[str] | None = None, config: ReqibaConfig | Mapping[str, Any] | None = None
    ) -> IPNN:
        """The shipped default weights (or ``path``), frozen: no gradients, eval mode.

        :param path: weights file; ``None`` means the package's default.
        :param config: optional config the weights must match (see :meth:`load`).
        """
        return cls.load(default_weights_path() if path is None else path, config=config).freeze()


def ipnn_digest(ipnn: IPNN) -> str:
    """SHA-256 (hex) of an IPNN: its architecture (canonical JSON), then every tensor of its state
    dict (name, dtype, shape and bytes) in name order.

    :param ipnn: the network.
    """
    digest = hashlib.sha256(json.dumps(ipnn.architecture, sort_keys=True).encode())
    for name, tensor in sorted(ipnn.state_dict().items()):
        t = tensor.detach().cpu().contiguous()
        digest.update(f"{name}:{t.dtype}:{tuple(t.shape)};".encode())
        digest.update(t.numpy().tobytes())
    return digest.hexdigest()
