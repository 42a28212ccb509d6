"""The IPNN as a model: its weights file format (:mod:`~reqiba_sb3.ipnn.weights`, torch-free), NumPy inference
(:mod:`~reqiba_sb3.ipnn.inference`, used by the env) and the torch network (:mod:`~reqiba_sb3.ipnn.network`,
used by the policy). Its offline training (Monte-Carlo dataset, supervised fit) is in
:mod:`reqiba_sb3.training`. Names are imported lazily (importing this package does not import torch).
"""

from __future__ import annotations

from reqiba_sb3.common.lazy import lazy_getattr

_LAZY = {
    "IPNNWeights": "reqiba_sb3.ipnn.weights",
    "IPNNWeightsError": "reqiba_sb3.ipnn.weights",
    "check_weights_file": "reqiba_sb3.ipnn.weights",
    "default_weights_path": "reqiba_sb3.ipnn.weights",
    "read_weights": "reqiba_sb3.ipnn.weights",
    "NumpyIPNN": "reqiba_sb3.ipnn.inference",
    "load_numpy_ipnn": "reqiba_sb3.ipnn.inference",
    "IPNN": "reqiba_sb3.ipnn.network",
}


__getattr__ = lazy_getattr("reqiba_sb3.ipnn", _LAZY)


__all__ = sorted(_LAZY)
