"""Aggregation of a sweep value's per-episode records into :data:`SWEEP_COLUMNS` rows (protocol x
scheme, over the training seeds) and :data:`PER_SEED_COLUMNS` rows (protocol x scheme x training seed).

Each row is :func:`~reqiba_sb3.evaluation.statistics.summarise` of one scheme's episodes grouped by training
seed, each episode normalised by the reference scheme and the optimum played on that same episode: per
seed the ratios of means, across seeds their mean, with 95% bootstrap intervals:

- a learned scheme's over its training seeds and episodes (two-level: the seeds drawn, then the
  episodes of each drawn seed; online every seed has its own training episodes, held-out every seed
  plays the same held-out episodes, drawn once per replicate for all seeds); with one seed, over its
  episodes only;
- a baseline's over episodes only: it is deterministic given the episodes, so its online episodes
  (those of every training seed's episode sequence) are resampled within each seed's sequence.

A per-seed row is the same summary of one seed's episodes (its interval over those episodes).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from reqiba_sb3.baselines import BASELINES
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.evaluation.schemes import CANDIDATE_BOUNDS, baseline_scheme, scheme_ids, scheme_label
from reqiba_sb3.evaluation.statistics import STAT_COLUMNS, summarise
from reqiba_sb3.experiments.sweep.definitions import PROTOCOLS

_HEAD = ("sweep", "parameter", "value", "protocol", "scheme", "label", "candidate_rule", "reference")
#: Columns of the sweep CSV (one row per value x protocol x scheme, over the training seeds): where the
#: row is, which scheme (id and label) and the reference its ``normalised_*`` columns divide by, the
#: number of training seeds of a learned row (empty for baselines), then
#: :data:`~reqiba_sb3.evaluation.statistics.STAT_COLUMNS` (per seed, then the mean over the seeds; ``*_ci95_low``
#: / ``*_ci95_high``: the two-level bootstrap interval of the module docstring).
SWEEP_COLUMNS: tuple[str, ...] = (*_HEAD, "training_seeds", *STAT_COLUMNS)
#: Columns of the per-seed CSV (one row per value x protocol x scheme x training seed): as
#: :data:`SWEEP_COLUMNS` with ``training_seed`` (the model's seed, or for an online baseline the seed
#: whose training episodes it played; empty for held-out baselines, whose episodes no seed owns); its
#: intervals are over that seed's episodes.
PER_SEED_COLUMNS: tuple[str, ...] = (*_HEAD, "training_seed", *STAT_COLUMNS)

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
    """Per (protocol, scheme) rows of the records of one value (all its points, over the training seeds),
    with the bootstrap intervals of the module docstring.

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

    :param records: :data:`~reqiba_sb3.experiments.sweep.points.POINT_RECORD_FIELDS` dicts.
    :param reference: scheme the throughput is normalised by ("closest" or any scored baseline).
    :param online_episodes: training-episode indices the online protocol keeps (None: all).
    :param candidate_rule: the scenario's candidate rule.
    """
    rows = []
    for head, by_seed, learned in _row_groups(records, reference, online_episodes, candidate_rule):
        _check_episodes(head, by_seed)
        stats = summarise(
            list(by_seed.values()),
            reference="reference_throughput",
            resample_groups=learned,
            shared_episodes=head["protocol"] == "heldout",
        )
        rows.append({**head, "training_seeds": len(by_seed) if learned else None, **stats})
    return rows


def aggregate_value_per_seed(
    records: Sequence[Mapping[str, Any]],
    reference: str = "closest",
    online_episodes: Iterable[int] | None = None,
    candidate_rule: str = "paper",
) -> list[dict[str, Any]]:
    """Per (protocol, scheme, training seed) rows (:data:`PER_SEED_COLUMNS` minus the sweep's columns)
    of the records of one value; arguments as :func:`aggregate_value`. Seeds in increasing order; a
    held-out baseline has one row, with ``training_seed`` None."""
    rows = []
    for head, by_seed, _ in _row_groups(records, reference, online_episodes, candidate_rule):
        for seed, rs in by_seed.items():
            rows.append({**head, "training_seed": seed, **summarise([rs], reference="reference_throughput")})
    return rows


#: A row's records (with ``reference_throughput`` and the optimum's), by training seed (None: held-out baselines).
SeedGroups = dict[int | None, list[dict[str, Any]]]


def _row_groups(
    records: Sequence[Mapping[str, Any]],
    reference: str,
    online_episodes: Iterable[int] | None,
    candidate_rule: str,
) -> list[tuple[dict[str, Any], SeedGroups, bool]]:
    """(row head, its records by training seed, whether the scheme is learned) per (protocol, scheme),
    in the rows' order; each record with the ``reference_throughput`` and ``optimum_throughput`` of its
    episode, sorted by episode within its seed."""
    keep = None if online_episodes is None else set(online_episodes)
    recs = [r for r in records if r["protocol"] != "online" or keep is None or r["episode"] in keep]
    episodes = index_episodes(recs)
    order = scheme_ids()
    out = []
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
            by_seed: SeedGroups = {}
            for r, ref, opt in zip(rs, refs, optima, strict=True):
                by_seed.setdefault(r["train_seed"], []).append(
                    {**r, "reference_throughput": ref, "optimum_throughput": opt}
                )
            head = {
                "protocol": protocol,
                "scheme": scheme,
                "label": scheme_label(scheme),
                "candidate_rule": rs[0]["candidate_rule"],
                "reference": reference,
            }
            ordered = {s: sorted(by_seed[s], key=lambda r: r["episode"]) for s in sorted(by_seed, key=_seed_order)}
            out.append((head, ordered, rs[0]["scheme"] not in BASELINES))
    return out


def _seed_order(seed: int | None) -> int:
    return -1 if seed is None else seed


def _check_episodes(head: Mapping[str, Any], by_seed: SeedGroups) -> None:
    """Every seed of a row has as many episodes, and held out the same ones (the bootstrap's designs)."""
    sizes = {len(rs) for rs in by_seed.values()}
    if len(sizes) != 1:
        raise RuntimeError(
            f"row {head['protocol']} {head['scheme']}: training seeds with different episode counts "
            f"{ {s: len(rs) for s, rs in by_seed.items()} }: the bootstrap needs as many per seed"
        )
    if head["protocol"] == "heldout" and len({tuple(r["episode"] for r in rs) for rs in by_seed.values()}) != 1:
        raise RuntimeError(f"row heldout {head['scheme']}: the training seeds were scored on different episodes")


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
