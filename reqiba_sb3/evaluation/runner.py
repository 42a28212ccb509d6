"""Evaluate association schemes and trained models on the same held-out episodes.

:func:`evaluate_schemes` plays every scheme on the episodes ``env.reset(seed=s)`` draws for the
given seeds and scores all of them with :func:`~reqiba_sb3.envs.metrics.episode_metrics`.
Each episode also gets the closest-BS reference (for the normalised throughput) and, unless
disabled, the exact optimum (for the fraction of the optimum). It returns per-episode
``records`` and per-scheme aggregated ``rows`` (:data:`EPISODE_COLUMNS`, :data:`SUMMARY_COLUMNS`),
which the sweeps and the demo reuse.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from reqiba_sb3.baselines import (
    BASELINES,
    AssociationScheme,
    CallablePolicy,
    Closest,
    Episode,
    Optimum,
    PolicyFunction,
    make_env,
)
from reqiba_sb3.common.errors import ReqibaValueError, shorten
from reqiba_sb3.common.files import remove_stale_temporaries, write_text_atomic
from reqiba_sb3.common.process import limit_torch_threads
from reqiba_sb3.common.progress import progress_bar
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs.metrics import EpisodeMetrics, episode_metrics
from reqiba_sb3.evaluation.models import ModelScheme, Predictor
from reqiba_sb3.evaluation.schemes import make_scheme
from reqiba_sb3.evaluation.statistics import STAT_COLUMNS, column_title, ratios, summarise
from reqiba_sb3.evaluation.tables import fmt, fmt_interval, markdown_table, write_csv_atomic

#: The fields of :class:`~reqiba_sb3.envs.metrics.EpisodeMetrics` (one episode's totals).
METRIC_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(EpisodeMetrics))
#: Columns of a per-episode record of :func:`evaluate_schemes` (``episodes.csv``): the scheme's label, the
#: episode's reset seed, its :class:`~reqiba_sb3.envs.metrics.EpisodeMetrics`, and the closest-BS and
#: optimum throughputs on the same episode with the scheme's ratios to them.
EPISODE_COLUMNS: tuple[str, ...] = (
    "scheme",
    "seed",
    *METRIC_FIELDS,
    "closest_throughput",
    "normalised_throughput",
    "optimum_throughput",
    "fraction_of_optimum",
)
#: Columns of a per-scheme row of :func:`evaluate_schemes` (``summary.csv``): the label, then
#: :func:`~reqiba_sb3.evaluation.statistics.summarise`'s :data:`~reqiba_sb3.evaluation.statistics.STAT_COLUMNS`.
SUMMARY_COLUMNS: tuple[str, ...] = ("scheme", *STAT_COLUMNS)
#: Default first held-out seed: disjoint from the validation seeds (1_000_000..) the training eval
#: callback selects the best model on, and from the small seeds training envs are seeded with.
DEFAULT_SEED = 2_000_000

#: What :func:`evaluate_schemes` takes as a scheme: a baseline's registry name, a scheme object, a trained
#: model or policy (anything with SB3's ``predict(observation, deterministic=True)``: played as a
#: :class:`~reqiba_sb3.evaluation.models.ModelScheme`) or a function ``policy(observation, info) -> slot``
#: (played as a :class:`~reqiba_sb3.baselines.CallablePolicy`).
SchemeSpec = str | AssociationScheme | Predictor | PolicyFunction


@dataclass
class EvaluationResult:
    """Outcome of :func:`evaluate_schemes`.

    :param config: the scenario configuration evaluated.
    :param seeds: the episodes' reset seeds.
    :param schemes: scheme labels, in evaluation order.
    :param records: one dict per (scheme, episode) with :data:`EPISODE_COLUMNS`.
    :param rows: one dict per scheme with :data:`SUMMARY_COLUMNS`.
    """

    config: ReqibaConfig
    seeds: tuple[int, ...]
    schemes: tuple[str, ...]
    records: list[dict[str, Any]] = field(repr=False)
    rows: list[dict[str, Any]] = field(repr=False)

    def row(self, scheme: str) -> dict[str, Any]:
        """The aggregated row of one scheme (by label)."""
        for r in self.rows:
            if r["scheme"] == scheme:
                return r
        raise KeyError(f"no scheme {scheme!r} in this result: {list(self.schemes)}")

    def values(self, scheme: str, column: str) -> np.ndarray:
        """Per-episode values of one record column for one scheme, in seed order."""
        if column not in EPISODE_COLUMNS:
            raise ReqibaValueError(f"unknown record column {column!r}: allowed {list(EPISODE_COLUMNS)}")
        return np.array([r[column] for r in self.records if r["scheme"] == scheme], dtype=np.float64)

    def to_markdown(self) -> str:
        """The summary table (Markdown)."""
        return summary_markdown(self.rows)

    def write(self, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
        """Write ``summary.csv``, ``summary.md`` and ``episodes.csv`` into ``out_dir`` (atomically; temporary
        files that killed runs left there are removed first).

        :return: kind ("summary_csv", "summary_md", "episodes_csv") -> path.
        """
        out = Path(out_dir)
        remove_stale_temporaries(out, recursive=False)  # left by a run killed while writing here
        return {
            "summary_csv": write_csv_atomic(out / "summary.csv", self.rows, SUMMARY_COLUMNS),
            "summary_md": write_text_atomic(out / "summary.md", self.to_markdown()),
            "episodes_csv": write_csv_atomic(out / "episodes.csv", self.records, EPISODE_COLUMNS),
        }


def resolve_schemes(schemes: Iterable[SchemeSpec] | Mapping[str, SchemeSpec]) -> list[AssociationScheme]:
    """Scheme objects from registry names, scheme instances, trained models and policy functions (a
    mapping gives their labels; see :data:`SchemeSpec`).

    Labels must be unique. Without a label a model is labelled ``model`` and a function by its ``__name__``.
    """
    if isinstance(schemes, str):
        raise ReqibaValueError(f"schemes must be a list of names or schemes, got the string {schemes!r}")
    items: list[tuple[str | None, SchemeSpec]]
    if isinstance(schemes, Mapping):
        items = [(str(k), v) for k, v in schemes.items()]
    else:
        items = [(None, s) for s in schemes]
    out: list[AssociationScheme] = []
    for label, spec in items:
        scheme = _as_scheme(spec)
        if label is not None:
            scheme.label = label
        out.append(scheme)
    labels = [s.label for s in out]
    dupes = sorted({x for x in labels if labels.count(x) > 1})
    if dupes:
        raise ReqibaValueError(f"scheme labels must be unique, repeated: {dupes}")
    if not out:
        raise ReqibaValueError("no schemes to evaluate")
    return out


def _as_scheme(spec: SchemeSpec) -> AssociationScheme:
    """The scheme of one :data:`SchemeSpec`."""
    if isinstance(spec, str):
        return make_scheme(spec)
    if isinstance(spec, AssociationScheme):
        return spec
    if callable(getattr(spec, "predict", None)):  # an SB3 algorithm or policy
        return ModelScheme(spec)
    if callable(spec):
        return CallablePolicy(spec)
    raise ReqibaValueError(
        f"scheme {shorten(spec)} is not a registered name, an AssociationScheme, a model with predict() or a "
        f"function policy(observation, info) -> slot: allowed names {sorted(BASELINES)}"
    )


def evaluate_schemes(
    config: ReqibaConfig,
    schemes: Iterable[SchemeSpec] | Mapping[str, SchemeSpec],
    seeds: Iterable[int],
    *,
    optimum: bool = True,
    env_factory: Callable[[ReqibaConfig], gym.Env] | None = None,
    progress: bool = False,
    torch_threads: int | None = 1,
) -> EvaluationResult:
    """Play every scheme on the episodes of ``seeds`` and score them.

    :param config: the scenario configuration.
    :param schemes: registry names (see :data:`reqiba_sb3.baselines.BASELINES`), scheme instances (e.g.
        :class:`~reqiba_sb3.evaluation.models.ModelScheme`), trained SB3 models and functions
        ``policy(observation, info) -> slot`` (:data:`SchemeSpec`); a mapping gives labels.
    :param seeds: reset seeds of the held-out episodes (distinct ints >= 0).
    :param optimum: also compute the exact optimum of every episode (the ``fraction_of_optimum``
        column; costs one directional-SINR matrix per episode); NaN columns if False.
    :param env_factory: builds the env episodes are drawn from and policies step
        (default :func:`reqiba_sb3.baselines.make_env`, the unwrapped ``ReqibaEnv``).
    :param progress: show a progress bar over the episodes.
    :param torch_threads: torch intra-op threads while torch-based schemes run (restored afterwards);
        these networks see small batches, for which one thread is fastest, especially on a shared
        machine. None keeps torch's setting.
    """
    if not isinstance(config, ReqibaConfig):
        raise ReqibaValueError(f"config must be a ReqibaConfig, got {type(config).__name__}")
    resolved = resolve_schemes(schemes)
    seed_list = [int(s) for s in seeds]
    if not seed_list:
        raise ReqibaValueError("seeds is empty: evaluate at least one episode")
    if len(set(seed_list)) != len(seed_list):
        raise ReqibaValueError("seeds must be distinct (each seed is one held-out episode)")
    env = (env_factory or make_env)(config)
    reference = Closest()
    best = next((s for s in resolved if isinstance(s, Optimum)), None) or (Optimum() if optimum else None)
    iterator: Iterable[int] = seed_list
    if progress:
        iterator = progress_bar(seed_list, desc="evaluate", unit="episode")
    records: list[dict[str, Any]] = []
    threads = torch_threads if any(s.uses_torch for s in resolved) else None
    try:
        with limit_torch_threads(threads):
            for seed in iterator:
                episode = Episode.from_seed(config, seed, env)
                records.extend(evaluate_episode(episode, resolved, reference, best))
    finally:
        env.close()
    labels = tuple(s.label for s in resolved)
    return EvaluationResult(config, tuple(seed_list), labels, records, aggregate_records(records, labels))


def evaluate_episode(
    episode: Episode,
    schemes: Sequence[AssociationScheme],
    reference: AssociationScheme,
    best: AssociationScheme | None,
) -> list[dict[str, Any]]:
    """Score every scheme on one episode, with the reference and the optimum played on that same episode.

    Each scheme's association sequence (a :class:`~reqiba_sb3.baselines.PolicyScheme` steps the
    episode's env to get it) is scored by :func:`~reqiba_sb3.envs.metrics.episode_metrics`, the
    function of the env's own episode summary.

    :param episode: the episode (scenario, initial association, seed, env).
    :param schemes: the schemes scored, one record each, in this order.
    :param reference: the scheme of ``closest_throughput`` (the normalised throughput divides by it).
    :param best: the scheme of ``optimum_throughput`` (None: NaN, and so is ``fraction_of_optimum``).
    :return: one :data:`EPISODE_COLUMNS` dict per scheme; throughputs in bit/s/Hz summed over the episode.
    """

    def score(scheme: AssociationScheme) -> dict[str, Any]:
        return episode_metrics(episode.scenario, scheme.associate(episode), episode.initial_bs).to_dict()

    closest = score(reference)["throughput"]
    opt = score(best)["throughput"] if best is not None else math.nan
    out = []
    for scheme in schemes:
        m = score(scheme)
        out.append(
            {
                "scheme": scheme.label,
                "seed": episode.seed,
                **m,
                "closest_throughput": closest,
                "normalised_throughput": float(ratios(m["throughput"], closest)),
                "optimum_throughput": opt,
                "fraction_of_optimum": float(ratios(m["throughput"], opt)),
            }
        )
    return out


def aggregate_records(records: Sequence[Mapping[str, Any]], schemes: Sequence[str] | None = None) -> list[dict]:
    """Per-scheme :data:`SUMMARY_COLUMNS` rows of per-episode records: the
    :func:`~reqiba_sb3.evaluation.statistics.summarise` of each scheme's records (one model or baseline: one
    group, its episodes resampled; normalised by their ``closest_throughput``).

    :param records: dicts with :data:`EPISODE_COLUMNS`.
    :param schemes: order of the rows (default: order of first appearance).
    """
    order = list(schemes) if schemes is not None else list(dict.fromkeys(r["scheme"] for r in records))
    rows = []
    for name in order:
        mine = [r for r in records if r["scheme"] == name]
        if not mine:
            raise ReqibaValueError(f"no records for scheme {name!r}")
        rows.append({"scheme": name, **summarise([mine])})
    return rows


def summary_markdown(rows: Sequence[Mapping[str, Any]], reference: str = "closest BS") -> str:
    """Markdown table of aggregated rows: the robust statistics first (throughput, fraction of the optimum
    as a ratio of means, handovers per minute), then the throughput over ``reference`` as a ratio of means
    with the median of per-episode ratios beside it; every statistic with its 95% bootstrap interval
    (:data:`~reqiba_sb3.evaluation.statistics.CI_NOTE`)."""
    header = [
        "scheme",
        "episodes",
        column_title("throughput_mean"),
        column_title("fraction_of_optimum_ratio_of_means"),
        column_title("handover_rate_per_min_mean"),
        column_title("normalised_throughput_ratio_of_means", reference),
        column_title("normalised_throughput_median_of_ratios", reference),
        column_title("mean_sinr_db_mean"),
    ]
    body = [
        [
            str(r["scheme"]),
            str(r["episodes"]),
            fmt_interval(r, "throughput_mean", 1),
            fmt_interval(r, "fraction_of_optimum_ratio_of_means", 3),
            fmt_interval(r, "handover_rate_per_min_mean", 2),
            fmt_interval(r, "normalised_throughput_ratio_of_means", 3),
            fmt(r["normalised_throughput_median_of_ratios"]),
            fmt(r["mean_sinr_db_mean"], 2),
        ]
        for r in rows
    ]
    return markdown_table(header, body)
