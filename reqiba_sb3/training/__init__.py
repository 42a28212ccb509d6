"""Training REQIBA and its ablations: presets, the Python API and the ``reqiba train`` command."""

from reqiba_sb3.training.presets import PRESETS, preset
from reqiba_sb3.training.train import TrainResult, make_model, save_model, train

__all__ = ["PRESETS", "TrainResult", "make_model", "preset", "save_model", "train"]
