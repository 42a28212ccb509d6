"""Training REQIBA and its ablations on ``Reqiba-v0`` (the Python API behind ``reqiba train``).

A learned variant is named by its interference input, ``interference`` ("ipnn" = REQIBA, "none",
"raw"; :mod:`reqiba_sb3.config.variants`). Before anything is built, the DoubleDQN keywords and policy
kwargs are checked (:mod:`reqiba_sb3.algorithms.hyperparams`), the REQIBA extractor is given the
scenario config so that IPNN weights trained for another channel are refused
(:class:`~reqiba_sb3.policies.IPNNWeightsError`), the replay buffer must fit the memory budget,
and a run too short for a single gradient step warns (:class:`NoTrainingWarning`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from reqiba_sb3 import model_files
from reqiba_sb3.algorithms import DoubleDQN, ReqibaVecEnv
from reqiba_sb3.algorithms.hyperparams import (
    check_hyperparams,
    check_policy_kwargs,
    warn_if_untrained,
)
from reqiba_sb3.callbacks import ReqibaEvalCallback, ReqibaMetricsCallback
from reqiba_sb3.callbacks.progress import learn_progress_callback
from reqiba_sb3.common.checks import check_int, check_seed
from reqiba_sb3.common.errors import ReqibaError, ReqibaFileError, ReqibaValueError, shorten
from reqiba_sb3.common.process import limit_torch_threads
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.config.bounds import MEMORY_BUDGET_BYTES, episode_memory_bytes
from reqiba_sb3.config.variants import check_interference
from reqiba_sb3.envs.reqiba_env import ReqibaEnv
from reqiba_sb3.ipnn.inference import check_scenario_weights
from reqiba_sb3.model_files.archive import check_saveable
from reqiba_sb3.model_files.size import TRAINING_COPIES, check_optimizer, check_policy_size
from reqiba_sb3.policies.dqn_policy import ReqibaPolicy
from reqiba_sb3.policies.extractors import ReqibaExtractor
from reqiba_sb3.training.presets import Preset, get_preset

#: Most parallel training envs (ours: far above the cores of a machine; each env holds its episode).
MAX_N_ENVS = 256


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


@dataclass(frozen=True)
class TrainingPlan:
    """The checked arguments of one training run (:func:`plan_training`): what :func:`build_model` and
    :func:`run_training` build and run from, without checking them again.

    :param config: scenario configuration of the training envs.
    :param preset: the hyperparameter preset.
    :param interference: the learned variant (:mod:`reqiba_sb3.config.variants`).
    :param seed: seed of the model and of the envs (env i is seeded ``seed + i``).
    :param n_envs: parallel envs.
    :param episodes: training episodes (summed over envs).
    :param hyperparams: the checked DoubleDQN keyword arguments (the preset's with the overrides).
    :param policy_kwargs: the checked ``ReqibaPolicy`` keyword arguments (with the REQIBA extractor's
        interference mode, IPNN weights and scenario when it is the extractor).
    """

    config: ReqibaConfig
    preset: Preset
    interference: str
    seed: int
    n_envs: int
    episodes: int
    hyperparams: dict[str, Any]
    policy_kwargs: dict[str, Any]


def plan_training(
    config: ReqibaConfig,
    *,
    preset_name: str = "paper",
    interference: str = "ipnn",
    seed: int = 0,
    n_envs: int = 1,
    episodes: int | None = None,
    overrides: dict[str, Any] | None = None,
    policy_kwargs: dict[str, Any] | None = None,
) -> TrainingPlan:
    """Check every argument of a training run once, before anything is built.

    Parameters as in :func:`make_model` and :func:`train` (``episodes``: None for the preset's).

    :raises ValueError: a bad argument, or a replay buffer over the memory budget.
    :raises IPNNWeightsError: the scenario's IPNN weights file is unreadable or trained for another channel.
    """
    interference = check_interference(interference)
    found = get_preset(preset_name)
    episodes = found.episodes if episodes is None else episodes
    check_int("episodes", episodes, 1)
    check_n_envs(n_envs, config)
    check_seed("seed", seed, n_envs)
    hyperparams = check_hyperparams(found.hyperparams_with(overrides))
    check_scenario_weights(config)  # the scenario's file (the extractor checks its own against the channel)
    pk = check_policy_kwargs(found.policy_kwargs_with(policy_kwargs))
    if _is_reqiba_extractor(pk):
        pk = _reqiba_extractor_kwargs(pk, interference, config)
    # The networks measured on the meta device (whatever the extractor and head), before any is allocated.
    spaces = ReqibaEnv(config)
    check_policy_size(ReqibaPolicy, pk, spaces, MEMORY_BUDGET_BYTES, "policy_kwargs", copies=TRAINING_COPIES)
    check_optimizer(pk, "policy_kwargs")
    return TrainingPlan(config, found, interference, seed, n_envs, episodes, hyperparams, pk)


def build_model(
    plan: TrainingPlan, *, tensorboard_log: str | os.PathLike[str] | None = None, verbose: int = 0
) -> DoubleDQN:
    """The :class:`DoubleDQN` of a checked plan (:func:`make_model` without the checks).

    :param plan: the run's checked arguments (:func:`plan_training`).
    :param tensorboard_log: TensorBoard directory (None: no TensorBoard).
    :param verbose: SB3 verbosity.
    """
    env = make_vec_env(
        "reqiba_sb3:Reqiba-v0",
        n_envs=plan.n_envs,
        seed=plan.seed,
        env_kwargs={"config": plan.config},
        vec_env_cls=ReqibaVecEnv,
    )
    # DoubleDQN decides what its replay buffer stores, and refuses one above the budget before allocating it.
    model = DoubleDQN(
        "ReqibaPolicy",
        env,
        replay_memory_budget=MEMORY_BUDGET_BYTES,
        policy_kwargs=plan.policy_kwargs,
        seed=plan.seed,
        tensorboard_log=None if tensorboard_log is None else str(tensorboard_log),
        verbose=verbose,
        **plan.hyperparams,
    )
    model_files.attach_scenario(
        model, plan.config, plan.interference
    )  # saved with the model (evaluation rebuilds the env)
    return model


def make_model(
    config: ReqibaConfig,
    *,
    preset_name: str = "paper",
    interference: str = "ipnn",
    seed: int = 0,
    n_envs: int = 1,
    tensorboard_log: str | os.PathLike[str] | None = None,
    overrides: dict[str, Any] | None = None,
    policy_kwargs: dict[str, Any] | None = None,
    verbose: int = 0,
) -> DoubleDQN:
    """A :class:`DoubleDQN` with :class:`ReqibaPolicy` on ``n_envs`` copies of ``Reqiba-v0``.

    :param config: scenario configuration of the training envs. The REQIBA extractor gets it (and
        ``config.ipnn_weights``) and refuses IPNN weights trained for another channel.
    :param preset_name: hyperparameter preset (:mod:`reqiba_sb3.training.presets`).
    :param interference: the learned variant: "ipnn" (REQIBA), "none" or "raw" (the paper's
        ablations), see :mod:`reqiba_sb3.config.variants`.
    :param seed: seed of the model and of the envs (env i is seeded ``seed + i``), >= 0.
    :param n_envs: parallel envs (in-process :class:`~reqiba_sb3.algorithms.ReqibaVecEnv`, SB3's
        ``DummyVecEnv`` without its per-step copy of the infos), >= 1.
    :param tensorboard_log: TensorBoard directory (None: no TensorBoard).
    :param overrides: DoubleDQN keyword arguments replacing the preset's (checked: unknown names
        and values of the wrong type or range are refused).
    :param policy_kwargs: extra ``ReqibaPolicy`` keyword arguments (checked likewise), over those the
        preset sets (:attr:`~reqiba_sb3.training.presets.Preset.policy_kwargs`).
    :param verbose: SB3 verbosity.
    :raises ValueError: a bad argument, or a replay buffer over the memory budget.
    :raises IPNNWeightsError: the IPNN weights were trained for another channel than ``config``'s.
    """
    plan = plan_training(
        config,
        preset_name=preset_name,
        interference=interference,
        seed=seed,
        n_envs=n_envs,
        overrides=overrides,
        policy_kwargs=policy_kwargs,
    )
    return build_model(plan, tensorboard_log=tensorboard_log, verbose=verbose)


def train(
    config: ReqibaConfig,
    *,
    episodes: int | None = None,
    preset_name: str = "paper",
    interference: str = "ipnn",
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
    A run that ends before its first gradient step (``episodes * episode_steps`` not past
    ``learning_starts``) warns with :class:`~reqiba_sb3.algorithms.hyperparams.NoTrainingWarning`.

    :param config: scenario configuration.
    :param episodes: training episodes (summed over envs), >= 1; None for the preset's number.
    :param output: path of the saved model (``.zip``), or None.
    :param callbacks: further SB3 callbacks.
    :param progress_bar: show SB3's progress bar.
    :param torch_threads: torch threads during training (None: torch's default). One thread is
        the fastest for these small networks and avoids oversubscribing shared machines.
    :return: the model, the episode summaries and the saved path.

    Other parameters as in :func:`make_model`.
    """
    plan = plan_training(
        config,
        preset_name=preset_name,
        interference=interference,
        seed=seed,
        n_envs=n_envs,
        episodes=episodes,
        overrides=overrides,
        policy_kwargs=policy_kwargs,
    )
    warn_if_untrained(plan.hyperparams, plan.episodes, config.episode_steps, n_envs)
    return run_training(
        plan,
        tensorboard_log=tensorboard_log,
        tb_log_name=tb_log_name,
        output=output,
        callbacks=callbacks,
        progress_bar=progress_bar,
        torch_threads=torch_threads,
        verbose=verbose,
    )


def run_training(
    plan: TrainingPlan,
    *,
    tensorboard_log: str | os.PathLike[str] | None = None,
    tb_log_name: str = "reqiba",
    output: str | os.PathLike[str] | None = None,
    callbacks: Sequence[BaseCallback] = (),
    progress_bar: bool = False,
    torch_threads: int | None = 1,
    verbose: int = 0,
) -> TrainResult:
    """:func:`train` of a checked plan (:func:`plan_training`): no check again, and no
    :class:`~reqiba_sb3.algorithms.hyperparams.NoTrainingWarning` (the caller warns where it wants).

    Parameters as in :func:`train`.
    """
    model = build_model(plan, tensorboard_log=tensorboard_log, verbose=verbose)
    if output is not None:  # a model whose settings cannot be saved is refused now, not after training
        check_saveable(model)
    evaluating = any(isinstance(c, ReqibaEvalCallback) for c in callbacks)
    metrics = ReqibaMetricsCallback(eval_charts=evaluating)
    with limit_torch_threads(torch_threads):
        model.learn(
            total_timesteps=plan.episodes * plan.config.episode_steps,
            callback=[metrics, *callbacks, *([learn_progress_callback()] if progress_bar else [])],
            tb_log_name=tb_log_name,
            progress_bar=False,  # the callback above: SB3's bar, or plain lines off a terminal
        )
    if metrics.log_dir is not None:
        settings = {"preset": plan.preset.name, "interference": plan.interference, "seed": plan.seed}
        settings.update(episodes=plan.episodes, n_envs=plan.n_envs)
        write_hparams(metrics.log_dir, plan.config, settings, plan.hyperparams, evaluating)
    result = TrainResult(model=model, episodes=list(metrics.history))
    if output is not None:
        result.model_path = _save_or_keep(model, output)
    return result


def _save_or_keep(model: DoubleDQN, output: str | os.PathLike[str]) -> Path:
    """:func:`save_model`; should it refuse the trained model anyway (:func:`check_saveable` refuses what
    it can foresee), the model is kept in SB3's own format beside ``output`` and the error names that file."""
    try:
        return save_model(model, output)
    except ReqibaError as err:
        kept = Path(output).with_name(f"{Path(output).stem}.sb3-unchecked.zip")
        model.save(kept)
        raise ReqibaFileError(
            f"{err}: the trained model is kept in SB3's format as {kept} (load it only with "
            "reqiba_sb3.DoubleDQN.load, which runs code the file holds; it is your own file)"
        ) from None


def check_n_envs(n_envs: Any, config: ReqibaConfig) -> int:
    """``n_envs`` if it is in ``1..MAX_N_ENVS`` and its episodes fit the memory budget together.

    :param n_envs: parallel training envs (each holds its episode's arrays).
    :param config: the scenario (:func:`~reqiba_sb3.config.bounds.episode_memory_bytes`).
    :raises ReqibaValueError: naming ``n_envs``, its value and the largest allowed.
    """
    check_int("n_envs", n_envs, 1, MAX_N_ENVS)
    per_env = episode_memory_bytes(config)
    if n_envs * per_env > MEMORY_BUDGET_BYTES:
        most = max(1, int(MEMORY_BUDGET_BYTES // per_env))
        raise ReqibaValueError(
            f"n_envs={n_envs} is invalid: {n_envs} episodes of {per_env:.3g} bytes each exceed the "
            f"{MEMORY_BUDGET_BYTES}-byte memory budget: allowed n_envs <= {most} for this scenario"
        )
    return int(n_envs)


#: Scenario fields and DoubleDQN keywords an HParams session lists (besides the run's preset, interference,
#: seed, episodes and envs), so that runs can be filtered and compared in TensorBoard's HParams tab.
HPARAM_FIELDS = ("uav_height_m", "candidate_rule", "handover_penalty", "bs_density_per_km2", "lookahead_steps")
HPARAM_KEYS = ("learning_rate", "gamma", "batch_size", "buffer_size", "train_freq", "exploration_decay")
#: The tags an HParams session of ``train`` reports, their last values in the run (evaluation ones with a
#: :class:`ReqibaEvalCallback`).
HPARAM_METRICS = (
    "reqiba/rolling/throughput",
    "reqiba/rolling/normalised_throughput",
    "reqiba/rolling/handover_rate_per_min",
)
HPARAM_EVAL_METRICS = ("eval/throughput", "eval/normalised_throughput", "eval/handover_rate_per_min")


def write_hparams(
    log_dir: str | os.PathLike[str],
    config: ReqibaConfig,
    settings: dict[str, Any],
    hyperparams: dict[str, Any],
    evaluating: bool = False,
) -> None:
    """An HParams session (TensorBoard's HParams tab) in the run at ``log_dir``: the run's settings, the
    scenario's :data:`HPARAM_FIELDS` and the algorithm's :data:`HPARAM_KEYS`; its metrics are the last values of
    :data:`HPARAM_METRICS` (and, with ``evaluating``, :data:`HPARAM_EVAL_METRICS`) that the run logged.

    :param log_dir: the run's TensorBoard directory (``ReqibaMetricsCallback.log_dir``).
    :param config: the scenario trained on.
    :param settings: preset, interference, seed, episodes, n_envs.
    :param hyperparams: the DoubleDQN keywords (preset and overrides).
    :param evaluating: the run had a :class:`ReqibaEvalCallback`.
    """
    # Imported where used: TensorBoard's writer, needed only when a run logs to TensorBoard
    from torch.utils.tensorboard import SummaryWriter
    from torch.utils.tensorboard.summary import hparams

    values = config.to_dict()
    hp: dict[str, Any] = dict(settings)
    hp.update({k: values[k] for k in HPARAM_FIELDS if k in values and isinstance(values[k], int | float | str | bool)})
    hp.update({k: hyperparams[k] for k in HPARAM_KEYS if isinstance(hyperparams.get(k), int | float | str | bool)})
    tags = (*HPARAM_METRICS, *(HPARAM_EVAL_METRICS if evaluating else ()))
    # the metric values are read from the run's own scalars of these tags; the dict's values are not written
    with SummaryWriter(log_dir=str(log_dir)) as writer:
        for summary in hparams(hp, dict.fromkeys(tags, 0.0)):
            writer.file_writer.add_summary(summary)


def _is_reqiba_extractor(pk: dict[str, Any]) -> bool:
    extractor_class = pk.get("features_extractor_class", ReqibaExtractor)
    return isinstance(extractor_class, type) and issubclass(extractor_class, ReqibaExtractor)


def _reqiba_extractor_kwargs(pk: dict[str, Any], interference: str, config: ReqibaConfig) -> dict[str, Any]:
    """Policy kwargs with the REQIBA extractor's interference mode, IPNN weights and scenario config."""
    ekw = dict(pk.get("features_extractor_kwargs") or {})
    given = ekw.get("interference", interference)
    if given != interference:
        raise ReqibaValueError(
            f"policy_kwargs features_extractor_kwargs interference={shorten(given)} conflicts with "
            f"interference={interference!r}: set it once (--interference)"
        )
    weights = ekw.get("ipnn_weights", config.ipnn_weights)
    if weights != config.ipnn_weights:
        raise ReqibaValueError(
            f"policy_kwargs features_extractor_kwargs ipnn_weights={shorten(weights)} conflicts with the scenario's "
            f"ipnn_weights={config.ipnn_weights!r}: set it once (--env ipnn_weights=PATH)"
        )
    ekw.update(interference=interference, ipnn_weights=config.ipnn_weights, config=config.to_dict())
    return {**pk, "features_extractor_kwargs": ekw}


def save_model(model: DoubleDQN, path: str | os.PathLike[str]) -> Path:
    """Save ``model`` to ``path`` atomically with its scenario and weights files (``.zip`` appended if
    there is no suffix): :func:`reqiba_sb3.model_files.save_model`."""
    return model_files.save_model(model, path)
