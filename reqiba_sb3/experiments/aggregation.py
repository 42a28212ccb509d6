"""Aggregation of a sweep value's per-episode records into :data:`SWEEP_COLUMNS` rows (protocol x scheme).

Each row is :func:`~reqiba_sb3.evaluation.statistics.summarise` of one scheme's episodes, each episode
normalised by the reference scheme and the optimum played on that same episode.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from reqiba_sb3.baselines import BASELINES
from reqiba_sb3.errors import ReqibaValueError
from reqiba_sb3.evaluation.schemes import CANDIDATE_BOUNDS, baseline_scheme, scheme_ids, scheme_label
from reqiba_sb3.evaluation.statistics import STAT_COLUMNS, summarise, with_ratios
from reqiba_sb3.experiments.definitions import PROTOCOLS

#: Columns of the sweep CSV (one row per value x protocol x scheme): where the row is, which scheme
#: (id and label) and the reference its ``normalised_*`` columns divide by, then
#: :data:`~reqiba_sb3.evaluation.statistics.STAT_COLUMNS` (``*_ci95``: 95% Student-t half-widths).
SWEEP_COLUMNS: tuple[str, ...] = (
    "sweep",
    "parameter",
    "value",
    "protocol",
    "scheme",
    "label",
    "candidate_rule",
    "reference",
    *STAT_COLUMNS,
)

EpisodeKey = tuple[str, str, int | None, int]


def episode_key(record: Mapping[str, Any]) -> EpisodeKey:
    """The episode a point record was played on: ``(candidate_rule, protocol, training seed, episode)``;
    held-out episodes are the same for every training seed (None)."""
    online = record["protocol"] == "online"
    return (record["candidate_rule"], record["protocol"], record["train_seed"] if online else None, record["episode"])


def aggregate_value(
    records: Sequence[Mapping[str, Any]],
    reference: str = "closest",
    online_episodes: Iterable[int] | None = None,
    candidate_rule: str = "paper",
) -> list[dict[str, Any]]:
    """Per (protocol, scheme) rows of the records of one value (all its points).

    Every episode is matched across schemes by :func:`episode_key`, so the reference and the optimum
    of a learned scheme's episode come from the baselines scored on that same episode of the same
    config (a variant trained under another candidate rule is compared with the baselines played on
    its own config's episodes, never with another config's). The closest-BS throughput recorded by
    the training env and recomputed by the baselines must agree (they are the same episode),
    otherwise ``RuntimeError``.

    Rows: every learned variant; every baseline scored under the scenario's ``candidate_rule``; and the
    candidate-set bounds (:data:`~reqiba_sb3.evaluation.schemes.CANDIDATE_BOUNDS`) scored under the
    other rules, as :func:`~reqiba_sb3.evaluation.schemes.baseline_scheme` ids (the other baselines
    of those rules only serve as references).

    :param records: :data:`~reqiba_sb3.experiments.points.POINT_RECORD_FIELDS` dicts.
    :param reference: scheme the throughput is normalised by ("closest" or any scored baseline).
    :param online_episodes: training-episode indices the online protocol keeps (None: all).
    :param candidate_rule: the scenario's candidate rule.
    """
    keep = None if online_episodes is None else set(online_episodes)
    recs = [r for r in records if r["protocol"] != "online" or keep is None or r["episode"] in keep]
    episodes = index_episodes(recs)
    order = scheme_ids()
    rows = []
    for protocol in PROTOCOLS:
        groups: dict[str, list[Mapping[str, Any]]] = {}
        for r in recs:
            scheme = _row_scheme(r, candidate_rule)
            if r["protocol"] == protocol and scheme is not None:
                groups.setdefault(scheme, []).append(r)
        for scheme in sorted(groups, key=lambda s: order.index(s) if s in order else len(order)):
            rs = groups[scheme]
            refs = [_reference(episodes[episode_key(r)], reference, r) for r in rs]
            optima = [episodes[episode_key(r)]["optimum"] for r in rs]
            rows.append(
                {
                    "protocol": protocol,
                    "scheme": scheme,
                    "label": scheme_label(scheme),
                    "candidate_rule": rs[0]["candidate_rule"],
                    "reference": reference,
                    **summarise(with_ratios(rs, refs, optima), refs),
                }
            )
    return rows


def index_episodes(records: Iterable[Mapping[str, Any]]) -> dict[EpisodeKey, dict[str, Any]]:
    """Per episode (:func:`episode_key`): its closest-BS throughput, the optimum's (NaN if no record
    has it) and every baseline's throughput (``"schemes"``).

    :raises RuntimeError: two records of one episode with different closest-BS throughputs (the
        training env's and the baselines' recomputation must agree: they are the same episode).
    """
    by_episode: dict[EpisodeKey, dict[str, Any]] = {}
    for r in records:
        key = episode_key(r)
        e = by_episode.setdefault(key, {"closest": r["closest_throughput"], "optimum": math.nan, "schemes": {}})
        if not math.isclose(e["closest"], r["closest_throughput"], rel_tol=1e-9, abs_tol=1e-9):
            raise RuntimeError(
                f"episode {key}: closest-BS throughput {r['closest_throughput']} ({r['scheme']}) differs from "
                f"{e['closest']} recorded by another scheme: the episodes are not the same (training episodes "
                "not reproducible?)"
            )
        if math.isfinite(r["optimum_throughput"]):
            e["optimum"] = r["optimum_throughput"]
        if r["scheme"] in BASELINES:
            e["schemes"][r["scheme"]] = r["throughput"]
    return by_episode


def _row_scheme(record: Mapping[str, Any], candidate_rule: str) -> str | None:
    """The record's row id, or None if it only serves as a reference."""
    if record["scheme"] not in BASELINES:
        return record["scheme"]
    if record["candidate_rule"] == candidate_rule or record["scheme"] in CANDIDATE_BOUNDS:
        return baseline_scheme(record["scheme"], record["candidate_rule"])
    return None


def _reference(episode: Mapping[str, Any], reference: str, record: Mapping[str, Any]) -> float:
    """The reference throughput of ``record``'s episode (the closest BS's or a scored baseline's)."""
    if reference == "closest":
        return float(episode["closest"])
    if reference not in episode["schemes"]:
        raise ReqibaValueError(
            f"reference={reference!r} was not scored on episode {episode_key(record)}: add it to the schemes"
        )
    return float(episode["schemes"][reference])
