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

Per case, the table gives the mean over the training seeds of each scheme's mean fraction of the
optimum, the across-seed 95% CI (Student t over the seeds) of the paired difference agent - ipnn_sinr
(in points of the optimum, same episodes), and handovers per minute. Every training run and its scores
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
from scipy import stats

from reqiba_sb3.baselines import make_env, optimal_association, sequence_value
from reqiba_sb3.common.errors import ReqibaFileError, shorten
from reqiba_sb3.common.file_reading import MAX_JSON_BYTES, json_object, read_bytes
from reqiba_sb3.common.files import write_text_atomic
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import channel
from reqiba_sb3.evaluation import episode_metrics, evaluate_schemes
from reqiba_sb3.evaluation.models import ModelScheme
from reqiba_sb3.evaluation.runner import SchemeSpec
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


def held_out_scores(model: Any, config: ReqibaConfig, seeds: Sequence[int]) -> dict[str, dict[str, list[float]]]:
    """Per scheme (the agent, :data:`BASELINE_SCHEMES`): fraction of the optimum and handovers/min per episode."""

    schemes: list[SchemeSpec] = [*BASELINE_SCHEMES, ModelScheme(model, AGENT, config=config)]
    result = evaluate_schemes(config, schemes, seeds, optimum=True, progress=False)
    out: dict[str, dict[str, list[float]]] = {}
    for r in result.records:
        s = out.setdefault(r["scheme"], {"fraction": [], "handovers_per_min": []})
        s["fraction"].append(float(r["fraction_of_optimum"]))
        s["handovers_per_min"].append(float(r["handover_rate_per_min"]))
    return out


def online_fractions(config: ReqibaConfig, seed: int, summaries: Sequence[Mapping[str, float]]) -> list[float]:
    """Fraction of the exact optimum of each training episode (one env seeded ``seed``), replayed in order.

    :raises RuntimeError: a replayed episode's closest-BS throughput differs from the training summary's
        (the replay would not be the training's episodes).
    """

    env = make_env(config)
    tau = config.handover_penalty
    out = []
    for i, summary in enumerate(summaries):
        env.reset(seed=seed if i == 0 else None)
        sc, initial = env.scenario, env.initial_bs
        assert sc is not None  # reset() built it
        closest = episode_metrics(sc, sc.closest_ids, initial, tau).throughput
        if not math.isclose(closest, summary["closest_throughput"], rel_tol=1e-9, abs_tol=1e-9):
            raise RuntimeError(f"training episode {i} of seed {seed} could not be replayed (closest throughput)")
        rates = channel.rate(sc.directional_sinr())
        best = sequence_value(rates, optimal_association(rates, tau, initial), tau, initial)
        out.append(summary["throughput"] / best)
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
    held_out = held_out_scores(result.model, config, seeds)
    online = online_fractions(config, seed, result.episodes)
    skip = int(len(online) * ONLINE_SKIP)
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
        "online_fraction": online[skip:],
        "online_handovers_per_min": [s["handover_rate_per_min"] for s in result.episodes[skip:]],
    }


def _t_ci(values: Sequence[float]) -> float:
    """Half-width of the 95% Student-t CI of the mean of ``values`` (NaN for fewer than 2)."""
    x = np.asarray(values, dtype=np.float64)
    if x.size < 2:
        return math.nan
    return float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))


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
    """One row per case: means over the training seeds (fractions of the optimum in %)."""
    rows = []
    for case in dict.fromkeys(r["case"] for r in records):
        runs = [r for r in records if r["case"] == case]

        def per_seed(scheme: str, key: str, runs: list = runs) -> np.ndarray:
            return np.array([np.mean(r["held_out"][scheme][key]) for r in runs])

        agent, greedy, planner = (per_seed(s, "fraction") for s in (AGENT, *BASELINE_SCHEMES))
        diff = 100.0 * (agent - greedy)
        rows.append(
            {
                "case": case,
                "uav_height_m": runs[0]["uav_height_m"],
                "turn_probability": runs[0]["turn_probability"],
                "train_seeds": " ".join(str(r["train_seed"]) for r in runs),
                "agent_pct": round(100.0 * agent.mean(), 2),
                "agent_min_seed_pct": round(100.0 * agent.min(), 2),
                "ipnn_sinr_pct": round(100.0 * greedy.mean(), 2),
                "planner_pct": round(100.0 * planner.mean(), 2),
                "agent_minus_ipnn_sinr_pts": round(diff.mean(), 2),
                "ci95_pts": round(_t_ci(diff), 2),
                "agent_over_ipnn_sinr_pct": round(100.0 * float(np.mean(agent / greedy - 1.0)), 2),
                "agent_ho_per_min": round(per_seed(AGENT, "handovers_per_min").mean(), 2),
                "ipnn_sinr_ho_per_min": round(per_seed("ipnn_sinr", "handovers_per_min").mean(), 2),
                "planner_ho_per_min": round(per_seed("lookahead_planner", "handovers_per_min").mean(), 2),
                "agent_online_pct": round(100.0 * np.mean([np.mean(r["online_fraction"]) for r in runs]), 2),
                "agent_online_ho_per_min": round(np.mean([np.mean(r["online_handovers_per_min"]) for r in runs]), 2),
            }
        )
    return rows


def write_table(out_dir: Path, records: Sequence[Mapping[str, Any]], settings: ReportSettings) -> None:
    rows = table_rows(records)
    if not rows:
        return
    write_csv_atomic(out_dir / "table.csv", rows, list(rows[0]))
    first = records[0]
    head = (
        f"# Look-ahead: agent vs planner vs ipnn_sinr (% of the exact optimum)\n\n"
        f"Preset `{settings.preset}` (episodes {first['episodes']}, hyperparameter overrides {first['hyperparams']}); "
        f"training seeds per case in the table; held-out = reset seeds {first['eval_seeds'][0]}.."
        f"{first['eval_seeds'][1]} "
        f"({settings.eval_episodes} episodes, the same for every scheme); online = the agent's last "
        f"{100 * (1 - ONLINE_SKIP):g}% training episodes. Means over the training seeds; ci95 = 95% Student-t "
        "half-width over the seeds of the paired difference agent - ipnn_sinr (points of the optimum); "
        "agent_over_ipnn_sinr_pct = mean over the seeds of agent / ipnn_sinr - 1 (fractions of the optimum).\n"
        "Reproduce: `" + settings.command + "`\n\n"
    )
    columns = list(rows[0])
    body = [[str(r[c]) for c in columns] for r in rows]
    write_text_atomic(out_dir / "table.md", head + markdown_table(columns, body, align_right_from=1))


def run_report(
    out_dir: Path,
    cases: Sequence[tuple[float, float]],
    train_seeds: Sequence[int],
    settings: ReportSettings,
    scenario: Mapping[str, Any],
    hyperparams: Mapping[str, Any],
    *,
    table_only: bool = False,
) -> list[dict[str, Any]]:
    """Train and score every (case, training seed) not yet in ``<out_dir>/records`` (each record written as
    it finishes), then write the table; the records of the table.

    :param cases: (UAV height in m, turn probability) pairs.
    :param table_only: tabulate the finished runs, train nothing.
    """
    runs_dir = out_dir / "records"
    runs_dir.mkdir(parents=True, exist_ok=True)
    records = []
    for height, q in cases:
        for seed in train_seeds:
            path = runs_dir / f"{case_name(height, q)}_seed{seed}.json"
            if path.exists():
                record = read_record(path)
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
