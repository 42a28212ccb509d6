"""Training REQIBA and its ablations on ``Reqiba-v0`` (the Python API behind ``reqiba train``)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from reqiba_sb3.algorithms import DoubleDQN
from reqiba_sb3.callbacks import ReqibaMetricsCallback
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.policies.extractors import INTERFERENCE_MODES
from reqiba_sb3.threads import torch_threads as limit_torch_threads
from reqiba_sb3.training.presets import preset

#: The paper's names of the variants (interference input of the extractor).
VARIANT_LABELS = {"ipnn": "IPNN+DDQN", "none": "DDQN (No Int.)", "raw": "DDQN (With Int.)"}


@dataclass
class TrainResult:
    """What a training run produced.

    :param model: the trained model.
    :param episodes: per-episode summaries (``info["reqiba_episode"]``) in training order.
    :param model_path: where the model was saved, if it was.
    """

    model: DoubleDQN
    episodes: list[dict[str, float]] = field(default_factory=list)
    model_path: Path | None = None


def make_model(
    config: ReqibaConfig,
    *,
    preset_name: str = "paper",
    variant: str = "ipnn",
    seed: int = 0,
    n_envs: int = 1,
    tensorboard_log: str | os.PathLike[str] | None = None,
    overrides: dict[str, Any] | None = None,
    policy_kwargs: dict[str, Any] | None = None,
    verbose: int = 0,
) -> DoubleDQN:
    """A :class:`DoubleDQN` with :class:`ReqibaPolicy` on ``n_envs`` copies of ``Reqiba-v0``.

    :param config: scenario configuration of the training envs.
    :param preset_name: hyperparameter preset (:mod:`reqiba_sb3.training.presets`).
    :param variant: interference input: "ipnn" (REQIBA), "none" or "raw" (the paper's ablations).
    :param seed: seed of the model and of the envs (env i is seeded ``seed + i``).
    :param n_envs: parallel envs (in-process ``DummyVecEnv``).
    :param tensorboard_log: TensorBoard directory (None: no TensorBoard).
    :param overrides: DoubleDQN keyword arguments replacing the preset's.
    :param policy_kwargs: extra ``ReqibaPolicy`` keyword arguments.
    :param verbose: SB3 verbosity.
    """
    if variant not in INTERFERENCE_MODES:
        raise ValueError(f"variant={variant!r} is invalid: allowed {list(INTERFERENCE_MODES)}")
    if not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"n_envs={n_envs!r} is invalid: allowed an integer >= 1")
    _, kwargs = preset(preset_name)
    kwargs.update(overrides or {})
    pk = dict(policy_kwargs or {})
    extractor_kwargs = dict(pk.pop("features_extractor_kwargs", {}) or {})
    extractor_kwargs["interference"] = variant
    pk["features_extractor_kwargs"] = extractor_kwargs
    env = make_vec_env("reqiba_sb3:Reqiba-v0", n_envs=n_envs, seed=seed, env_kwargs=config.to_dict())
    model = DoubleDQN(
        "ReqibaPolicy",
        env,
        policy_kwargs=pk,
        seed=seed,
        tensorboard_log=None if tensorboard_log is None else str(tensorboard_log),
        verbose=verbose,
        **kwargs,
    )
    # The scenario the model carries (reqiba_sb3.model_files.save_model writes it into the file).
    model.reqiba_config = config.to_dict()
    model.reqiba_interference = variant
    return model


def train(
    config: ReqibaConfig,
    *,
    episodes: int | None = None,
    preset_name: str = "paper",
    variant: str = "ipnn",
    seed: int = 0,
    n_envs: int = 1,
    tensorboard_log: str | os.PathLike[str] | None = None,
    tb_log_name: str = "reqiba",
    output: str | os.PathLike[str] | None = None,
    overrides: dict[str, Any] | None = None,
    policy_kwargs: dict[str, Any] | None = None,
    callbacks: Sequence[BaseCallback] = (),
    progress_bar: bool = False,
    torch_threads: int | None = 1,
    verbose: int = 0,
) -> TrainResult:
    """Train for ``episodes`` episodes (default: the preset's) and optionally save the model.

    Every finished episode's summary is recorded (and logged to TensorBoard under ``reqiba/`` when
    ``tensorboard_log`` is set) by a :class:`ReqibaMetricsCallback`. The model is saved atomically
    to ``output`` (a temporary file renamed into place), so a failed run leaves no partial file.

    :param config: scenario configuration.
    :param episodes: training episodes (summed over envs); None for the preset's number.
    :param output: path of the saved model (``.zip``), or None.
    :param callbacks: further SB3 callbacks.
    :param progress_bar: show SB3's progress bar.
    :param torch_threads: torch threads during training (None: torch's default). One thread is
        the fastest for these small networks and avoids oversubscribing shared machines.
    :return: the model, the episode summaries and the saved path.

    Other parameters as in :func:`make_model`.
    """
    default_episodes, _ = preset(preset_name)
    episodes = default_episodes if episodes is None else episodes
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} is invalid: allowed an integer >= 1")
    model = make_model(
        config,
        preset_name=preset_name,
        variant=variant,
        seed=seed,
        n_envs=n_envs,
        tensorboard_log=tensorboard_log,
        overrides=overrides,
        policy_kwargs=policy_kwargs,
        verbose=verbose,
    )
    metrics = ReqibaMetricsCallback()
    with limit_torch_threads(torch_threads):
        model.learn(
            total_timesteps=episodes * config.episode_steps,
            callback=[metrics, *callbacks],
            tb_log_name=tb_log_name,
            progress_bar=progress_bar,
        )
    result = TrainResult(model=model, episodes=list(metrics.history))
    if output is not None:
        result.model_path = save_model(model, output)
    return result


def save_model(model: DoubleDQN, path: str | os.PathLike[str]) -> Path:
    """Save ``model`` to ``path`` atomically with its scenario and weights files (``.zip`` appended if
    there is no suffix): :func:`reqiba_sb3.model_files.save_model`."""
    from reqiba_sb3 import model_files

    return model_files.save_model(model, path)
