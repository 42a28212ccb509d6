"""Evaluation of association schemes and trained models on held-out episodes (``reqiba evaluate``).

- :func:`episode_metrics`: the one metric function (scenario, BS sequence, initial association, tau),
  owned by :mod:`reqiba_sb3.envs.metrics` (the env's episode summary is the same function).
- :func:`summarise`: the one summary rule of every result table (:data:`STAT_COLUMNS`): per training
  seed the ratios of means over its episodes, across seeds their mean, with :func:`bootstrap_ci`'s 95%
  interval (training seeds drawn, then episodes); used by evaluation, the demo, the sweeps and their
  HParams sessions, the look-ahead report and the paired and candidate tables.
- :func:`make_schemes`: the one factory of baselines from names and options; :func:`scheme_label`:
  the display label of any result-table scheme id.
- :func:`evaluate_schemes`: every scheme on the same seeds -> :class:`EvaluationResult` with
  per-episode ``records`` (:data:`EPISODE_COLUMNS`) and per-scheme ``rows`` (:data:`SUMMARY_COLUMNS`),
  CSV/Markdown writers included.
- :class:`ModelScheme`, :func:`load_model`: trained SB3 models as schemes.
"""

from reqiba_sb3.envs.metrics import EpisodeMetrics, episode_metrics, served_sinr
from reqiba_sb3.evaluation.bootstrap import bootstrap_ci
from reqiba_sb3.evaluation.models import ModelScheme, load_model
from reqiba_sb3.evaluation.runner import (
    DEFAULT_SEED,
    EPISODE_COLUMNS,
    METRIC_FIELDS,
    SUMMARY_COLUMNS,
    EvaluationResult,
    aggregate_records,
    evaluate_schemes,
    resolve_schemes,
    summary_markdown,
)
from reqiba_sb3.evaluation.schemes import (
    BASELINE_LABELS,
    CANDIDATE_BOUNDS,
    baseline_scheme,
    make_scheme,
    make_schemes,
    scheme_ids,
    scheme_label,
)
from reqiba_sb3.evaluation.statistics import CI_NOTE, COLUMN_TITLES, STAT_COLUMNS, column_title, mean_ci, summarise

__all__ = [
    "BASELINE_LABELS",
    "CANDIDATE_BOUNDS",
    "CI_NOTE",
    "COLUMN_TITLES",
    "DEFAULT_SEED",
    "EPISODE_COLUMNS",
    "METRIC_FIELDS",
    "STAT_COLUMNS",
    "SUMMARY_COLUMNS",
    "EpisodeMetrics",
    "EvaluationResult",
    "ModelScheme",
    "aggregate_records",
    "baseline_scheme",
    "bootstrap_ci",
    "column_title",
    "episode_metrics",
    "evaluate_schemes",
    "load_model",
    "make_scheme",
    "make_schemes",
    "mean_ci",
    "resolve_schemes",
    "scheme_ids",
    "scheme_label",
    "served_sinr",
    "summarise",
    "summary_markdown",
]
