"""The prior static solution of Galkin et al. 2020: a supervised classifier over the candidate slots.

- :mod:`~reqiba_sb3.baselines.prior.features`: input features from observation arrays (NumPy only).
- :mod:`~reqiba_sb3.baselines.prior.dataset`: seeded Monte-Carlo dataset generator.
- :mod:`~reqiba_sb3.baselines.prior.model`: the MLP (torch) and its safetensors weights file.
- :mod:`~reqiba_sb3.baselines.prior.train`: supervised training and held-out report.

The torch-based modules are imported on first attribute access.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "PriorClassifier": "reqiba_sb3.baselines.prior.model",
    "default_weights_path": "reqiba_sb3.baselines.prior.model",
    "PriorDataset": "reqiba_sb3.baselines.prior.dataset",
    "generate_prior_dataset": "reqiba_sb3.baselines.prior.dataset",
    "PriorReport": "reqiba_sb3.baselines.prior.train",
    "train_prior": "reqiba_sb3.baselines.prior.train",
    "prior_features": "reqiba_sb3.baselines.prior.features",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'reqiba_sb3.baselines.prior' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


__all__ = sorted(_LAZY)
