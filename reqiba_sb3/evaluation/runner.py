"""Evaluate association schemes and trained models on the same held-out episodes.

:func:`evaluate_schemes` plays every scheme on the episodes ``env.reset(seed=s)`` draws for the
given seeds and scores all of them with :func:`~reqiba_sb3.envs.metrics.episode_metrics`.
Each episode also gets the closest-BS reference (for the normalised throughput) and, unless
disabled, the exact optimum (for the fraction of the optimum). It returns per-episode
``records`` and per-scheme aggregated ``rows`` (:data:`EPISODE_COLUMNS`, :data:`SUMMARY_COLUMNS`),
which the sweeps and the demo reuse.
"""

from __future__ import annotations

import csv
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
from reqiba_sb3.common.errors import ReqibaFileError, ReqibaValueError, shorten
from reqiba_sb3.common.files import remove_stale_temporaries, write_text_atomic
from reqiba_sb3.common.process import limit_torch_threads
from reqiba_sb3.common.progress import progress_bar
from reqiba_sb3.common.provenance import (
    PROVENANCE_COLUMNS,
    provenance_fields,
    provenance_line,
    provenance_record,
    with_provenance,
    write_provenance_record,
)
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs.metrics import EpisodeMetrics, episode_metrics
from reqiba_sb3.evaluation.models import ModelScheme, Predictor
from reqiba_sb3.evaluation.schemes import make_scheme
from reqiba_sb3.evaluation.statistics import STAT_COLUMNS, SUMMARY_RULE, column_title, ratios, summarise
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
    :param optimum: whether the exact optimum was computed (its throughput is NaN otherwise).
    """

    config: ReqibaConfig
    seeds: tuple[int, ...]
    schemes: tuple[str, ...]
    records: list[dict[str, Any]] = field(repr=False)
    rows: list[dict[str, Any]] = field(repr=False)
    optimum: bool = True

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

    def settings(self) -> dict[str, Any]:
        """What determines this result (hashed into its provenance): the scenario, the held-out seeds, the
        schemes' labels and whether the optimum was computed."""
        return evaluation_settings(self.config, self.seeds, self.schemes, self.optimum)

    def write(self, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
        """Write ``summary.csv``, ``summary.md``, ``episodes.csv`` and ``provenance.json`` into ``out_dir``
        (atomically; temporary files that killed runs left there are removed first). The CSVs end with the
        :data:`~reqiba_sb3.common.provenance.PROVENANCE_COLUMNS`, ``summary.md`` with its provenance line.

        :return: kind ("summary_csv", "summary_md", "episodes_csv", "provenance") -> path.
        """
        out = Path(out_dir)
        remove_stale_temporaries(out, recursive=False)  # left by a run killed while writing here
        return write_evaluation(out, self.settings(), self.records, self.rows)


#: Behaviour of ``reqiba evaluate``'s numbers as the settings hash sees it (bump ``format`` when the
#: per-episode records change meaning).
EVALUATION_BEHAVIOUR: dict[str, Any] = {
    "records": {"format": 1, "columns": list(EPISODE_COLUMNS)},
    "summary": SUMMARY_RULE,
}
#: Columns of the written ``summary.csv`` and ``episodes.csv``.
SUMMARY_FILE_COLUMNS: tuple[str, ...] = (*SUMMARY_COLUMNS, *PROVENANCE_COLUMNS)
EPISODE_FILE_COLUMNS: tuple[str, ...] = (*EPISODE_COLUMNS, *PROVENANCE_COLUMNS)


def evaluation_settings(
    config: ReqibaConfig | Mapping[str, Any], seeds: Sequence[int], schemes: Sequence[str], optimum: bool
) -> dict[str, Any]:
    """The settings an evaluation's provenance hashes (seeds as first, last and count)."""
    seeds = list(seeds)
    return {
        "config": config.to_dict() if isinstance(config, ReqibaConfig) else dict(config),
        "seeds": {"first": seeds[0], "last": seeds[-1], "count": len(seeds)} if seeds else {},
        "schemes": list(schemes),
        "optimum": bool(optimum),
    }


def write_evaluation(
    out: Path,
    settings: Mapping[str, Any],
    records: Sequence[Mapping[str, Any]],
    rows: Sequence[Mapping[str, Any]],
    *,
    rebuilt: bool = False,
) -> dict[str, Path]:
    """The files of :meth:`EvaluationResult.write` from settings, records and rows.

    :param rebuilt: the summary of a committed ``<out>/episodes.csv`` (:func:`rebuild_summary`): that
        file is left as it is and named as the input (its SHA-256) in ``provenance.json``.
    """
    fields = provenance_fields(settings, EVALUATION_BEHAVIOUR)
    files: dict[str, Sequence[str]] = {"summary.csv": SUMMARY_FILE_COLUMNS, "summary.md": []}
    if not rebuilt:
        files["episodes.csv"] = EPISODE_FILE_COLUMNS
    paths = {
        "summary_csv": write_csv_atomic(out / "summary.csv", with_provenance(rows, fields), SUMMARY_FILE_COLUMNS),
        "summary_md": write_text_atomic(
            out / "summary.md", summary_markdown(rows) + "\n" + provenance_line(fields) + "\n"
        ),
    }
    if not rebuilt:
        paths["episodes_csv"] = write_csv_atomic(
            out / "episodes.csv", with_provenance(records, fields), EPISODE_FILE_COLUMNS
        )
    inputs = [out / "episodes.csv"] if rebuilt else []
    record = provenance_record("evaluate", settings, EVALUATION_BEHAVIOUR, files, inputs)
    paths["provenance"] = write_provenance_record(out, record)
    return paths


def rebuild_summary(out_dir: str | os.PathLike[str], config: ReqibaConfig) -> dict[str, Path]:
    """Rebuild ``summary.csv``, ``summary.md`` and ``provenance.json`` of a ``reqiba evaluate`` directory from
    its ``episodes.csv`` by today's summary rule (nothing is played again).

    :param config: the scenario the episodes were played on (the settings hash covers it).
    """
    out = Path(out_dir)
    records = read_records(out / "episodes.csv")
    labels = list(dict.fromkeys(r["scheme"] for r in records))
    seeds = list(dict.fromkeys(r["seed"] for r in records))
    optimum = any(math.isfinite(r["optimum_throughput"]) for r in records)
    rows = aggregate_records(records, labels)
    return write_evaluation(out, evaluation_settings(config, seeds, labels, optimum), records, rows, rebuilt=True)


def read_records(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The per-episode records of an ``episodes.csv`` written by ``reqiba evaluate`` (with or without the
    provenance columns): every :data:`EPISODE_COLUMNS` field, numbers as numbers.

    :raises ReqibaFileError: a missing file or one without those columns.
    """
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except FileNotFoundError:
        raise ReqibaFileError(f"episodes file not found: {path}") from None
    if not rows or not set(EPISODE_COLUMNS) <= set(rows[0]):
        missing = sorted(set(EPISODE_COLUMNS) - set(rows[0] if rows else ()))
        raise ReqibaFileError(f"{path} is not an episodes.csv of reqiba evaluate: missing columns {missing}")
    ints = {"seed", "handovers", "steps"}
    return [
        {c: (r[c] if c == "scheme" else int(r[c]) if c in ints else float(r[c] or "nan")) for c in EPISODE_COLUMNS}
        for r in rows
    ]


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
    rows = aggregate_records(records, labels)
    return EvaluationResult(config, tuple(seed_list), labels, records, rows, best is not None)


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
