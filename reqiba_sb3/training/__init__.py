"""Training REQIBA and its ablations: presets, the Python API and the ``reqiba train`` command."""

from reqiba_sb3.training.presets import PRESETS, Preset, get_preset, preset
from reqiba_sb3.training.train import (
    TrainingPlan,
    TrainResult,
    build_model,
    make_model,
    plan_training,
    run_training,
    save_model,
    train,
)

__all__ = [
    "PRESETS",
    "Preset",
    "TrainResult",
    "TrainingPlan",
    "build_model",
    "get_preset",
    "make_model",
    "plan_training",
    "preset",
    "run_training",
    "save_model",
    "train",
]
