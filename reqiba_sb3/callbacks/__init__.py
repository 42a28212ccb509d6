"""SB3 callbacks for REQIBA: episode metrics to TensorBoard, the REQIBA dashboard, greedy evaluation.

- :class:`ReqibaMetricsCallback`: every finished episode's ``info["reqiba_episode"]`` under
  ``reqiba/`` (plus rolling means), and the "Custom Scalars" REQIBA board.
- :class:`ReqibaEvalCallback`: greedy evaluation on fixed held-out seeds under ``eval/``, keeps the
  best model.

Both work from plain SB3 (``model.learn(..., callback=ReqibaMetricsCallback())``) and from an
rl-zoo3 YAML ``callback:`` entry (``reqiba_sb3.callbacks.ReqibaMetricsCallback``).
"""

from reqiba_sb3.callbacks.dashboard import (
    BOARD_TITLE,
    EPISODES_TAG,
    METRIC_KEYS,
    algorithm_tags,
    eval_tag,
    layout_tags,
    missing_tags,
    reqiba_layout,
    rolling_tag,
    tensorboard_writer,
    train_tag,
)
from reqiba_sb3.callbacks.evaluation import BEST_METRICS, DEFAULT_EVAL_SEEDS, ReqibaEvalCallback
from reqiba_sb3.callbacks.metrics import ReqibaMetricsCallback, summary_vector

__all__ = [
    "BEST_METRICS",
    "BOARD_TITLE",
    "DEFAULT_EVAL_SEEDS",
    "EPISODES_TAG",
    "METRIC_KEYS",
    "ReqibaEvalCallback",
    "ReqibaMetricsCallback",
    "algorithm_tags",
    "eval_tag",
    "layout_tags",
    "missing_tags",
    "reqiba_layout",
    "rolling_tag",
    "summary_vector",
    "tensorboard_writer",
    "train_tag",
]
