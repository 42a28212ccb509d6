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
from torch import nn

from reqiba_sb3.baselines.prior.features import n_features, prior_features
from reqiba_sb3.checks import check_int
from reqiba_sb3.errors import ReqibaFileError, ReqibaValueError
from reqiba_sb3.files import atomic_path

#: Metadata key of the JSON record in the safetensors header, and the record's format tag.
METADATA_KEY = "reqiba"
FORMAT = "reqiba-prior-classifier"
FORMAT_VERSION = 1
#: File name of the shipped weights inside ``reqiba_sb3/baselines/weights/``.
DEFAULT_WEIGHTS_NAME = "prior_classifier.safetensors"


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
        from safetensors.torch import save_file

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

        Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a file that is not a
        prior-classifier safetensors file (naming the problem).
        """
        from safetensors import SafetensorError, safe_open

        p = default_prior_weights_path() if path is None else Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"prior classifier weights not found: {p}")
        try:
            with safe_open(str(p), framework="pt") as f:
                header = f.metadata() or {}
                tensors = {k: f.get_tensor(k) for k in f.keys()}
        except (SafetensorError, OSError, ValueError) as err:
            raise ReqibaFileError(f"{p} is not a valid safetensors file: {err}") from None
        try:
            record = json.loads(header[METADATA_KEY])
        except (KeyError, json.JSONDecodeError):
            raise ReqibaFileError(f"{p} has no '{METADATA_KEY}' JSON metadata: not a prior-classifier file") from None
        if record.get("format") != FORMAT or record.get("version") != FORMAT_VERSION:
            raise ReqibaFileError(
                f"{p} holds format={record.get('format')!r} version={record.get('version')!r}: "
                f"expected format={FORMAT!r} version={FORMAT_VERSION}"
            )
        try:
            model = cls(int(record["n_candidates"]), int(record["n_nearest"]), int(record["hidden"]))
        except KeyError as err:
            raise ReqibaFileError(f"{p} metadata lacks the field {err}") from None
        expected = model.state_dict()
        missing = sorted(set(expected) - set(tensors))
        extra = sorted(set(tensors) - set(expected))
        if missing or extra:
            raise ReqibaFileError(
                f"{p} does not match the classifier layout: missing tensors {missing}, unexpected {extra}"
            )
        for k, v in expected.items():
            if tuple(tensors[k].shape) != tuple(v.shape):
                raise ReqibaFileError(
                    f"{p}: tensor {k!r} has shape {tuple(tensors[k].shape)}, expected {tuple(v.shape)}"
                )
            if not torch.all(torch.isfinite(tensors[k])):
                raise ReqibaFileError(f"{p}: tensor {k!r} has non-finite values")
        model.load_state_dict(tensors)
        model.metadata = record
        return model.eval()
