"""The look-ahead table (docs/lookahead.md): the learned look-ahead agent, the look-ahead planner and the
greedy ``ipnn_sinr`` as fractions of the exact optimum, over several training seeds (ours).

For each case (UAV height, turn probability) and each training seed, the agent is trained with
``reqiba train``'s API (preset ``lookahead`` unless told otherwise, its scenario fields on the case's
scenario), then scored with the planner, ``ipnn_sinr`` and the exact optimum on the same episodes:

- held-out: the episodes of reset seeds ``eval_seed .. eval_seed + eval_episodes - 1`` (never seen in
  training; the test protocol uses ``2_000_000..``, evaluation's default range, and the validation
  protocol ``1_000_000..``, the training eval callback's);
- online: the agent's own training episodes, the last 3/4 of them (replayed from the training seed:
  the env's generator is the only source of its worlds and initial associations).

Per case, every column is by the one summary rule (:func:`~reqiba_sb3.evaluation.statistics.summarise`):
per training seed the ratio of means over its episodes (throughput / the exact optimum's on the same
episodes; the agent's throughput / ``ipnn_sinr``'s), then the mean over the seeds, with the two-level 95%
bootstrap interval (seeds, then the held-out episodes, drawn once for every seed); handovers per minute.
Every training run and its scores
go to ``<out-dir>/records/<case>_seed<s>.json`` as it finishes, so an interrupted report resumes (and
``--table-only`` tabulates the runs of several processes)::

    python -m reqiba_sb3.cli.lookahead_report --out-dir docs/results/lookahead/test \\
        --train-seeds 0 1 2 --eval-seed 2000000 --eval-episodes 100 --heights 20 50 100 150 200 \\
        --turn-cases 100:0.5
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reqiba_sb3.baselines import make_env, optimal_association, sequence_value
from reqiba_sb3.common.errors import ReqibaFileError, shorten
from reqiba_sb3.common.file_reading import MAX_JSON_BYTES, json_object, read_bytes
from reqiba_sb3.common.files import write_text_atomic
from reqiba_sb3.common.provenance import (
    PROVENANCE_COLUMNS,
    provenance_fields,
    provenance_line,
    provenance_record,
    settings_hash,
    with_provenance,
    write_provenance_record,
)
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import channel
from reqiba_sb3.evaluation import episode_metrics, evaluate_schemes
from reqiba_sb3.evaluation.models import ModelScheme
from reqiba_sb3.evaluation.runner import SchemeSpec
from reqiba_sb3.evaluation.statistics import CI_NOTE, SUMMARY_RULE, column_title, summarise
from reqiba_sb3.evaluation.tables import markdown_table, write_csv_atomic
from reqiba_sb3.training import train

#: Schemes scored besides the agent (registry names).
BASELINE_SCHEMES = ("ipnn_sinr", "lookahead_planner")
AGENT = "agent"
#: Fraction of the training episodes the online protocol skips (the first quarter: mostly exploration).
ONLINE_SKIP = 0.25


@dataclass(frozen=True)
class ReportSettings:
    """What every run of a report shares.

    :param preset: the training preset (``lookahead`` by default in the command).
    :param episodes: training episodes (None: the preset's).
    :param eval_seed: the first held-out reset seed.
    :param eval_episodes: held-out episodes per run.
    :param command: the command line that reproduces the report (written under the table).
    """

    preset: str
    episodes: int | None
    eval_seed: int
    eval_episodes: int
    command: str


def case_name(height_m: float, turn_probability: float) -> str:
    """File-name of a case, e.g. ``h100_q0``."""
    return f"h{height_m:g}_q{turn_probability:g}"


def case_config(height_m: float, turn_probability: float, scenario: Mapping[str, Any]) -> ReqibaConfig:
    """The scenario of a case: Table I with the preset's scenario fields, the height and the turn probability."""
    return ReqibaConfig(**{**scenario, "uav_height_m": height_m, "turn_probability": turn_probability})


def held_out_scores(
    model: Any, config: ReqibaConfig, seeds: Sequence[int]
) -> tuple[dict[str, dict[str, list[float]]], list[float]]:
    """Per scheme (the agent, :data:`BASELINE_SCHEMES`): throughput (bit/s/Hz summed over the episode),
    fraction of the optimum and handovers/min per episode; and the exact optimum's throughput per episode."""

    schemes: list[SchemeSpec] = [*BASELINE_SCHEMES, ModelScheme(model, AGENT, config=config)]
    result = evaluate_schemes(config, schemes, seeds, optimum=True, progress=False)
    out: dict[str, dict[str, list[float]]] = {}
    for r in result.records:
        s = out.setdefault(r["scheme"], {"throughput": [], "fraction": [], "handovers_per_min": []})
        s["throughput"].append(float(r["throughput"]))
        s["fraction"].append(float(r["fraction_of_optimum"]))
        s["handovers_per_min"].append(float(r["handover_rate_per_min"]))
    optimum = [float(r["optimum_throughput"]) for r in result.records if r["scheme"] == AGENT]
    return out, optimum


def online_optima(
    config: ReqibaConfig, seed: int, episodes: int, summaries: Sequence[Mapping[str, float]] = (), first: int = 0
) -> list[float]:
    """The exact optimum's throughput on each training episode (one env seeded ``seed``), replayed in order.

    :param episodes: training episodes to replay.
    :param summaries: the training summaries, if known: each replayed episode's closest-BS throughput is
        checked against them.
    :param first: the first episode whose optimum is wanted (the earlier ones are only reset, to advance the
        env's generator); the list starts there.
    :raises RuntimeError: a replayed episode's closest-BS throughput differs from the training summary's
        (the replay would not be the training's episodes).
    """

    env = make_env(config)
    tau = config.handover_penalty
    out = []
    for i in range(episodes):
        env.reset(seed=seed if i == 0 else None)
        sc, initial = env.scenario, env.initial_bs
        assert sc is not None  # reset() built it
        if summaries:
            closest = episode_metrics(sc, sc.closest_ids, initial, tau).throughput
            if not math.isclose(closest, summaries[i]["closest_throughput"], rel_tol=1e-9, abs_tol=1e-9):
                raise RuntimeError(f"training episode {i} of seed {seed} could not be replayed (closest throughput)")
        if i < first:
            continue
        rates = channel.rate(sc.directional_sinr())
        out.append(sequence_value(rates, optimal_association(rates, tau, initial), tau, initial))
    return out


def run_case(
    height_m: float,
    turn_probability: float,
    seed: int,
    settings: ReportSettings,
    scenario: Mapping[str, Any],
    hyperparams: Mapping[str, Any],
) -> dict[str, Any]:
    """Train one agent and score it (held-out and online); the JSON record of the run."""

    config = case_config(height_m, turn_probability, scenario)
    start = time.perf_counter()
    result = train(
        config, preset_name=settings.preset, episodes=settings.episodes, seed=seed, overrides=dict(hyperparams)
    )
    train_s = time.perf_counter() - start
    seeds = range(settings.eval_seed, settings.eval_seed + settings.eval_episodes)
    held_out, optimum = held_out_scores(result.model, config, seeds)
    online_opt = online_optima(config, seed, len(result.episodes), result.episodes)
    skip = int(len(online_opt) * ONLINE_SKIP)
    online_thr = [s["throughput"] for s in result.episodes]
    return {
        "case": case_name(height_m, turn_probability),
        "uav_height_m": height_m,
        "turn_probability": turn_probability,
        "train_seed": seed,
        "preset": settings.preset,
        "episodes": len(result.episodes),
        "hyperparams": dict(hyperparams),
        "scenario": config.to_dict(),
        "eval_seeds": [seeds.start, seeds.stop - 1],
        "train_seconds": round(train_s, 1),
        "held_out": held_out,
        "held_out_optimum_throughput": optimum,
        "online_fraction": [t / o for t, o in zip(online_thr[skip:], online_opt[skip:], strict=True)],
        "online_throughput": online_thr[skip:],
        "online_optimum_throughput": online_opt[skip:],
        "online_handovers_per_min": [s["handover_rate_per_min"] for s in result.episodes[skip:]],
        "provenance": provenance_fields(
            record_settings(settings, scenario, hyperparams, height_m, turn_probability, seed), REPORT_BEHAVIOUR
        ),
    }


def backfill_throughputs(
    record: dict[str, Any], cache: dict[Any, Any] | None = None, online: bool = True
) -> dict[str, Any]:
    """A record of an earlier version of :func:`run_case` (fractions of the optimum only) with the
    throughputs the summary rule needs: the exact optimum's throughput on every held-out and kept training
    episode is computed again (deterministic: the same worlds from the same seeds), each scheme's throughput
    is its recorded fraction times it. Nothing is trained or played again but ``ipnn_sinr`` and the optimum.

    :param cache: held-out optima by (scenario, seeds), shared between the seeds of a case.
    :param online: also the kept training episodes (a replay of every training episode: most of the cost);
        False: the held-out episodes only, the online columns then stay empty in the table.
    :raises RuntimeError: ``ipnn_sinr`` played again does not give its recorded fractions (today's worlds
        or scores are not those of the record: the record cannot be completed, only run again).
    """
    if "held_out_optimum_throughput" in record and ("online_throughput" in record or not online):
        return record
    config = ReqibaConfig(**record["scenario"])
    if "held_out_optimum_throughput" in record:  # held out done before: the online part only
        return _backfill_online(record, config)
    first, last = record["eval_seeds"]
    key = (json.dumps(record["scenario"], sort_keys=True), first, last)
    cache = {} if cache is None else cache
    if key not in cache:
        again = evaluate_schemes(config, ["ipnn_sinr", "optimum"], range(first, last + 1), progress=False)
        cache[key] = (again.values("ipnn_sinr", "fraction_of_optimum"), again.values("optimum", "throughput"))
    ipnn, optimum = cache[key]
    if not np.allclose(ipnn, record["held_out"]["ipnn_sinr"]["fraction"], rtol=1e-9, atol=1e-12):
        raise RuntimeError(f"{record['case']} seed {record['train_seed']}: ipnn_sinr scores differ from the record's")
    out = json.loads(json.dumps(record))
    for scores in out["held_out"].values():
        scores["throughput"] = [float(f * o) for f, o in zip(scores["fraction"], optimum, strict=True)]
    out["held_out_optimum_throughput"] = [float(o) for o in optimum]
    out["backfilled"] = "throughputs = recorded fractions x the optimum computed again (backfill_throughputs)"
    return _backfill_online(out, config) if online else out


def _backfill_online(record: dict[str, Any], config: ReqibaConfig) -> dict[str, Any]:
    """The online part of :func:`backfill_throughputs`: the kept training episodes replayed."""
    out = json.loads(json.dumps(record))
    kept = len(record["online_fraction"])
    online_opt = online_optima(config, record["train_seed"], record["episodes"], first=record["episodes"] - kept)
    out["online_optimum_throughput"] = online_opt
    out["online_throughput"] = [float(f * o) for f, o in zip(record["online_fraction"], online_opt, strict=True)]
    return out


#: Columns of ``table.csv`` (then :data:`~reqiba_sb3.common.provenance.PROVENANCE_COLUMNS`): ``*_pct`` are
#: throughput / the exact optimum's (ratio of means per seed, mean over the seeds) in %; ``*_ci95_low`` /
#: ``*_ci95_high`` the two-level 95% bootstrap interval; ``agent_over_ipnn_sinr_pct`` the agent's throughput /
#: ``ipnn_sinr``'s on the same episodes (ratio of means) - 1, in %; the extras ``agent_pct_mean_of_ratios`` and
#: ``agent_online_pct_mean_of_ratios`` (the mean of per-episode fractions; the online ratio of means is empty
#: for records completed on their held-out episodes only).
TABLE_COLUMNS: tuple[str, ...] = (
    "case",
    "uav_height_m",
    "turn_probability",
    "train_seeds",
    "agent_pct",
    "agent_pct_ci95_low",
    "agent_pct_ci95_high",
    "agent_min_seed_pct",
    "ipnn_sinr_pct",
    "planner_pct",
    "agent_over_ipnn_sinr_pct",
    "agent_over_ipnn_sinr_pct_ci95_low",
    "agent_over_ipnn_sinr_pct_ci95_high",
    "agent_ho_per_min",
    "ipnn_sinr_ho_per_min",
    "planner_ho_per_min",
    "agent_online_pct",
    "agent_online_pct_ci95_low",
    "agent_online_pct_ci95_high",
    "agent_online_ho_per_min",
    "agent_pct_mean_of_ratios",
    "agent_online_pct_mean_of_ratios",
)
#: Behaviour of the table as the settings hash sees it.
REPORT_BEHAVIOUR: dict[str, Any] = {"table": {"format": 3, "columns": list(TABLE_COLUMNS)}, "summary": SUMMARY_RULE}


def record_settings(
    settings: ReportSettings,
    scenario: Mapping[str, Any],
    hyperparams: Mapping[str, Any],
    height_m: float,
    turn_probability: float,
    seed: int,
) -> dict[str, Any]:
    """What one run's record depends on (hashed into its provenance)."""
    return {
        "preset": settings.preset,
        "episodes": settings.episodes,
        "eval_seed": settings.eval_seed,
        "eval_episodes": settings.eval_episodes,
        "scenario": case_config(height_m, turn_probability, scenario).to_dict(),
        "hyperparams": dict(hyperparams),
        "train_seed": seed,
    }


def _episodes(
    throughput: Sequence[float], optimum: Sequence[float], ho: Sequence[float], **more: Sequence[float]
) -> list[dict[str, float]]:
    nan = math.nan
    return [
        {"throughput": t, "optimum_throughput": o, "handover_rate_per_min": h, "rate": nan, "handovers": nan,
         "mean_sinr_db": nan, "closest_throughput": nan, **{k: v[i] for k, v in more.items()}}
        for i, (t, o, h) in enumerate(zip(throughput, optimum, ho, strict=True))
    ]  # fmt: skip


def read_record(path: Path) -> dict[str, Any]:
    """A run's record file (:func:`run_case` writes it), every value the table reads checked: the bounded
    JSON reader, then the keys, their types, and non-empty lists of finite numbers.

    :param path: the record file.
    :raises ReqibaFileError: one line naming the file and the key.
    """
    where = f"record file {path}"
    record = json_object(read_bytes(path, MAX_JSON_BYTES, "record file"), where)

    def bad(key: str, allowed: str, value: Any) -> ReqibaFileError:
        return ReqibaFileError(f"{where}: {key}={shorten(value, 60)} is invalid: allowed {allowed}")

    def numbers(key: str, value: Any) -> None:
        if not (isinstance(value, list) and value and all(_finite(x) for x in value)):
            raise bad(key, "a non-empty list of finite numbers", value)

    if not isinstance(record.get("case"), str):
        raise bad("case", "a string", record.get("case"))
    for key in ("uav_height_m", "turn_probability", "train_seconds"):
        if not _finite(record.get(key)):
            raise bad(key, "a finite number", record.get(key))
    for key in ("train_seed", "episodes"):
        if not _integer(record.get(key)):
            raise bad(key, "an integer", record.get(key))
    if not isinstance(record.get("hyperparams"), dict):
        raise bad("hyperparams", "a mapping", record.get("hyperparams"))
    seeds = record.get("eval_seeds")
    if not (isinstance(seeds, list) and len(seeds) == 2 and all(_integer(x) for x in seeds)):
        raise bad("eval_seeds", "two integers", seeds)
    held_out = record.get("held_out")
    if not isinstance(held_out, dict):
        raise bad("held_out", "a mapping of schemes", held_out)
    for scheme in (AGENT, *BASELINE_SCHEMES):
        scores = held_out.get(scheme)
        if not isinstance(scores, dict):
            raise bad(f"held_out.{scheme}", "a mapping", scores)
        for key in ("fraction", "handovers_per_min"):
            numbers(f"held_out.{scheme}.{key}", scores.get(key))
    for key in ("online_fraction", "online_handovers_per_min"):
        numbers(key, record.get(key))
    return record


def _integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def table_rows(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per case (:data:`TABLE_COLUMNS`), by the summary rule over its training seeds.

    :param records: :func:`run_case` records with throughputs (:func:`backfill_throughputs` completes older ones).
    """
    rows = []
    for case in dict.fromkeys(r["case"] for r in records):
        runs = sorted((r for r in records if r["case"] == case), key=lambda r: r["train_seed"])

        def groups(scheme: str, runs: list = runs) -> list[list[dict[str, float]]]:
            return [
                _episodes(
                    r["held_out"][scheme]["throughput"],
                    r["held_out_optimum_throughput"],
                    r["held_out"][scheme]["handovers_per_min"],
                    ipnn_throughput=r["held_out"]["ipnn_sinr"]["throughput"],
                )
                for r in runs
            ]

        agent = summarise(groups(AGENT), reference="ipnn_throughput", shared_episodes=True)
        # the baselines are deterministic: every seed's record holds the same episodes, so one group
        greedy, planner = (summarise(groups(s)[:1], reference="ipnn_throughput") for s in BASELINE_SCHEMES)
        frac, over = "fraction_of_optimum_ratio_of_means", "normalised_throughput_ratio_of_means"
        if all("online_throughput" in r for r in runs):
            online = summarise(
                [
                    _episodes(r["online_throughput"], r["online_optimum_throughput"], r["online_handovers_per_min"])
                    for r in runs
                ]
            )
        else:  # records completed on their held-out episodes only (backfill_throughputs(online=False))
            online = {f"{frac}{x}": math.nan for x in ("", "_ci95_low", "_ci95_high")}
            online["handover_rate_per_min_mean"] = float(
                np.mean([np.mean(r["online_handovers_per_min"]) for r in runs])
            )
        online_mor = float(np.mean([np.mean(r["online_fraction"]) for r in runs]))
        per_seed = [summarise([g], n_resamples=1)["fraction_of_optimum_ratio_of_means"] for g in groups(AGENT)]

        def pct(row: Mapping[str, Any], key: str, minus: float = 0.0) -> float:
            return round(100.0 * (float(row[key]) - minus), 2)

        rows.append(
            {
                "case": case,
                "uav_height_m": runs[0]["uav_height_m"],
                "turn_probability": runs[0]["turn_probability"],
                "train_seeds": " ".join(str(r["train_seed"]) for r in runs),
                "agent_pct": pct(agent, frac),
                "agent_pct_ci95_low": pct(agent, f"{frac}_ci95_low"),
                "agent_pct_ci95_high": pct(agent, f"{frac}_ci95_high"),
                "agent_min_seed_pct": round(100.0 * min(per_seed), 2),
                "ipnn_sinr_pct": pct(greedy, frac),
                "planner_pct": pct(planner, frac),
                "agent_over_ipnn_sinr_pct": pct(agent, over, 1.0),
                "agent_over_ipnn_sinr_pct_ci95_low": pct(agent, f"{over}_ci95_low", 1.0),
                "agent_over_ipnn_sinr_pct_ci95_high": pct(agent, f"{over}_ci95_high", 1.0),
                "agent_ho_per_min": round(float(agent["handover_rate_per_min_mean"]), 2),
                "ipnn_sinr_ho_per_min": round(float(greedy["handover_rate_per_min_mean"]), 2),
                "planner_ho_per_min": round(float(planner["handover_rate_per_min_mean"]), 2),
                "agent_online_pct": pct(online, frac),
                "agent_online_pct_ci95_low": pct(online, f"{frac}_ci95_low"),
                "agent_online_pct_ci95_high": pct(online, f"{frac}_ci95_high"),
                "agent_online_ho_per_min": round(float(online["handover_rate_per_min_mean"]), 2),
                "agent_pct_mean_of_ratios": pct(agent, "fraction_of_optimum_mean_of_ratios"),
                "agent_online_pct_mean_of_ratios": round(100.0 * online_mor, 2),
            }
        )
    return rows


def table_settings(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """What the table depends on: every record's settings hash (in case order, then seed order)."""
    return {"records": {f"{r['case']}_seed{r['train_seed']}": _record_hash(r) for r in records}}


def _record_hash(record: Mapping[str, Any]) -> str:
    prov = record.get("provenance")
    if prov:
        return str(prov["settings_hash"])
    # a record of an earlier version: the hash of its own settings fields
    keys = ("preset", "episodes", "hyperparams", "scenario", "eval_seeds", "train_seed")
    return settings_hash({k: record[k] for k in keys}, {"record": "before provenance"})


def write_table(out_dir: Path, records: Sequence[Mapping[str, Any]], settings: ReportSettings) -> None:
    rows = table_rows(records)
    if not rows:
        return
    fields = provenance_fields(table_settings(records), REPORT_BEHAVIOUR)
    write_csv_atomic(out_dir / "table.csv", with_provenance(rows, fields), [*TABLE_COLUMNS, *PROVENANCE_COLUMNS])
    first = records[0]
    head = (
        f"# Look-ahead: agent vs planner vs ipnn_sinr (% of the exact optimum)\n\n"
        f"Preset `{settings.preset}` (episodes {first['episodes']}, hyperparameter overrides {first['hyperparams']}); "
        f"training seeds per case in the table; held-out = reset seeds {first['eval_seeds'][0]}.."
        f"{first['eval_seeds'][1]} "
        f"({settings.eval_episodes} episodes, the same for every scheme); online = the agent's last "
        f"{100 * (1 - ONLINE_SKIP):g}% training episodes. "
        f"`*_pct`: {column_title('fraction_of_optimum_ratio_of_means')} "
        "in %, per training seed, then the mean over the seeds (`agent_min_seed_pct`: the lowest seed); "
        "`agent_over_ipnn_sinr_pct`: the agent's throughput / `ipnn_sinr`'s on the same episodes (ratio of means) "
        f"- 1, in %; `*_mean_of_ratios`: the extras, means of per-episode fractions; {CI_NOTE}.\n"
        "Reproduce: `" + settings.command + "`\n\n"
    )
    columns = list(TABLE_COLUMNS)
    body = [[str(r[c]) for c in columns] for r in rows]
    write_text_atomic(
        out_dir / "table.md",
        head + markdown_table(columns, body, align_right_from=1) + "\n" + provenance_line(fields) + "\n",
    )
    write_provenance_record(
        out_dir,
        provenance_record(
            "lookahead_report",
            table_settings(records),
            REPORT_BEHAVIOUR,
            {"table.csv": [*TABLE_COLUMNS, *PROVENANCE_COLUMNS], "table.md": []},
        ),
    )


def run_report(
    out_dir: Path,
    cases: Sequence[tuple[float, float]],
    train_seeds: Sequence[int],
    settings: ReportSettings,
    scenario: Mapping[str, Any],
    hyperparams: Mapping[str, Any],
    *,
    table_only: bool = False,
    online: bool = True,
) -> list[dict[str, Any]]:
    """Train and score every (case, training seed) not yet in ``<out_dir>/records`` (each record written as
    it finishes), then write the table; the records of the table.

    :param cases: (UAV height in m, turn probability) pairs.
    :param table_only: tabulate the finished runs, train nothing.
    :param online: complete an earlier version's records on their training episodes too (see
        :func:`backfill_throughputs`).
    """
    runs_dir = out_dir / "records"
    runs_dir.mkdir(parents=True, exist_ok=True)
    records = []
    cache: dict[Any, Any] = {}
    for height, q in cases:
        for seed in train_seeds:
            path = runs_dir / f"{case_name(height, q)}_seed{seed}.json"
            if path.exists():
                record = read_record(path)
                done = "held_out_optimum_throughput" in record and ("online_throughput" in record or not online)
                if not done:  # an earlier version's record: complete it, once
                    record = backfill_throughputs(record, cache, online)
                    write_text_atomic(path, json.dumps(record, indent=1) + "\n")
            elif table_only:
                continue
            else:
                record = run_case(height, q, seed, settings, scenario, hyperparams)
                write_text_atomic(path, json.dumps(record, indent=1) + "\n")
            records.append(record)
            print(
                f"{record['case']} seed {seed}: agent {100 * np.mean(record['held_out'][AGENT]['fraction']):.2f}% "
                f"ipnn_sinr {100 * np.mean(record['held_out']['ipnn_sinr']['fraction']):.2f}% planner "
                f"{100 * np.mean(record['held_out']['lookahead_planner']['fraction']):.2f}% "
                f"({record['train_seconds']:.0f} s)",
                flush=True,
            )
            write_table(out_dir, records, settings)
    return records
