"""Helpers of the model-file tests: a small trained model, its Q-values, and crafted copies of its file.

The scenario and the training budget are this project's test choices (a model that trains in seconds).
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors

from reqiba_sb3 import DoubleDQN, ReqibaConfig
from reqiba_sb3.baselines import make_env
from reqiba_sb3.model_files import INFO_ENTRY, TENSORS_ENTRY
from reqiba_sb3.training import make_model

#: 12-decision episodes over a 3 km square with 20 interferers per candidate, the UAV at 50 m.
CFG = ReqibaConfig(area_m=3000.0, episode_steps=12, n_interferers=20, uav_height_m=50.0)
#: A replay buffer of 200 transitions, training from the 13th env step, batches of 8.
TINY = {"buffer_size": 200, "learning_starts": 12, "batch_size": 8}


def trained_model(config: ReqibaConfig = CFG, episodes: int = 3, **kwargs: Any) -> DoubleDQN:
    """A model of the "fast" preset trained ``episodes`` episodes on ``config`` (seed 0)."""
    model = make_model(config, preset_name="fast", overrides=TINY, seed=0, **kwargs)
    model.learn(episodes * config.episode_steps)
    return model


def observations(config: ReqibaConfig = CFG, n: int = 8) -> list[dict[str, np.ndarray]]:
    """``n`` observations of the episode of seed 5, the action cycling through the slots."""
    env = make_env(config)
    obs, _ = env.reset(seed=5)
    out = [obs]
    for t in range(n - 1):
        obs, *_ = env.step(t % config.n_candidates)
        out.append(obs)
    return out


def q_values(model: Any, obs: list[dict[str, np.ndarray]]) -> np.ndarray:
    """Online Q-values of each observation, shape (n, zeta)."""
    with torch.no_grad():
        return np.concatenate([model.q_net(model.policy.obs_to_tensor(o)[0]).numpy() for o in obs])


def rewrite(
    path: Path,
    out: Path,
    *,
    info: Callable[[dict[str, Any]], None] | None = None,
    tensors: Callable[[dict[str, torch.Tensor]], None] | None = None,
    entries: dict[str, bytes | None] | None = None,
    compression: int = zipfile.ZIP_DEFLATED,
) -> Path:
    """Copy a model zip, editing its ``reqiba.json`` (``info``) and policy tensors (``tensors``) in
    place, and replacing (bytes) or dropping (None) other entries."""
    edits = dict(entries or {})
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(out, "w", compression=compression) as dst:
        for name in src.namelist():
            blob = src.read(name)
            if name == INFO_ENTRY and info is not None:
                parsed = json.loads(blob)
                info(parsed)
                blob = json.dumps(parsed).encode()
            if name == TENSORS_ENTRY and tensors is not None:
                state = dict(load_tensors(blob))
                tensors(state)
                blob = save_tensors(state)
            if name in edits:
                replacement = edits.pop(name)
                if replacement is None:
                    continue
                blob = replacement
            dst.writestr(name, blob)
        for name, blob in edits.items():
            if blob is not None:
                dst.writestr(name, blob)
    return out


def info_of(path: Path) -> dict[str, Any]:
    """The ``reqiba.json`` of a model file."""
    with zipfile.ZipFile(path) as archive:
        return json.loads(archive.read(INFO_ENTRY))


class Payload:
    """Unpickling this creates ``marker`` (what a malicious entry would do, harmlessly)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Callable[..., Any], tuple[str, str]]:
        return open, (str(self.marker), "w")


def torch_payload(marker: Path) -> bytes:
    """A ``torch.save`` file whose unpickling creates ``marker``."""
    buf = io.BytesIO()
    torch.save({"q_net.x": Payload(marker)}, buf)
    return buf.getvalue()
