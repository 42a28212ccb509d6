"""``ReqibaEvalCallback``: greedy evaluation on fixed held-out seeds, REQIBA metrics under ``eval/``."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, sync_envs_normalization

from reqiba_sb3.callbacks.dashboard import METRIC_KEYS, REFERENCE_KEYS, REFERENCE_RUN, eval_tag, tensorboard_writer
from reqiba_sb3.callbacks.metrics import summary_vector
from reqiba_sb3.common.checks import check_int
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.common.files import atomic_write
from reqiba_sb3.envs.reqiba_env import EPISODE_INFO_KEY
from reqiba_sb3.model_files import save_model
from reqiba_sb3.registration import ENV_ID

#: Default evaluation seeds: ten seeds far from the small seeds training runs are given.
DEFAULT_EVAL_SEEDS: tuple[int, ...] = tuple(range(1_000_000, 1_000_010))
#: Metrics the best model may be chosen by (all: higher is better).
BEST_METRICS: tuple[str, ...] = ("throughput", "rate", "normalised_throughput")


class ReqibaEvalCallback(EvalCallback):
    """Evaluates the greedy policy on a fixed list of held-out seeds and keeps the best model.

    Every ``eval_freq`` calls (vector steps, as in SB3's :class:`EvalCallback`) it runs one episode
    per seed in ``eval_seeds``, each started with ``reset(seed=seed)`` and played with
    ``deterministic=True``, so the same model gives the same numbers on every evaluation. It then
    records, through the SB3 logger, at ``step = num_timesteps``:

    - ``eval/<key>``: the mean over the seeds of each key of
      :data:`~reqiba_sb3.callbacks.METRIC_KEYS` (the same metrics as ``reqiba/``; ``eval/normalised_throughput``
      is the mean of the per-episode ratios);
    - SB3's ``eval/mean_reward`` (Monitor-rounded mean episode reward, equal to ``eval/throughput``
      up to 1e-6) and ``eval/mean_ep_length``.

    and dumps the logger (like :class:`EvalCallback`). The per-seed values of the last evaluation
    are in :attr:`last_results`; when ``log_path`` is given, ``<log_path>/evaluations.npz`` holds
    ``timesteps``, ``seeds``, ``results`` and ``ep_lengths`` (as SB3's) and one ``(n_evals, n_seeds)``
    array per metric key. When the mean of ``best_metric`` improves, the model is saved to
    ``<best_model_save_path>/best_model.zip`` with :func:`reqiba_sb3.model_files.save_model` (so it
    carries its training scenario; load it with :func:`reqiba_sb3.model_files.load_model`, which runs
    no code from the file) and ``callback_on_new_best`` fires. Both files are written to a temporary
    name and then ``os.replace``-d. The best model is only saved, never reloaded here.

    The evaluation env is ``eval_env`` when given (a ``gym.Env`` or a one-env ``VecEnv``), otherwise
    ``gym.make(env_id, **env_kwargs)`` wrapped in ``Monitor`` and ``DummyVecEnv`` (the form an rl-zoo3
    YAML ``callback:`` entry can build).

    :param eval_env: the evaluation env, or ``None`` to build one from ``env_id``/``env_kwargs``.
    :param eval_seeds: the seeds of the evaluation episodes (distinct integers >= 0, at least one).
    :param eval_freq: evaluate every ``eval_freq`` callback calls (vector steps; ``<= 0`` never).
    :param env_id: Gymnasium id of the env built when ``eval_env`` is ``None``.
    :param env_kwargs: keyword arguments of ``gym.make`` (REQIBA config fields) for that env.
    :param best_model_save_path: folder of ``best_model.zip`` (``None``: do not save).
    :param log_path: folder of ``evaluations.npz`` (``None``: do not write it).
    :param best_metric: summary key whose seed mean selects the best model, one of
        :data:`BEST_METRICS`.
    :param callback_on_new_best: callback fired when a new best model is found.
    :param callback_after_eval: callback fired after every evaluation.
    :param verbose: 0 silent, 1 prints each evaluation's mean throughput.
    :param warn: passed to ``evaluate_policy`` (warns when the env has no ``Monitor``).
    """

    def __init__(
        self,
        eval_env: gym.Env | VecEnv | None = None,
        eval_seeds: Sequence[int] = DEFAULT_EVAL_SEEDS,
        eval_freq: int = 10_000,
        env_id: str = ENV_ID,
        env_kwargs: dict[str, Any] | None = None,
        best_model_save_path: str | None = None,
        log_path: str | None = None,
        best_metric: str = "throughput",
        callback_on_new_best: BaseCallback | None = None,
        callback_after_eval: BaseCallback | None = None,
        verbose: int = 1,
        warn: bool = True,
    ) -> None:
        seeds = _checked_seeds(eval_seeds)
        if best_metric not in BEST_METRICS:
            raise ReqibaValueError(f"best_metric={best_metric!r} is invalid: allowed {list(BEST_METRICS)}")
        eval_freq = check_int("eval_freq", eval_freq, None, note="(callback calls; <= 0 never)")
        if eval_env is None:
            kwargs = dict(env_kwargs or {})
            eval_env = DummyVecEnv([lambda: Monitor(gym.make(env_id, **kwargs))])
        elif env_kwargs:
            raise ReqibaValueError(f"env_kwargs={env_kwargs!r} given with eval_env: pass one or the other")
        if isinstance(eval_env, VecEnv) and eval_env.num_envs != 1:
            raise ReqibaValueError(
                f"eval_env has num_envs={eval_env.num_envs}: allowed 1 (each seed is one episode of one env)"
            )
        super().__init__(
            eval_env,
            callback_on_new_best=callback_on_new_best,
            callback_after_eval=callback_after_eval,
            n_eval_episodes=len(seeds),
            eval_freq=int(eval_freq),
            log_path=log_path,
            best_model_save_path=best_model_save_path,
            deterministic=True,
            render=False,
            verbose=verbose,
            warn=warn,
        )
        self.eval_seeds = seeds
        self.best_metric = best_metric
        self.best_metric_value = -np.inf
        self.last_results: dict[str, np.ndarray] = {}
        self.evaluations_metrics: dict[str, list[np.ndarray]] = {k: [] for k in METRIC_KEYS}

    # ------------------------------------------------------------------ public
    def evaluate(self) -> dict[str, np.ndarray]:
        """Play one greedy episode per seed with the current model.

        :return: ``{"seeds", "rewards", "lengths", *METRIC_KEYS}`` -> arrays of shape ``(n_seeds,)``,
            in the order of ``eval_seeds``.
        :raises ValueError: when an episode ends without ``info["reqiba_episode"]``.
        """
        rows: list[np.ndarray] = []
        rewards: list[float] = []
        lengths: list[int] = []

        def collect(locals_: dict[str, Any], _globals: dict[str, Any]) -> None:
            if locals_["done"]:
                summary = locals_["info"].get(EPISODE_INFO_KEY)
                if summary is None:
                    raise ReqibaValueError(
                        f"an evaluation episode ended without info[{EPISODE_INFO_KEY!r}]: eval_env must be a "
                        "Reqiba-v0 env whose episodes are not truncated"
                    )
                rows.append(summary_vector(summary))

        for seed in self.eval_seeds:
            self.eval_env.seed(seed)
            ep_rewards, ep_lengths = evaluate_policy(
                self.model,
                self.eval_env,
                n_eval_episodes=1,
                deterministic=True,
                return_episode_rewards=True,
                warn=self.warn,
                callback=collect,
            )
            # with return_episode_rewards=True SB3 returns lists (typed as a union with two floats)
            rewards.extend(float(r) for r in ep_rewards)  # type: ignore[union-attr]
            lengths.extend(int(n) for n in ep_lengths)  # type: ignore[union-attr]
        table = np.stack(rows)
        results = {"seeds": np.array(self.eval_seeds), "rewards": np.array(rewards), "lengths": np.array(lengths)}
        results.update({k: table[:, i] for i, k in enumerate(METRIC_KEYS)})
        return results

    # ------------------------------------------------------------------ SB3 hooks
    def _on_step(self) -> bool:
        if self.eval_freq <= 0 or self.n_calls % self.eval_freq != 0:
            return True
        if self.model.get_vec_normalize_env() is not None:
            sync_envs_normalization(self.training_env, self.eval_env)
        results = self.evaluate()
        self.last_results = results
        self.last_mean_reward = float(np.mean(results["rewards"]))
        self._log(results)
        if self.log_path is not None:
            self._save_evaluations(results)
        continue_training = True
        score = float(np.mean(results[self.best_metric]))
        if score > self.best_metric_value:
            if self.verbose >= 1:
                print(f"New best mean {self.best_metric}: {score:.6g}")
            self.best_metric_value = score
            self.best_mean_reward = self.last_mean_reward
            if self.best_model_save_path is not None:
                self._save_best_model()
            if self.callback_on_new_best is not None:
                continue_training = self.callback_on_new_best.on_step()
        if self.callback is not None:
            continue_training = continue_training and self._on_event()
        return continue_training

    # ------------------------------------------------------------------ internals
    def _log(self, results: dict[str, np.ndarray]) -> None:
        if self.verbose >= 1:
            print(
                f"Eval num_timesteps={self.num_timesteps}, mean throughput={np.mean(results['throughput']):.6g}, "
                f"mean normalised throughput={np.mean(results['normalised_throughput']):.6g} "
                f"over {len(self.eval_seeds)} seeds"
            )
        self.logger.record("eval/mean_reward", self.last_mean_reward)
        self.logger.record("eval/mean_ep_length", float(np.mean(results["lengths"])))
        for key in METRIC_KEYS:
            self.logger.record(eval_tag(key), float(np.mean(results[key])))
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        self._log_reference(results)

    def _log_reference(self, results: dict[str, np.ndarray]) -> None:
        """The closest BS's evaluation figures under the agent's ``eval/`` tags, in the run ``<log dir>/closest_bs``
        (:data:`~reqiba_sb3.callbacks.dashboard.REFERENCE_RUN`): its own colour in TensorBoard."""
        writer = tensorboard_writer(self.logger)
        if writer is None:
            return
        if getattr(self, "_reference_writer", None) is None:
            # Imported where used: TensorBoard's writer, needed only when a run logs to TensorBoard
            from torch.utils.tensorboard import SummaryWriter

            self._reference_writer = SummaryWriter(log_dir=os.path.join(writer.log_dir, REFERENCE_RUN))
        for key in REFERENCE_KEYS:
            self._reference_writer.add_scalar(
                eval_tag(key), float(np.mean(results[f"closest_{key}"])), self.num_timesteps
            )
        self._reference_writer.flush()

    def _save_evaluations(self, results: dict[str, np.ndarray]) -> None:
        assert self.log_path is not None
        self.evaluations_timesteps.append(self.num_timesteps)
        self.evaluations_results.append(results["rewards"].tolist())
        self.evaluations_length.append(results["lengths"].tolist())
        for key in METRIC_KEYS:
            self.evaluations_metrics[key].append(results[key])
        arrays: dict[str, Any] = {  # Any: NumPy's stubs match **arrays against savez's allow_pickle: bool
            "timesteps": np.array(self.evaluations_timesteps),
            "seeds": np.array(self.eval_seeds),
            "results": np.array(self.evaluations_results),
            "ep_lengths": np.array(self.evaluations_length),
            **{k: np.stack(v) for k, v in self.evaluations_metrics.items()},
        }
        atomic_write(self.log_path + ".npz", lambda tmp: np.savez(tmp, **arrays))

    def _save_best_model(self) -> None:
        assert self.best_model_save_path is not None
        save_model(self.model, os.path.join(self.best_model_save_path, "best_model.zip"))


def _checked_seeds(eval_seeds: Sequence[int]) -> tuple[int, ...]:
    if isinstance(eval_seeds, str | bytes) or not isinstance(eval_seeds, Sequence) or len(eval_seeds) == 0:
        raise ReqibaValueError(f"eval_seeds={eval_seeds!r} is invalid: allowed a non-empty list of integers >= 0")
    bad = [s for s in eval_seeds if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0]
    if bad:
        raise ReqibaValueError(f"eval_seeds={list(eval_seeds)!r} has invalid seed(s) {bad}: allowed integers >= 0")
    seeds = tuple(int(s) for s in eval_seeds)
    if len(set(seeds)) != len(seeds):
        raise ReqibaValueError(f"eval_seeds={list(seeds)!r} repeats seeds: allowed distinct integers")
    return seeds
