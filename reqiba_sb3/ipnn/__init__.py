"""The IPNN outside the policy: its weights file format, torch-free inference, and its offline
training (Monte-Carlo dataset generation and supervised training).

The torch network is :class:`reqiba_sb3.policies.IPNN`; :mod:`reqiba_sb3.ipnn.weights` owns the
weights file format and :mod:`reqiba_sb3.ipnn.inference` evaluates a file with NumPy. Names are
imported lazily (importing this package imports neither torch nor the dataset generator).
"""

from __future__ import annotations

from reqiba_sb3.lazy import lazy_getattr

_LAZY = {
    "IPNNWeights": "reqiba_sb3.ipnn.weights",
    "IPNNWeightsError": "reqiba_sb3.ipnn.weights",
    "check_weights_file": "reqiba_sb3.ipnn.weights",
    "default_weights_path": "reqiba_sb3.ipnn.weights",
    "read_weights": "reqiba_sb3.ipnn.weights",
    "NumpyIPNN": "reqiba_sb3.ipnn.inference",
    "load_numpy_ipnn": "reqiba_sb3.ipnn.inference",
    "IPNNDataset": "reqiba_sb3.ipnn.dataset",
    "generate_dataset": "reqiba_sb3.ipnn.dataset",
    "load_dataset": "reqiba_sb3.ipnn.dataset",
    "save_dataset": "reqiba_sb3.ipnn.dataset",
    "IPNNTrainResult": "reqiba_sb3.ipnn.training",
    "TrainSettings": "reqiba_sb3.ipnn.training",
    "evaluate": "reqiba_sb3.ipnn.training",
    "train_ipnn": "reqiba_sb3.ipnn.training",
}


__getattr__ = lazy_getattr("reqiba_sb3.ipnn", _LAZY)


__all__ = sorted(_LAZY)
