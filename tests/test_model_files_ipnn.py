"""A saved model reloads with bit-identical Q-values whatever its IPNN's architecture, features and BS height."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from model_file_crafting import CFG, TINY, observations, q_values, rewrite

from reqiba_sb3 import DoubleDQN, ReqibaConfig
from reqiba_sb3.ipnn.network import ipnn_digest
from reqiba_sb3.ipnn.weights import PAPER_ACTIVATIONS, PAPER_HIDDEN_SIZES, write_weights
from reqiba_sb3.model_files import ModelFileError, load_model, save_model
from reqiba_sb3.policies import IPNN
from reqiba_sb3.training import make_model

#: (features, hidden sizes, activations, BS height of the scenario and of the elevation features)
ARCHITECTURES = {
    "paper": ("paper", PAPER_HIDDEN_SIZES, PAPER_ACTIVATIONS, 30.0),
    "elevation": ("elevation", (16,), ("tanh",), 30.0),
    "elevation at 25 m": ("elevation", (12, 8), ("relu", "tanh"), 25.0),
}


def weights_file(
    path: Path, features: str, hidden: tuple, acts: tuple, bs_height_m: float
) -> tuple[Path, ReqibaConfig]:
    """A small IPNN weights file of that architecture (random weights, seed 7) and its scenario."""
    config = CFG.replace(bs_height_m=bs_height_m)
    torch.manual_seed(7)
    net = IPNN(hidden, acts, features, bs_height_m if features == "elevation" else None)
    with torch.no_grad():
        net.input_scale.uniform_(0.5, 2.0)
    tensors = {k: v.numpy() for k, v in net.state_dict().items()}
    write_weights(path, tensors, net.architecture, config, {"seed": 7, "note": "test weights"})
    return path, config.replace(ipnn_weights=str(path))


@pytest.mark.parametrize("name", list(ARCHITECTURES))
def test_every_ipnn_architecture_reloads_bit_identically(name: str, tmp_path: Path) -> None:
    features, hidden, acts, height = ARCHITECTURES[name]
    weights, config = weights_file(tmp_path / "w.safetensors", features, hidden, acts, height)
    model = make_model(config, preset_name="fast", overrides=TINY, seed=0)
    model.learn(2 * config.episode_steps)
    path = save_model(model, tmp_path / "m.zip")
    obs = observations(config)  # the env checks the scenario's weights file: before it goes
    weights.unlink()  # the model carries its IPNN
    want = q_values(model, obs)
    ipnn = model.q_net.features_extractor.ipnn
    for loaded in (load_model(path), DoubleDQN.load(path)):
        np.testing.assert_array_equal(q_values(loaded, obs), want, err_msg=name)
        for net in (loaded.q_net, loaded.q_net_target):
            got = net.features_extractor.ipnn
            assert got.architecture == ipnn.architecture and ipnn_digest(got) == ipnn_digest(ipnn)
            assert got.features == features and got.bs_height_m == (height if features == "elevation" else None)


def test_the_digest_covers_the_architecture(tmp_path: Path) -> None:
    """An architecture record changed under the same tensors (another BS height) is refused, not used."""
    _, config = weights_file(tmp_path / "w.safetensors", *ARCHITECTURES["elevation"])
    path = save_model(make_model(config, preset_name="fast", overrides=TINY, seed=0), tmp_path / "m.zip")

    def other_height(info: dict) -> None:
        info["policy"]["kwargs"]["features_extractor_kwargs"]["saved_ipnn"]["architecture"]["bs_height_m"] = 40.0

    with pytest.raises(ModelFileError, match=r"rebuilt from saved_ipnn .* holds other tensors"):
        load_model(rewrite(path, tmp_path / "bad.zip", info=other_height))
