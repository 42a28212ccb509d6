"""The interference prediction network (IPNN, paper Section IV.C.1, SPEC section 5).

A small regression MLP mapping one interferer's (horizontal distance, LoS flag, UAV height) to
its omni-equivalent received power in dBm (the UAV antenna gain eta is applied by the caller).
Paper architecture: 3 inputs -> 10 -> 20 (linear) -> 20 (tanh) -> 1 output; the 10-unit layer is
linear too (Keras' default activation). Input and output scaling live inside the module, as
buffers saved with the weights.

Weights files are safetensors (no pickle) with string metadata: format tag, architecture,
the scenario configuration of the training data and the training record (seed, dataset size,
held-out errors). :meth:`IPNN.load` checks all of it and raises :class:`IPNNWeightsError` naming
the file and the problem.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import torch
from torch import nn

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.files import atomic_write

#: Layer sizes and activations of the paper's IPNN (the first hidden layer is the 10-unit one).
PAPER_HIDDEN_SIZES: tuple[int, ...] = (10, 20, 20)
PAPER_ACTIVATIONS: tuple[str, ...] = ("linear", "linear", "tanh")
ACTIVATIONS: dict[str, type[nn.Module]] = {"linear": nn.Identity, "tanh": nn.Tanh, "relu": nn.ReLU}
#: Config fields that define the learnt function (distance, LoS, height) -> power. Other fields
#: (densities, beamwidth, ...) change which interferers are seen, not the power of each.
CHANNEL_FIELDS: tuple[str, ...] = (
    "bs_power_w",
    "near_field_loss_db",
    "bs_antenna_elements",
    "bs_height_m",
    "alpha_los",
    "alpha_nlos",
)
WEIGHTS_FORMAT = "reqiba-ipnn-weights"
WEIGHTS_VERSION = "1"
#: File name of the shipped weights inside ``reqiba_sb3/policies/weights``.
DEFAULT_WEIGHTS_NAME = "ipnn_default.safetensors"
#: Reference distance of the log-distance input feature ``log10(1 + r / DISTANCE_REF_M)`` (m).
DISTANCE_REF_M = 1.0


class IPNNWeightsError(ValueError):
    """A weights file that is missing, unreadable, or does not match what is asked of it."""


def default_weights_path() -> Path:
    """Path of the weights shipped inside the package."""
    return Path(str(resources.files("reqiba_sb3.policies") / "weights" / DEFAULT_WEIGHTS_NAME))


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
        sizes = tuple(hidden_sizes)
        acts = tuple(activations)
        if not sizes or any(isinstance(s, bool) or not isinstance(s, int) or s < 1 for s in sizes):
            raise ValueError(f"hidden_sizes={hidden_sizes!r} is invalid: expected one or more integers >= 1")
        if len(acts) != len(sizes) or any(a not in ACTIVATIONS for a in acts):
            raise ValueError(
                f"activations={activations!r} is invalid: expected {len(sizes)} names from {sorted(ACTIVATIONS)}"
            )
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
        from safetensors.torch import save_file

        tensors = {k: v.detach().cpu().contiguous() for k, v in self.state_dict().items()}
        metadata = {
            "format": WEIGHTS_FORMAT,
            "version": WEIGHTS_VERSION,
            "architecture": json.dumps(self.architecture),
            "config": json.dumps(config.to_dict()),
            "training": json.dumps(dict(training)),
        }
        return atomic_write(path, lambda tmp: save_file(tensors, tmp, metadata=metadata))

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
        path = Path(path)
        tensors, meta = _read_safetensors(path)
        if meta.get("format") != WEIGHTS_FORMAT:
            raise IPNNWeightsError(
                f"IPNN weights file '{path}' is not an IPNN weights file: metadata format is "
                f"{meta.get('format')!r}, expected {WEIGHTS_FORMAT!r}"
            )
        if meta.get("version") != WEIGHTS_VERSION:
            raise IPNNWeightsError(
                f"IPNN weights file '{path}' has version {meta.get('version')!r}, this code reads {WEIGHTS_VERSION!r}"
            )
        try:
            arch = json.loads(meta["architecture"])
            file_config = json.loads(meta["config"])
            training = json.loads(meta.get("training", "{}"))
            model = cls(arch["hidden_sizes"], arch["activations"])
        except (KeyError, TypeError, ValueError) as exc:
            raise IPNNWeightsError(f"IPNN weights file '{path}' has invalid metadata: {exc}") from None
        if architecture is not None:
            wanted = {
                "hidden_sizes": list(architecture["hidden_sizes"]),
                "activations": list(architecture["activations"]),
            }
            if wanted != model.architecture:
                raise IPNNWeightsError(
                    f"IPNN weights file '{path}' has another architecture: {model.architecture}, expected {wanted}"
                )
        _check_tensors(path, model, tensors)
        if config is not None:
            _check_config(path, file_config, config)
        model.load_state_dict(tensors, strict=True)
        model.metadata = {"path": str(path), "architecture": model.architecture, "config": file_config, **training}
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


# ---------------------------------------------------------------------- file checks
def _read_safetensors(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    from safetensors import safe_open

    if not path.is_file():
        raise IPNNWeightsError(f"IPNN weights file '{path}' does not exist")
    size = path.stat().st_size
    try:
        with safe_open(str(path), framework="pt") as fh:
            meta = dict(fh.metadata() or {})
            tensors = {k: fh.get_tensor(k) for k in fh.keys()}
    except Exception as exc:  # safetensors raises its own error types for bad headers / short files
        raise IPNNWeightsError(
            f"IPNN weights file '{path}' ({size} bytes) is truncated or not a safetensors file: {exc}"
        ) from None
    return tensors, meta


def _check_tensors(path: Path, model: IPNN, tensors: Mapping[str, torch.Tensor]) -> None:
    expected = {k: tuple(v.shape) for k, v in model.state_dict().items()}
    found = {k: tuple(v.shape) for k, v in tensors.items()}
    if expected != found:
        missing = sorted(set(expected) - set(found))
        unexpected = sorted(set(found) - set(expected))
        wrong = sorted(k for k in set(expected) & set(found) if expected[k] != found[k])
        details = [f"missing tensors {missing}"] if missing else []
        details += [f"unexpected tensors {unexpected}"] if unexpected else []
        details += [f"{k} has shape {found[k]}, expected {expected[k]}" for k in wrong]
        raise IPNNWeightsError(
            f"IPNN weights file '{path}' does not match its architecture {model.architecture}: " + "; ".join(details)
        )
    bad = sorted(k for k, v in tensors.items() if not bool(torch.isfinite(v).all()))
    if bad:
        raise IPNNWeightsError(f"IPNN weights file '{path}' has non-finite values in {bad}")


def _check_config(path: Path, file_config: Mapping[str, Any], config: ReqibaConfig | Mapping[str, Any]) -> None:
    wanted = config.to_dict() if isinstance(config, ReqibaConfig) else ReqibaConfig.from_dict(config).to_dict()
    diffs = []
    for name in CHANNEL_FIELDS:
        have = file_config.get(name)
        want = wanted[name]
        if have is None or not math.isclose(float(have), float(want), rel_tol=1e-9, abs_tol=0.0):
            diffs.append(f"{name}={have!r} in the file, {want!r} expected")
    if diffs:
        raise IPNNWeightsError(f"IPNN weights file '{path}' was trained for another config: " + "; ".join(diffs))
