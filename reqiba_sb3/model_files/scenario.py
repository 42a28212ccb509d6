"""The scenario of a model: recorded on it, read from it, and compared.

A model carries the scenario it is trained on (``model.reqiba_config``, ``model.reqiba_interference``),
which :func:`reqiba_sb3.model_files.save_model` writes into the model file and the loader sets again;
:func:`scenario_differences` names the fields in which two scenarios differ (``reqiba evaluate``
refuses to play a model on another scenario unless allowed).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
from collections.abc import Mapping
from typing import Any

from reqiba_sb3.common.errors import ReqibaFileError, ReqibaValueError, shorten
from reqiba_sb3.common.file_reading import read_bytes
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.config.variants import INTERFERENCE_MODES
from reqiba_sb3.ipnn.weights import EMBEDDED_PREFIX, MAX_WEIGHTS_BYTES, default_weights_path

__all__ = ["attach_scenario", "model_scenario", "scenario_differences", "shipped_weights_digest"]


def attach_scenario(model: Any, config: ReqibaConfig, interference: str) -> None:
    """Record on ``model`` the scenario it is trained on, which :func:`save_model` writes into the file.

    :param model: an SB3 algorithm.
    :param config: its training scenario.
    :param interference: its extractor's interference mode (:data:`~reqiba_sb3.config.variants.INTERFERENCE_MODES`).
    """
    if interference not in INTERFERENCE_MODES:
        raise ReqibaValueError(f"interference={shorten(interference)} is invalid: allowed {list(INTERFERENCE_MODES)}")
    model.reqiba_config = config.to_dict()
    model.reqiba_interference = interference


def model_scenario(model: Any) -> tuple[ReqibaConfig | None, str | None]:
    """``(config, interference)`` of a model in memory.

    The config is ``model.reqiba_config`` (set by :func:`attach_scenario`, ``make_model`` and the
    loader) or else the ``config`` of the model's envs (when they are all ``Reqiba-v0`` with one
    config); the interference mode is ``model.reqiba_interference`` or else the REQIBA extractor's.
    Either is None when unknown.
    """
    # Imported where used: it imports torch, which importing this module must not (the torch-free import).
    from reqiba_sb3.policies.dqn_policy import features_extractor_of

    stored = getattr(model, "reqiba_config", None)
    config: ReqibaConfig | None
    if isinstance(stored, ReqibaConfig | Mapping):
        config = stored if isinstance(stored, ReqibaConfig) else ReqibaConfig.from_dict(stored)
    else:
        configs = _env_configs(model)
        config = configs[0] if configs and all(c == configs[0] for c in configs) else None
    interference = getattr(model, "reqiba_interference", None)
    interference = interference or getattr(features_extractor_of(model), "interference", None)
    return config, interference if interference in INTERFERENCE_MODES else None


def _env_configs(model: Any) -> list[ReqibaConfig]:
    env = model.get_env() if hasattr(model, "get_env") else None
    try:
        configs = env.get_attr("config") if env is not None else []
    except (AttributeError, TypeError):
        return []
    return configs if all(isinstance(c, ReqibaConfig) for c in configs) else []


def scenario_differences(a: ReqibaConfig, b: ReqibaConfig) -> dict[str, tuple[Any, Any]]:
    """Fields whose values differ, ``field -> (a's, b's)``; ``ipnn_weights`` compared by the
    weights' digest (None = the shipped file), so a model's embedded copy equals the original file."""
    out: dict[str, tuple[Any, Any]] = {}
    for f in dataclasses.fields(ReqibaConfig):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if x != y and not (f.name == "ipnn_weights" and _weights_digest(x) == _weights_digest(y)):
            out[f.name] = (x, y)
    return out


def _weights_digest(value: str | None) -> str:
    if value is not None and value.startswith(EMBEDDED_PREFIX):
        return value.removeprefix(EMBEDDED_PREFIX)
    if value is None:
        return shipped_weights_digest()
    try:  # within the weights file's limit, regular files only (a FIFO or /proc file is not opened)
        return hashlib.sha256(read_bytes(value, MAX_WEIGHTS_BYTES, "IPNN weights file")).hexdigest()
    except ReqibaFileError:
        return f"unreadable:{value}"


@functools.cache
def shipped_weights_digest() -> str:
    """SHA-256 (hex) of the IPNN weights file shipped with the package."""
    return hashlib.sha256(read_bytes(default_weights_path(), MAX_WEIGHTS_BYTES, "IPNN weights file")).hexdigest()
