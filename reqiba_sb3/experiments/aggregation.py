"""Aggregation of a sweep value's per-episode records into :data:`ROW_COLUMNS` rows (per protocol x scheme).

The SPEC's normalised throughput (mean over episodes of scheme / reference on the same episode,
reference = closest BS unless chosen otherwise) with its 95% CI and median, the ratio of mean
throughputs, handover rate per minute, fraction of the optimum, mean throughput.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from reqiba_sb3.baselines import BASELINES
from reqiba_sb3.evaluation.metrics import mean_ci
from reqiba_sb3.experiments.definitions import LEARNED_SCHEMES, PROTOCOLS, SCHEME_LABELS

#: Columns of the sweep CSV (one row per value x scheme x protocol); ``*_ci95`` are 95% Student-t
#: half-widths; ``normalised_*`` are per-episode ratios to ``reference`` on the same episode.
ROW_COLUMNS: tuple[str, ...] = (
    "sweep",
    "parameter",
    "value",
    "protocol",
    "scheme",
    "label",
    "episodes",
    "reference",
    "normalised_throughput_mean",
    "normalised_throughput_ci95",
    "normalised_throughput_median",
    "throughput_ratio_of_means",
    "throughput_mean",
    "throughput_ci95",
    "handover_rate_per_min_mean",
    "handover_rate_per_min_ci95",
    "fraction_of_optimum_mean",
    "fraction_of_optimum_ci95",
    "rate_mean",
    "mean_sinr_db_mean",
)


def episode_stats(recs: Sequence[Mapping[str, Any]], reference: Sequence[float]) -> dict[str, float]:
    """The statistics columns of :data:`ROW_COLUMNS` (``episodes`` to ``mean_sinr_db_mean``) of the
    per-episode records of one scheme.

    :param recs: per-episode records with ``throughput``, ``optimum_throughput`` and ``rate`` (bit/s/Hz
        summed over the episode), ``handover_rate_per_min`` (1/min) and ``mean_sinr_db`` (dB).
    :param reference: the reference scheme's throughput on each of those episodes (same order and units).
    """
    thr = np.array([r["throughput"] for r in recs], dtype=np.float64)
    ref = np.asarray(reference, dtype=np.float64)
    opt = np.array([r["optimum_throughput"] for r in recs], dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(ref > 0, thr / ref, np.nan)
        frac = np.where(opt > 0, thr / opt, np.nan)
    finite = ratio[np.isfinite(ratio)]
    norm, norm_ci = mean_ci(ratio)
    t_mean, t_ci = mean_ci(thr)
    ho, ho_ci = mean_ci([r["handover_rate_per_min"] for r in recs])
    fr, fr_ci = mean_ci(frac)
    ref_mean = float(np.mean(ref))
    return {
        "episodes": len(recs),
        "normalised_throughput_mean": norm,
        "normalised_throughput_ci95": norm_ci,
        "normalised_throughput_median": float(np.median(finite)) if finite.size else math.nan,
        "throughput_ratio_of_means": t_mean / ref_mean if ref_mean > 0 else math.nan,
        "throughput_mean": t_mean,
        "throughput_ci95": t_ci,
        "handover_rate_per_min_mean": ho,
        "handover_rate_per_min_ci95": ho_ci,
        "fraction_of_optimum_mean": fr,
        "fraction_of_optimum_ci95": fr_ci,
        "rate_mean": float(np.mean([r["rate"] for r in recs])),
        "mean_sinr_db_mean": mean_ci([r["mean_sinr_db"] for r in recs])[0],
    }


def aggregate_value(
    records: Sequence[Mapping[str, Any]], reference: str = "closest", online_episodes: Iterable[int] | None = None
) -> list[dict[str, Any]]:
    """Per (protocol, scheme) rows of the records of one value (all its points).

    Every episode is matched across schemes by ``(protocol, training seed, episode)`` (held-out
    episodes by their reset seed only): the reference and the optimum of a learned scheme's episode
    come from the baselines scored on that same episode. The closest-BS throughput recorded by the
    training env and recomputed by the baselines must agree (they are the same episode), otherwise
    ``RuntimeError``.

    :param records: :data:`~reqiba_sb3.experiments.points.RECORD_FIELDS` dicts.
    :param reference: scheme the throughput is normalised by ("closest" or any scored baseline).
    :param online_episodes: training-episode indices the online protocol keeps (None: all).
    """
    keep = None if online_episodes is None else set(online_episodes)
    recs = [r for r in records if r["protocol"] != "online" or keep is None or r["episode"] in keep]

    def key(r: Mapping[str, Any]) -> tuple[str, int | None, int]:
        return (r["protocol"], r["train_seed"] if r["protocol"] == "online" else None, r["episode"])

    by_episode: dict[tuple[str, int | None, int], dict[str, Any]] = {}
    for r in recs:
        e = by_episode.setdefault(key(r), {"closest": r["closest_throughput"], "optimum": math.nan, "schemes": {}})
        if not math.isclose(e["closest"], r["closest_throughput"], rel_tol=1e-9, abs_tol=1e-9):
            raise RuntimeError(
                f"episode {key(r)}: closest-BS throughput {r['closest_throughput']} ({r['scheme']}) differs from "
                f"{e['closest']} recorded by another scheme: the episodes are not the same (training episodes "
                "not reproducible?)"
            )
        if math.isfinite(r["optimum_throughput"]):
            e["optimum"] = r["optimum_throughput"]
        if r["scheme"] in BASELINES:
            e["schemes"][r["scheme"]] = r["throughput"]
    rows = []
    order = [*LEARNED_SCHEMES.values(), *BASELINES]
    for protocol in PROTOCOLS:
        mine = [r for r in recs if r["protocol"] == protocol]
        names = sorted({r["scheme"] for r in mine}, key=lambda s: order.index(s) if s in order else len(order))
        for scheme in names:
            rs = [r for r in mine if r["scheme"] == scheme]
            refs = []
            for r in rs:
                e = by_episode[key(r)]
                if reference == "closest":
                    refs.append(e["closest"])
                elif reference in e["schemes"]:
                    refs.append(e["schemes"][reference])
                else:
                    raise ValueError(
                        f"reference={reference!r} was not scored on episode {key(r)}: add it to the schemes"
                    )
            filled = [{**r, "optimum_throughput": by_episode[key(r)]["optimum"]} for r in rs]
            rows.append(
                {
                    "protocol": protocol,
                    "scheme": scheme,
                    "label": SCHEME_LABELS.get(scheme, scheme),
                    "reference": reference,
                    **episode_stats(filled, refs),
                }
            )
    return rows
