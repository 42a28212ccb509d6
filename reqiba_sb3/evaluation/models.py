"""Trained SB3 models as association schemes, and the scenario a model is evaluated on.

A model file carries its training scenario (:mod:`reqiba_sb3.model_files`). A model is evaluated
on that scenario unless told otherwise: :class:`ModelScheme` refuses episodes of another scenario
(naming the differing fields) unless ``allow_config_change=True``, and :func:`evaluation_config`
picks the scenario of an evaluation run from its models and what was asked (``reqiba evaluate``
calls it; ``--allow-config-change`` is its ``allow_config_change``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np

from reqiba_sb3.baselines.base import Episode, PolicyScheme
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.ipnn.weights import IPNNWeightsError
from reqiba_sb3.ipnn.weights import check_config as check_ipnn_config
from reqiba_sb3.model_files import load_model, load_model_file, model_scenario, scenario_differences

__all__ = ["ModelScheme", "Predictor", "describe_scenario", "evaluation_config", "load_model"]

_HOW_TO_PROCEED = (
    "evaluate it on its own scenario (reqiba evaluate uses the models' scenario when no --config, --env or field "
    "flag is given), or allow the change: allow_config_change=True (reqiba evaluate --allow-config-change)"
)


class Predictor(Protocol):
    """What :class:`ModelScheme` plays: SB3's ``predict`` (an algorithm or a policy)."""

    def predict(self, observation: Any, *args: Any, **kwargs: Any) -> Any: ...


class ModelScheme(PolicyScheme):
    """A trained policy (anything with SB3's ``predict(obs, deterministic=True)``) stepping the env.

    :param model: the policy or algorithm (e.g. from :func:`load_model`).
    :param label: its name in result tables.
    :param deterministic: use the greedy action (True, the held-out evaluation) or sample.
    :param config: the scenario the model was trained on; None takes the model's own
        (:func:`~reqiba_sb3.model_files.model_scenario`: ``model.reqiba_config``, set by ``make_model``
        and the loaders, else its envs' config), which may be unknown.
    :param allow_config_change: play the model on episodes of another scenario; by default
        :meth:`start_episode` refuses them, naming the differing fields (a model whose scenario is
        unknown is not checked here; :func:`evaluation_config` refuses it).
    :param source: the model file, named in messages.
    """

    name: ClassVar[str] = "model"
    uses_torch: ClassVar[bool] = True

    def __init__(
        self,
        model: Any,
        label: str = "model",
        deterministic: bool = True,
        *,
        config: ReqibaConfig | None = None,
        allow_config_change: bool = False,
        source: str | os.PathLike[str] | None = None,
    ) -> None:
        if not hasattr(model, "predict"):
            raise ReqibaValueError(
                f"model must have a predict(observation, deterministic=...) method, got {type(model)}"
            )
        if config is not None and not isinstance(config, ReqibaConfig):
            raise ReqibaValueError(f"config must be a ReqibaConfig or None, got {type(config).__name__}")
        self.model = model
        self.label = label
        self.deterministic = deterministic
        self.config: ReqibaConfig | None = config if config is not None else model_scenario(model)[0]
        self.allow_config_change = bool(allow_config_change)
        self.source = None if source is None else Path(source)
        self._checked: set[ReqibaConfig] = set()
        self._checked_channel: set[ReqibaConfig] = set()

    @classmethod
    def from_file(
        cls,
        path: str | os.PathLike[str],
        label: str | None = None,
        *,
        allow_config_change: bool = False,
        device: str = "cpu",
    ) -> ModelScheme:
        """Load a model file with :func:`load_model` (no code from the file runs; a bad file raises one
        :class:`~reqiba_sb3.common.errors.ReqibaFileError` naming it); the label defaults to the file's stem,
        the scenario is the one the file carries."""
        model, info = load_model_file(path, device=device)
        scheme = cls(model, label or Path(path).stem, allow_config_change=allow_config_change, source=path)
        scheme.config = info.config  # what the file carries
        return scheme

    @property
    def description(self) -> str:
        """``model 'label' (file)`` for messages."""
        return f"model {self.label!r}" + (f" ({self.source})" if self.source is not None else "")

    def check_config(self, config: ReqibaConfig) -> None:
        """Refuse ``config`` if it is not the model's scenario (unless ``allow_config_change``).

        :raises ValueError: naming each differing field with the model's and the given value.
        """
        if self.config is None or self.allow_config_change or config in self._checked:
            return
        diffs = scenario_differences(self.config, config)
        if diffs:
            raise ReqibaValueError(
                f"{self.description} was trained on another scenario than the evaluation's: {_diff_text(diffs)}; "
                + _HOW_TO_PROCEED
            )
        self._checked.add(config)

    def check_ipnn_channel(self, config: ReqibaConfig) -> None:
        """Refuse ``config`` if the model's frozen IPNN was trained for another channel (even with
        ``allow_config_change``: its interference estimates would be wrong), naming the fields and
        the commands that train matching weights and a matching model.

        :raises ValueError: (an ``IPNNWeightsError``) on a channel mismatch.
        """
        # Imported where used: it imports torch, which importing this module must not (the torch-free import).
        from reqiba_sb3.policies.dqn_policy import features_extractor_of

        extractor = features_extractor_of(self.model)
        ipnn = getattr(extractor, "ipnn", None)
        trained_for = getattr(ipnn, "metadata", {}).get("config") if ipnn is not None else None
        if trained_for is None:
            return
        try:
            check_ipnn_config(str(getattr(ipnn, "metadata", {}).get("path", "?"))[:200], trained_for, config)
        except IPNNWeightsError as err:
            raise IPNNWeightsError(
                f"{self.description} cannot be evaluated on this scenario: its frozen IPNN {err.problem}; then "
                "train a model on this scenario with them (reqiba train --env ipnn_weights=...)",
                path=err.path,
                problem=err.problem,
            ) from None

    def start_episode(self, episode: Episode) -> None:
        env_shapes = _shapes(episode.env.observation_space)
        model_space = getattr(self.model, "observation_space", None)
        if model_space is not None and _shapes(model_space) != env_shapes:
            raise ReqibaValueError(
                f"model {self.label!r} was trained on observations {_shapes(model_space)}, the evaluation env has "
                f"{env_shapes}: evaluate it with the n_candidates and n_interferers it was trained with"
            )
        self.check_config(episode.config)
        if episode.config not in self._checked_channel:
            self.check_ipnn_channel(episode.config)
            self._checked_channel.add(episode.config)

    def predict(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        action, _ = self.model.predict(observation, deterministic=self.deterministic)
        return int(np.asarray(action).reshape(()))


def evaluation_config(
    models: Sequence[ModelScheme],
    requested: ReqibaConfig | Mapping[str, Any] | None = None,
    *,
    allow_config_change: bool = False,
) -> ReqibaConfig:
    """The scenario to evaluate ``models`` (and the baselines beside them) on.

    - ``requested`` None or empty: the models' own scenario (the paper's defaults when there is no
      model); models trained on different scenarios are refused (evaluate them in separate runs).
    - a mapping of fields (e.g. the ``--env``/``--config``/field-flag values a user gave): the
      models' own scenario with those fields changed.
    - a :class:`ReqibaConfig`: that scenario.

    Unless ``allow_config_change``, a result that differs from a model's scenario is refused with a
    ``ValueError`` naming the model, the file and each differing field, and so is a model whose
    file carries no scenario (it cannot be checked). With ``allow_config_change`` every model's
    :attr:`ModelScheme.allow_config_change` is set, so it plays the returned scenario.

    :param models: the model schemes of the run.
    :param requested: what the user asked for (see above).
    :param allow_config_change: evaluate models on a scenario other than their own.
    :return: the scenario of the run.
    """
    known = [m for m in models if m.config is not None]
    if isinstance(requested, ReqibaConfig):
        target, asked = requested, "the given scenario"
    elif requested is not None and not isinstance(requested, Mapping):
        raise ReqibaValueError(
            f"requested must be None, a mapping of ReqibaConfig fields or a ReqibaConfig, got {requested!r}"
        )
    else:
        base = _common_config(known)
        fields = dict(requested or {})
        target = base.replace(**fields) if fields else base
        asked = "the given scenario" if fields else ("the models' scenario" if known else "the paper's defaults")
    if not allow_config_change:
        for m in models:
            if m.config is None:
                raise ReqibaValueError(
                    f"{m.description} carries no scenario (a model in memory without reqiba_config, nor "
                    f"Reqiba-v0 envs), so it cannot be checked against {asked}: to evaluate it there, "
                    "allow_config_change=True (reqiba evaluate --allow-config-change); to store its scenario, "
                    "save it with reqiba_sb3.model_files.save_model after setting "
                    "attach_scenario(model, config, interference)"
                )
            m.check_config(target)
    else:
        for m in models:
            m.allow_config_change = True
    return target


def describe_scenario(config: ReqibaConfig) -> str:
    """``"paper defaults"`` or the fields that differ from them, e.g. ``"uav_height_m=50.0, episode_steps=20"``."""
    diffs = scenario_differences(ReqibaConfig(), config)
    return ", ".join(f"{k}={b!r}" for k, (_, b) in diffs.items()) or "paper defaults"


def _common_config(models: Sequence[ModelScheme]) -> ReqibaConfig:
    """The one scenario of ``models`` (paper defaults if none); several are refused, naming the fields."""
    if not models:
        return ReqibaConfig()
    first = models[0]
    assert first.config is not None
    for other in models[1:]:
        assert other.config is not None
        diffs = scenario_differences(first.config, other.config)
        if diffs:
            text = "; ".join(f"{k}: {first.label!r} {a!r}, {other.label!r} {b!r}" for k, (a, b) in diffs.items())
            raise ReqibaValueError(
                f"{first.description} and {other.description} were trained on different scenarios ({text}): "
                "evaluate them in separate runs, or give one full scenario (a ReqibaConfig; reqiba evaluate "
                "--config FILE) with allow_config_change=True (--allow-config-change)"
            )
    return first.config


def _diff_text(diffs: Mapping[str, tuple[Any, Any]]) -> str:
    return "; ".join(f"{k}: model {a!r}, evaluation {b!r}" for k, (a, b) in diffs.items())


def _shapes(space: Any) -> dict[str, tuple[int, ...]] | tuple[int, ...] | None:
    """Key -> shape of a Dict space (the shape of any other space)."""
    spaces = getattr(space, "spaces", None)
    if isinstance(spaces, dict):
        return {k: tuple(v.shape) for k, v in spaces.items()}
    return tuple(space.shape) if getattr(space, "shape", None) is not None else None
