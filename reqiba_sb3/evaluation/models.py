"""Trained SB3 models as association schemes, and the model-file loader."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from reqiba_sb3.baselines.base import Episode, PolicyScheme


def load_model(path: str | os.PathLike[str], device: str = "cpu") -> Any:
    """Load a trained model ``.zip`` with :class:`reqiba_sb3.DoubleDQN` (which also reads models saved
    by ``stable_baselines3.DQN``: for greedy evaluation the two are the same).

    :param path: the SB3 model file.
    :param device: torch device to load on.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"model file not found: {p}")
    from reqiba_sb3.algorithms import DoubleDQN

    return DoubleDQN.load(p, device=device)


class ModelScheme(PolicyScheme):
    """A trained policy (anything with SB3's ``predict(obs, deterministic=True)``) stepping the env.

    :param model: the policy or algorithm (e.g. from :func:`load_model`).
    :param label: its name in result tables.
    :param deterministic: use the greedy action (True, the held-out evaluation) or sample.
    """

    name: ClassVar[str] = "model"
    uses_torch: ClassVar[bool] = True

    def __init__(self, model: Any, label: str = "model", deterministic: bool = True) -> None:
        if not hasattr(model, "predict"):
            raise ValueError(f"model must have a predict(observation, deterministic=...) method, got {type(model)}")
        self.model = model
        self.label = label
        self.deterministic = deterministic

    @classmethod
    def from_file(cls, path: str | os.PathLike[str], label: str | None = None) -> ModelScheme:
        """Load a model file with :func:`load_model`; the label defaults to the file's stem."""
        return cls(load_model(path), label or Path(path).stem)

    def start_episode(self, episode: Episode) -> None:
        env_shapes = _shapes(episode.env.observation_space)
        model_space = getattr(self.model, "observation_space", None)
        if model_space is not None and _shapes(model_space) != env_shapes:
            raise ValueError(
                f"model {self.label!r} was trained on observations {_shapes(model_space)}, the evaluation env has "
                f"{env_shapes}: evaluate it with the n_candidates and n_interferers it was trained with"
            )

    def predict(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        action, _ = self.model.predict(observation, deterministic=self.deterministic)
        return int(np.asarray(action).reshape(()))


def _shapes(space: Any) -> dict[str, tuple[int, ...]] | tuple[int, ...] | None:
    """Key -> shape of a Dict space (the shape of any other space)."""
    spaces = getattr(space, "spaces", None)
    if isinstance(spaces, dict):
        return {k: tuple(v.shape) for k, v in spaces.items()}
    return tuple(space.shape) if getattr(space, "shape", None) is not None else None
