"""REQIBA for Gymnasium and Stable-Baselines3.

``import reqiba_sb3`` registers the ``Reqiba-v0`` environment (without importing torch). The
torch-based parts (``DoubleDQN``, policies, callbacks) are imported on first attribute access.
"""

from __future__ import annotations

from reqiba_sb3.common.lazy import lazy_getattr
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.registration import ENV_ID, register_envs

__version__ = "0.1.0"

register_envs()

# Lazy attributes: name -> module that defines it (imported on first use, they need torch).
_LAZY = {
    "DoubleDQN": "reqiba_sb3.algorithms",
    "ReqibaPolicy": "reqiba_sb3.policies",
    "ReqibaExtractor": "reqiba_sb3.policies",
    "IPNN": "reqiba_sb3.policies",
    "ReqibaMetricsCallback": "reqiba_sb3.callbacks",
    "ReqibaEvalCallback": "reqiba_sb3.callbacks",
}


__getattr__ = lazy_getattr("reqiba_sb3", _LAZY)


__all__ = ["ENV_ID", "ReqibaConfig", "__version__", "register_envs", *_LAZY]
