"""The prior static classifier (Galkin et al. 2020): an MLP scoring the candidate slots.

Architecture (as in the prior paper): features -> 500 ReLU -> 500 ReLU -> zeta logits, softmax
over slots; trained to pick the slot with the best directional SINR. Saved as a safetensors file
(tensors only, loaded without pickle) whose metadata holds the feature layout and the training
record (config, seed, held-out accuracy).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import load, save_file
from torch import nn

from reqiba_sb3.baselines.prior.features import n_features, prior_features
from reqiba_sb3.common.checks import check_int
from reqiba_sb3.common.errors import ReqibaFileError, ReqibaValueError, shorten
from reqiba_sb3.common.file_reading import MAX_METADATA_DEPTH, json_object, read_bytes, safetensors_header
from reqiba_sb3.common.files import atomic_path

#: Metadata key of the JSON record in the safetensors header, and the record's format tag.
METADATA_KEY = "reqiba"
FORMAT = "reqiba-prior-classifier"
FORMAT_VERSION = 1
#: File name of the shipped weights inside ``reqiba_sb3/baselines/weights/``.
DEFAULT_WEIGHTS_NAME = "prior_classifier.safetensors"
#: Largest weights file read (bytes; ours: the shipped classifier's is 1.2 MB).
MAX_PRIOR_WEIGHTS_BYTES = 64 * 2**20


def default_prior_weights_path() -> Path:
    """Path of the prior classifier's weights shipped with the package (not the IPNN's: see
    ``reqiba_sb3.policies.default_weights_path``)."""
    return Path(str(resources.files("reqiba_sb3.baselines") / "weights" / DEFAULT_WEIGHTS_NAME))


class PriorClassifier(nn.Module):
    """MLP over the candidate slots with built-in feature standardisation.

    :param n_candidates: zeta, number of slots (output size).
    :param n_nearest: interferers per candidate in the features.
    :param hidden: width of the two hidden layers (500 in the prior paper).
    """

    # The standardisation buffers (register_buffer in __init__), declared for the type checker.
    feature_mean: torch.Tensor
    feature_std: torch.Tensor

    def __init__(self, n_candidates: int = 10, n_nearest: int = 5, hidden: int = 500) -> None:
        super().__init__()
        for name, value, low in (("n_candidates", n_candidates, 2), ("n_nearest", n_nearest, 1), ("hidden", hidden, 1)):
            check_int(name, value, low)
        self.n_candidates = n_candidates
        self.n_nearest = n_nearest
        self.hidden = hidden
        size = n_features(n_candidates, n_nearest)
        self.register_buffer("feature_mean", torch.zeros(size))
        self.register_buffer("feature_std", torch.ones(size))
        self.net = nn.Sequential(
            nn.Linear(size, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, n_candidates),
        )
        self.metadata: dict[str, Any] = {}

    @property
    def n_inputs(self) -> int:
        """Length of the (raw) feature vector."""
        return n_features(self.n_candidates, self.n_nearest)

    def set_normalisation(self, features: np.ndarray) -> None:
        """Set the standardisation statistics from training features, shape (n, n_inputs)."""
        x = torch.as_tensor(np.asarray(features, dtype=np.float32))
        self.feature_mean.copy_(x.mean(dim=0))
        self.feature_std.copy_(x.std(dim=0).clamp_min(1e-6))  # constant features stay constant (0)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Slot logits, shape (..., zeta), from raw features (..., n_inputs)."""
        return self.net((features - self.feature_mean) / self.feature_std)

    @torch.no_grad()
    def predict_proba(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """Softmax over the slots, shape L+(zeta,), from (batched) observation arrays."""
        x = torch.as_tensor(prior_features(observation, self.n_nearest))
        if x.shape[-1] != self.n_inputs:
            raise ReqibaValueError(
                f"observation has {(x.shape[-1] - 1) // (2 + self.n_nearest)} candidate slots, the classifier "
                f"was built for n_candidates={self.n_candidates}"
            )
        return torch.softmax(self.eval()(x), dim=-1).numpy()

    def predict_slots(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        """Most probable slot, shape L, from (batched) observation arrays (first slot on ties)."""
        return np.argmax(self.predict_proba(observation), axis=-1)

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike[str], metadata: Mapping[str, Any] | None = None) -> Path:
        """Write weights and metadata to a safetensors file (temporary file, then ``os.replace``).

        :param path: destination file.
        :param metadata: JSON-serialisable training record merged into the stored metadata.
        """
        record = {**self.metadata, **dict(metadata or {})}
        record.update(
            format=FORMAT,
            version=FORMAT_VERSION,
            n_candidates=self.n_candidates,
            n_nearest=self.n_nearest,
            hidden=self.hidden,
        )
        out = Path(path)
        tensors = {k: v.detach().contiguous().clone() for k, v in self.state_dict().items()}
        with atomic_path(out) as tmp:
            save_file(tensors, str(tmp), metadata={METADATA_KEY: json.dumps(record, sort_keys=True)})
        self.metadata = record
        return out

    @classmethod
    def load(cls, path: str | os.PathLike[str] | None = None) -> PriorClassifier:
        """Load a classifier written by :meth:`save` (the shipped weights if ``path`` is None).

        The file is read within :data:`MAX_PRIOR_WEIGHTS_BYTES`; its tensors' names, dtypes and
        shapes are checked against the layout its metadata gives before the network is built.

        :raises ReqibaFileError: the file is missing, too large, not a safetensors file, without
            valid metadata, of another format, not of the layout, or holds non-finite values; one
            line naming the file.
        """
        p = default_prior_weights_path() if path is None else Path(path)
        if not os.path.lexists(p):  # anything else (a directory, a FIFO, /proc): the reader's reason
            raise ReqibaFileError(f"prior classifier weights not found: {p}")
        blob = read_bytes(p, MAX_PRIOR_WEIGHTS_BYTES, "prior classifier weights")
        try:
            header, meta = safetensors_header(blob, "it")
        except ReqibaFileError as err:
            raise ReqibaFileError(f"{p} is not a valid safetensors file: {err}") from None
        if METADATA_KEY not in meta:
            raise ReqibaFileError(f"{p} has no '{METADATA_KEY}' JSON metadata: not a prior-classifier file")
        record = json_object(
            meta[METADATA_KEY], f"{p}: '{METADATA_KEY}' metadata", allow_nan=True, depth=MAX_METADATA_DEPTH
        )
        if record.get("format") != FORMAT or record.get("version") != FORMAT_VERSION:
            raise ReqibaFileError(
                f"{p} holds format={shorten(record.get('format'))} version={shorten(record.get('version'))}: "
                f"expected format={FORMAT!r} version={FORMAT_VERSION}"
            )
        sizes: dict[str, Any] = {k: record.get(k) for k in ("n_candidates", "n_nearest", "hidden")}
        if (
            any(isinstance(v, bool) or not isinstance(v, int) or v < 1 for v in sizes.values())
            or sizes["n_candidates"] < 2
        ):
            raise ReqibaFileError(
                f"{p} metadata {shorten(sizes)} is invalid: expected integers >= 1 (n_candidates >= 2)"
            )
        expected = _layout(**sizes)
        found = {k: shape for k, (_, shape) in header.items()}
        missing, extra = sorted(set(expected) - set(found)), sorted(set(found) - set(expected))
        if missing or extra:
            raise ReqibaFileError(
                f"{p} does not match the classifier layout: missing tensors {missing}, unexpected {shorten(extra)}"
            )
        for k, shape in expected.items():
            if found[k] != shape or header[k][0] != "F32":
                raise ReqibaFileError(
                    f"{p}: tensor {k!r} has shape {found[k]} ({header[k][0]}), expected {shape} (F32)"
                )
        tensors = load(blob)
        bad = sorted(k for k, v in tensors.items() if not bool(torch.isfinite(v).all()))
        if bad:
            raise ReqibaFileError(f"{p}: tensors {bad} have non-finite values")
        model = cls(**sizes)
        model.load_state_dict(tensors)
        model.metadata = record
        return model.eval()


def _layout(n_candidates: int, n_nearest: int, hidden: int) -> dict[str, tuple[int, ...]]:
    """Tensor names and shapes of a :class:`PriorClassifier` (its ``state_dict``)."""
    size = n_features(n_candidates, n_nearest)
    shapes: dict[str, tuple[int, ...]] = {"feature_mean": (size,), "feature_std": (size,)}
    for i, (a, b) in enumerate([(size, hidden), (hidden, hidden), (hidden, n_candidates)]):
        shapes[f"net.{2 * i}.weight"], shapes[f"net.{2 * i}.bias"] = (b, a), (b,)
    return shapes
