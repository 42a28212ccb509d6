"""``ReqibaMetricsCallback``: REQIBA episode statistics to TensorBoard at every episode end."""

from __future__ import annotations

import collections
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from reqiba_sb3.callbacks.dashboard import (
    EPISODES_TAG,
    METRIC_KEYS,
    REFERENCE_KEYS,
    REFERENCE_RUN,
    algorithm_tags,
    reqiba_layout,
    rolling_tag,
    tensorboard_writer,
    train_tag,
)
from reqiba_sb3.common.checks import check_int
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.envs.reqiba_env import EPISODE_INFO_KEY


def summary_vector(summary: Mapping[str, Any]) -> np.ndarray:
    """The :data:`METRIC_KEYS` values of an episode summary as a float64 vector.

    :param summary: ``info["reqiba_episode"]`` of a finished episode.
    :raises ValueError: when a key is missing or a value is not a number.
    """
    missing = [k for k in METRIC_KEYS if k not in summary]
    if missing:
        raise ReqibaValueError(
            f"info[{EPISODE_INFO_KEY!r}] lacks key(s) {missing}: a REQIBA episode summary has {list(METRIC_KEYS)}"
        )
    try:
        return np.array([float(summary[k]) for k in METRIC_KEYS], dtype=np.float64)
    except (TypeError, ValueError):
        bad = {k: summary[k] for k in METRIC_KEYS if not isinstance(summary[k], int | float | np.number)}
        raise ReqibaValueError(
            f"info[{EPISODE_INFO_KEY!r}] has non-numeric value(s) {bad}: allowed real numbers"
        ) from None


class ReqibaMetricsCallback(BaseCallback):
    """Logs every finished REQIBA episode to TensorBoard, with rolling means and a dashboard.

    Reads ``info["reqiba_episode"]`` (the summary :class:`reqiba_sb3.envs.ReqibaEnv` adds on the
    last step of an episode) from ``self.locals["infos"]`` wherever ``self.locals["dones"]`` is
    set, for every env of the (Vec)Env, so each episode of each env is counted exactly once. At
    each episode end, with ``step = num_timesteps``, independent of ``log_interval``, it writes:

    - ``reqiba/<key>`` for the episode, for each key of :data:`~reqiba_sb3.callbacks.METRIC_KEYS`:
      ``throughput`` (sum of rewards, with the handover penalty), ``rate`` (penalty-free sum of
      log2(1+SINR), bit/s/Hz), ``handovers``, ``handover_rate_per_min``, ``mean_sinr_db``,
      ``normalised_throughput`` (throughput / closest-BS throughput on the same episode) and the
      closest-BS figures ``closest_throughput``, ``closest_rate``, ``closest_handovers``,
      ``closest_handover_rate_per_min``, ``closest_mean_sinr_db``;
    - ``reqiba/rolling/<key>``: mean over the last ``rolling_window`` episodes (all envs), once
      per step on which episodes ended (after all of them are added);
    - ``reqiba/episodes``: number of episodes counted so far (in this callback's lifetime).

    When several envs end an episode on the same step, each episode gets its own point at that
    step (in env order). At training start it writes the REQIBA Custom Scalars layout
    (:func:`~reqiba_sb3.callbacks.reqiba_layout`) with exploration-rate and loss charts matching the
    algorithm (:func:`~reqiba_sb3.callbacks.algorithm_tags`).

    The per-episode values go straight to the ``SummaryWriter`` of the logger's TensorBoard output
    (``tensorboard_log=...`` or a logger configured with ``"tensorboard"``), so they land at the
    exact step. The rolling means and episode count are also ``record``-ed through the SB3 logger
    (excluded from TensorBoard, which already has them) for stdout/CSV/JSON at each dump.
    **Without a TensorBoard output** the callback still works: it records the last episode's values
    and the rolling means through the logger, which writes them at its next dump (at the dump's
    step, only the last episode before each dump), and no dashboard is written.

    Episodes that end without a summary (e.g. cut by a ``TimeLimit`` wrapper) are skipped and
    counted in :attr:`skipped_episodes` (one warning).

    :param rolling_window: N, the number of most recent episodes the rolling means cover (>= 1).
    :param write_dashboard: write the Custom Scalars layout at training start.
    :param eval_charts: add the ``eval/`` charts to the board; set it when the same run also has a
        :class:`~reqiba_sb3.callbacks.ReqibaEvalCallback` (whose tags appear after its first evaluation).
    :param verbose: 0 silent, 1 prints where the metrics go at training start.
    :param reference_run: also write the closest BS's per-episode and rolling figures under the agent's tag
        names into the run ``<log dir>/closest_bs`` (:data:`~reqiba_sb3.callbacks.dashboard.REFERENCE_RUN`), so
        that TensorBoard draws agent and closest BS in two colours in the same chart.
    """

    def __init__(
        self,
        rolling_window: int = 100,
        write_dashboard: bool = True,
        eval_charts: bool = False,
        verbose: int = 0,
        reference_run: bool = True,
    ) -> None:
        super().__init__(verbose=verbose)
        self.reference_run = bool(reference_run)
        self._reference_writer: Any | None = None
        self.rolling_window = check_int("rolling_window", rolling_window, 1, note="(episodes)")
        self.write_dashboard = bool(write_dashboard)
        self.eval_charts = bool(eval_charts)
        self.episodes = 0
        self.skipped_episodes = 0
        #: every counted episode's summary (``info["reqiba_episode"]``), in the order they ended
        self.history: list[dict[str, float]] = []
        self._window: collections.deque[np.ndarray] = collections.deque(maxlen=self.rolling_window)
        self._writer: Any | None = None
        self._layout_writer: Any | None = None

    # ------------------------------------------------------------------ public
    @property
    def rolling_means(self) -> dict[str, float]:
        """Mean of each metric over the last ``rolling_window`` episodes (NaN before the first episode)."""
        if not self._window:
            return dict.fromkeys(METRIC_KEYS, math.nan)
        means = np.mean(np.stack(self._window), axis=0)
        return dict(zip(METRIC_KEYS, means.tolist(), strict=True))

    @property
    def log_dir(self) -> str | None:
        """The TensorBoard directory of the run (None: no TensorBoard output, or not started)."""
        return None if self._writer is None else str(self._writer.log_dir)

    @property
    def layout(self) -> dict[str, dict[str, list[Any]]]:
        """The Custom Scalars layout this callback writes for its model."""
        model = getattr(self, "model", None)
        exploration, loss = algorithm_tags(model) if model is not None else ((), ())
        return reqiba_layout(
            self.rolling_window, exploration, loss, eval_charts=self.eval_charts, reference_run=self.reference_run
        )

    # ------------------------------------------------------------------ SB3 hooks
    def _on_training_start(self) -> None:
        self._writer = tensorboard_writer(self.logger)
        if self._writer is None:
            if self.verbose >= 1:
                print("ReqibaMetricsCallback: no TensorBoard output, recording through the logger at each dump")
            return
        if self.reference_run and self._reference_writer is None:
            # Imported where used: TensorBoard's writer, needed only when a run logs to TensorBoard
            from torch.utils.tensorboard import SummaryWriter

            self._reference_writer = SummaryWriter(log_dir=os.path.join(self._writer.log_dir, REFERENCE_RUN))
        if self.write_dashboard and self._writer is not self._layout_writer:
            self._writer.add_custom_scalars(self.layout)
            self._layout_writer = self._writer
        if self.verbose >= 1:
            print(f"ReqibaMetricsCallback: writing reqiba/ tags to {self._writer.log_dir}")

    def _on_step(self) -> bool:
        dones: Sequence[bool] = self.locals["dones"]
        infos: Sequence[dict[str, Any]] = self.locals["infos"]
        ended = [infos[i] for i in np.flatnonzero(dones).tolist()]
        if not ended:
            return True
        step = self.num_timesteps
        added = 0
        for info in ended:
            summary = info.get(EPISODE_INFO_KEY)
            if summary is None:
                self._skip()
                continue
            values = summary_vector(summary)
            self._window.append(values)
            self.history.append(dict(summary))
            self.episodes += 1
            added += 1
            if self._writer is not None:
                for key, value in zip(METRIC_KEYS, values.tolist(), strict=True):
                    self._writer.add_scalar(train_tag(key), value, step)
                self._write_reference(summary, train_tag, step)
            else:
                for key, value in zip(METRIC_KEYS, values.tolist(), strict=True):
                    self.logger.record(train_tag(key), value)
        if added:
            self._write_rolling(step)
        return True

    def _on_training_end(self) -> None:
        if self._writer is not None:
            self._writer.flush()
        if self._reference_writer is not None:
            self._reference_writer.close()
            self._reference_writer = None

    # ------------------------------------------------------------------ internals
    def _write_rolling(self, step: int) -> None:
        exclude = ("tensorboard",) if self._writer is not None else None
        for key, value in self.rolling_means.items():
            tag = rolling_tag(key)
            if self._writer is not None:
                self._writer.add_scalar(tag, value, step)
            self.logger.record(tag, value, exclude=exclude)
        if self._writer is not None:
            self._write_reference(self.rolling_means, rolling_tag, step)
            self._writer.add_scalar(EPISODES_TAG, self.episodes, step)
        self.logger.record(EPISODES_TAG, self.episodes, exclude=exclude)

    def _write_reference(self, values: Mapping[str, float], tag: Any, step: int) -> None:
        """The closest BS's figures under the agent's tag names, in the reference run."""
        if self._reference_writer is None:
            return
        for key in REFERENCE_KEYS:
            self._reference_writer.add_scalar(tag(key), float(values[f"closest_{key}"]), step)

    def _skip(self) -> None:
        if self.skipped_episodes == 0:
            warnings.warn(
                f"an episode ended without info[{EPISODE_INFO_KEY!r}] (truncated, or not a Reqiba-v0 env): "
                "ReqibaMetricsCallback skips such episodes",
                stacklevel=2,
            )
        self.skipped_episodes += 1
