"""The interference prediction network (IPNN, paper Section IV.C.1, SPEC section 5).

A small regression MLP mapping one interferer's (horizontal distance, LoS flag, UAV height) to
its omni-equivalent received power in dBm (the UAV antenna gain eta is applied by the caller).
Paper architecture: 3 inputs -> 10 -> 20 (linear) -> 20 (tanh) -> 1 output; the 10-unit layer is
linear too (Keras' default activation). Input and output scaling live inside the module, as
buffers saved with the weights.

Weights files are safetensors (no pickle) with string metadata: format tag, architecture,
the scenario configuration of the training data and the training record (seed, dataset size,
held-out errors); the format has one owner, :mod:`reqiba_sb3.ipnn.weights`, which
:meth:`IPNN.load` reads through (it raises :class:`IPNNWeightsError` naming the file, the problem
and what is allowed). :mod:`reqiba_sb3.ipnn.inference` evaluates the same file without torch.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from torch import nn

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.ipnn.weights import (
    CHANNEL_FIELDS,  # noqa: F401  (re-exported: the config fields a weights file is checked on)
    DISTANCE_REF_M,
    PAPER_ACTIVATIONS,
    PAPER_HIDDEN_SIZES,
    IPNNWeightsError,  # noqa: F401  (re-exported by reqiba_sb3.policies)
    check_architecture,
    default_weights_path,
    read_weights,
    write_weights,
)

#: torch module of each activation name of :data:`reqiba_sb3.ipnn.weights.ACTIVATION_NAMES`.
ACTIVATIONS: dict[str, type[nn.Module]] = {"linear": nn.Identity, "tanh": nn.Tanh, "relu": nn.ReLU}


class IPNN(nn.Module):
    """Per-interferer received-power regressor.

    Input features (before the fitted affine scaling held in buffers): ``log10(1 + r/1 m)``, the
    LoS flag (0/1) and the UAV height in m. Output: received power (dBm), un-scaled by the
    ``output_shift``/``output_scale`` buffers.

    :param hidden_sizes: units of each hidden layer (default: the paper's 10, 20, 20).
    :param activations: activation after each hidden layer, one of ``"linear"``, ``"tanh"``,
        ``"relu"`` (default: the paper's linear, linear, tanh).
    """

    def __init__(
        self,
        hidden_sizes: Sequence[int] = PAPER_HIDDEN_SIZES,
        activations: Sequence[str] = PAPER_ACTIVATIONS,
    ) -> None:
        super().__init__()
        arch = check_architecture(hidden_sizes, activations)
        sizes = tuple(arch["hidden_sizes"])
        acts = tuple(arch["activations"])
        self.hidden_sizes = sizes
        self.activations = acts
        layers: list[nn.Module] = []
        width = 3
        for size, act in zip(sizes, acts, strict=True):
            layers += [nn.Linear(width, size), ACTIVATIONS[act]()]
            width = size
        layers.append(nn.Linear(width, 1))
        self.net = nn.Sequential(*layers)
        # Affine scaling of the features and of the output; fitted on the training data.
        self.register_buffer("input_shift", torch.tensor([3.0, 0.5, 150.0]))
        self.register_buffer("input_scale", torch.tensor([0.5, 0.5, 150.0]))
        self.register_buffer("output_shift", torch.tensor(-100.0))
        self.register_buffer("output_scale", torch.tensor(30.0))
        #: Metadata of the file the weights came from (empty for a fresh network).
        self.metadata: dict[str, Any] = {}

    # ------------------------------------------------------------------ architecture
    @property
    def architecture(self) -> dict[str, list[Any]]:
        """``{"hidden_sizes": [...], "activations": [...]}``."""
        return {"hidden_sizes": list(self.hidden_sizes), "activations": list(self.activations)}

    def freeze(self) -> IPNN:
        """Stop gradients to every parameter and switch to eval mode (returns ``self``)."""
        self.requires_grad_(False)
        self.eval()
        return self

    # ------------------------------------------------------------------ computation
    def raw_features(self, distance_m: torch.Tensor, los: torch.Tensor, height_m: torch.Tensor) -> torch.Tensor:
        """Unscaled features ``[log10(1 + r/1 m), los, height]``, shape ``(..., 3)``."""
        dtype = self.output_shift.dtype
        d, flag, h = torch.broadcast_tensors(
            torch.as_tensor(distance_m, dtype=dtype, device=self.output_shift.device),
            torch.as_tensor(los, dtype=dtype, device=self.output_shift.device),
            torch.as_tensor(height_m, dtype=dtype, device=self.output_shift.device),
        )
        return torch.stack([torch.log10(1.0 + d / DISTANCE_REF_M), flag, h], dim=-1)

    def forward(self, distance_m: torch.Tensor, los: torch.Tensor, height_m: torch.Tensor) -> torch.Tensor:
        """Predicted omni-equivalent received power (dBm).

        :param distance_m: horizontal BS-UAV distances (m), any shape.
        :param los: line-of-sight flags (1/0), broadcastable with ``distance_m``.
        :param height_m: UAV height(s) (m), broadcastable with ``distance_m``.
        :return: the broadcast shape of the inputs (dBm).
        :raises ValueError: a distance that is negative or not finite, or a height that is not finite.
        """
        raw = self.raw_features(distance_m, los, height_m)
        d, h = raw[..., 0], raw[..., 2]  # log10(1 + r) is NaN for r < -1 and -inf for r = -1
        if not bool(torch.all(torch.isfinite(d))) or bool(torch.any(d < 0)):
            raise ValueError("distance_m must be finite and >= 0 m (found a negative, NaN or infinite distance)")
        if not bool(torch.all(torch.isfinite(h))):
            raise ValueError("height_m must be finite (found NaN or infinity)")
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
        try:
            shape = torch.broadcast_shapes(d.shape, flag.shape, real.shape, h.shape)
        except RuntimeError:
            raise ValueError(
                f"interference_w: distance_m {tuple(d.shape)}, los {tuple(flag.shape)}, mask {tuple(real.shape)} "
                f"and height_m {tuple(h.shape)} do not broadcast together"
            ) from None
        if shape != d.shape:
            raise ValueError(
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
        :param architecture: if given (``{"hidden_sizes": ..., "activations": ...}``), the file must
            have exactly this architecture.
        :raises IPNNWeightsError: the file is missing, truncated/unreadable, not IPNN weights, of
            another architecture, or of another config; the message names the file and the problem.
        """
        weights = read_weights(path, config=config, architecture=architecture)
        model = cls(weights.architecture["hidden_sizes"], weights.architecture["activations"])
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
