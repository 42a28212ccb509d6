"""The prior static solution of Galkin et al. 2020: a supervised classifier over the candidate slots.

- :mod:`~reqiba_sb3.baselines.prior.features`: input features from observation arrays (NumPy only).
- :mod:`~reqiba_sb3.baselines.prior.dataset`: seeded Monte-Carlo dataset generator.
- :mod:`~reqiba_sb3.baselines.prior.model`: the MLP (torch) and its safetensors weights file.
- :mod:`~reqiba_sb3.baselines.prior.train`: supervised training and held-out report.

The torch-based modules are imported on first attribute access.
"""

from __future__ import annotations

from reqiba_sb3.common.lazy import lazy_getattr

_LAZY = {
    "PriorClassifier": "reqiba_sb3.baselines.prior.model",
    "default_prior_weights_path": "reqiba_sb3.baselines.prior.model",
    "PriorDataset": "reqiba_sb3.baselines.prior.dataset",
    "generate_prior_dataset": "reqiba_sb3.baselines.prior.dataset",
    "PriorReport": "reqiba_sb3.baselines.prior.train",
    "train_prior": "reqiba_sb3.baselines.prior.train",
    "prior_features": "reqiba_sb3.baselines.prior.features",
}


__getattr__ = lazy_getattr("reqiba_sb3.baselines.prior", _LAZY)


__all__ = sorted(_LAZY)
