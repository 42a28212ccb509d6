"""Evaluation of association schemes and trained models on held-out episodes (``reqiba evaluate``).

- :func:`episode_metrics`: the one metric function (scenario, BS sequence, initial association, tau).
- :func:`evaluate_schemes`: every scheme on the same seeds -> :class:`EvaluationResult` with
  per-episode ``records`` and aggregated ``rows`` (CSV/Markdown writers included).
- :class:`ModelScheme`, :func:`load_model`: trained SB3 models as schemes.
"""

from reqiba_sb3.evaluation.metrics import EpisodeMetrics, episode_metrics, mean_ci, served_sinr, student_t_quantile
from reqiba_sb3.evaluation.models import ModelScheme, load_model
from reqiba_sb3.evaluation.runner import (
    DEFAULT_SEED,
    RECORD_COLUMNS,
    ROW_COLUMNS,
    EvaluationResult,
    aggregate_records,
    evaluate_schemes,
    resolve_schemes,
    summary_markdown,
)

__all__ = [
    "DEFAULT_SEED",
    "RECORD_COLUMNS",
    "ROW_COLUMNS",
    "EpisodeMetrics",
    "EvaluationResult",
    "ModelScheme",
    "aggregate_records",
    "episode_metrics",
    "evaluate_schemes",
    "load_model",
    "mean_ci",
    "resolve_schemes",
    "served_sinr",
    "student_t_quantile",
    "summary_markdown",
]
