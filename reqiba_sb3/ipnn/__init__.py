"""Offline training of the IPNN: Monte-Carlo dataset generation and supervised training.

The network itself is :class:`reqiba_sb3.policies.IPNN`. Names are imported lazily (importing
this package does not pull in the dataset generator or torch training code).
"""

from __future__ import annotations

from reqiba_sb3.lazy import lazy_getattr

_LAZY = {
    "IPNNDataset": "reqiba_sb3.ipnn.dataset",
    "generate_dataset": "reqiba_sb3.ipnn.dataset",
    "load_dataset": "reqiba_sb3.ipnn.dataset",
    "save_dataset": "reqiba_sb3.ipnn.dataset",
    "TrainResult": "reqiba_sb3.ipnn.training",
    "TrainSettings": "reqiba_sb3.ipnn.training",
    "evaluate": "reqiba_sb3.ipnn.training",
    "train_ipnn": "reqiba_sb3.ipnn.training",
}


__getattr__ = lazy_getattr("reqiba_sb3.ipnn", _LAZY)


__all__ = sorted(_LAZY)
