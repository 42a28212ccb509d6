"""The paper's parameter sweeps (Figs. 3-15): train REQIBA and its ablations at every value, score
every baseline on the same episodes, write CSV, Markdown and PNG plots; resumable point by point.

:func:`run_sweeps` plans the points of every value, loads the finished ones, runs the rest on a
:mod:`~reqiba_sb3.experiments.sweep.backends` backend, saves each as soon as it finishes (an interrupted
run resumes where it stopped) and writes each sweep's outputs (:func:`write_sweep_outputs`). The
pieces, one module each:

- :mod:`~reqiba_sb3.experiments.sweep.definitions`: the sweeps (:data:`SWEEPS`), protocols;
- :mod:`~reqiba_sb3.experiments.sweep.settings`: :class:`SweepSettings` (budgets, learned variants, schemes);
- :mod:`~reqiba_sb3.experiments.sweep.points`: the points (kinds ``train``, ``baselines_online``,
  ``baselines_heldout``), their planning and computation;
- :mod:`~reqiba_sb3.experiments.sweep.store`: :class:`PointStore`, the point files;
- :mod:`~reqiba_sb3.experiments.sweep.aggregation`: the per-value rows, :data:`SWEEP_COLUMNS` (every training
  seed pooled, bootstrap CIs over seeds and episodes) and :data:`PER_SEED_COLUMNS` (one row per seed);
- :mod:`~reqiba_sb3.experiments.sweep.plots`: the PNG plots.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.common.files import remove_stale_temporaries, write_text_atomic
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
from reqiba_sb3.envs.limits import check_channel_limits
from reqiba_sb3.evaluation.schemes import scheme_label
from reqiba_sb3.evaluation.statistics import CI_NOTE, SUMMARY_RULE, column_title
from reqiba_sb3.evaluation.tables import fmt, fmt_interval, markdown_table, write_csv_atomic
from reqiba_sb3.experiments.sweep.aggregation import (
    PER_SEED_COLUMNS,
    SWEEP_COLUMNS,
    aggregate_value,
    aggregate_value_per_seed,
)
from reqiba_sb3.experiments.sweep.backends import Backend, make_backend
from reqiba_sb3.experiments.sweep.definitions import (
    NORMALISED_METRICS,
    PROTOCOLS,
    SWEEPS,
    SweepDefinition,
    format_value,
    get_sweep,
    sweep_values,
)
from reqiba_sb3.experiments.sweep.plots import plot_sweep
from reqiba_sb3.experiments.sweep.points import PointOptions, PointOutput, PointSpec, plan_points, run_point_task
from reqiba_sb3.experiments.sweep.settings import SweepSettings
from reqiba_sb3.experiments.sweep.store import DamagedPointError, PointStore
from reqiba_sb3.ipnn.inference import check_scenario_weights


@dataclass
class SweepResult:
    """Outputs of one sweep.

    :param definition: the sweep.
    :param values: the values run.
    :param rows: :data:`SWEEP_COLUMNS` dicts (value x protocol x scheme, training seeds pooled).
    :param paths: kind ("csv", "per_seed_csv", "markdown", "throughput_png", "handovers_png") -> written file.
    :param per_seed_rows: :data:`PER_SEED_COLUMNS` dicts (value x protocol x scheme x training seed).
    """

    definition: SweepDefinition
    values: list[float]
    rows: list[dict[str, Any]]
    paths: dict[str, Path]
    per_seed_rows: list[dict[str, Any]] = field(default_factory=list)

    def table(self, protocol: str = "online", metric: str = "ratio_of_means") -> str:
        """Markdown: schemes x values of the normalised throughput and the handover rate."""
        return sweep_markdown(self.definition, self.values, self.rows, protocol, metric)


@dataclass
class RunReport:
    """What :func:`run_sweeps` did.

    :param results: one :class:`SweepResult` per sweep.
    :param ran: names of the points computed by this call, with their run times (s).
    :param skipped: names of the points found finished.
    """

    results: list[SweepResult]
    ran: dict[str, float]
    skipped: list[str]


def run_sweeps(
    names: Sequence[str],
    *,
    values: Mapping[str, Sequence[float]] | None = None,
    settings: SweepSettings | None = None,
    out_dir: str | os.PathLike[str] = "results/sweeps",
    backend: str | Backend = "local",
    workers: int | None = None,
    address: str | None = None,
    reference: str = "closest",
    plot_metric: str = "ratio_of_means",
    plot_protocol: str = "online",
    plot_schemes: Sequence[str] | None = None,
    plot: bool = True,
    log: Callable[[str], None] = print,
    progress: bool = False,
) -> RunReport:
    """Run sweeps (their points deduplicated and run together), then write their tables and plots.

    Finished points (``<out_dir>/points/...``) are loaded, not recomputed; each new point is saved
    as soon as it finishes, so an interrupted run resumes where it stopped. A damaged point file
    (:class:`~reqiba_sb3.experiments.sweep.store.DamagedPointError`) is logged in one line and recomputed;
    temporary files that killed runs left in ``out_dir`` are removed first.

    :param names: sweep names (keys of :data:`SWEEPS`).
    :param values: sweep name -> values (default: each definition's).
    :param settings: budgets and scheme choices (default :class:`SweepSettings`: the paper's protocol).
    :param out_dir: output directory.
    :param backend: "local", "ray", or a :class:`~reqiba_sb3.experiments.sweep.backends.Backend`.
    :param workers: local processes or Ray CPUs (default: all cores); 1 runs in this process.
    :param address: Ray cluster address.
    :param reference: scheme the normalised throughput divides by ("closest" or a scored baseline).
    :param plot_metric: key of :data:`NORMALISED_METRICS` shown in plots and printed tables.
    :param plot_protocol: protocol the plots show ("online" or "heldout").
    :param plot_schemes: schemes drawn (default: :data:`reqiba_sb3.experiments.sweep.plots.DEFAULT_PLOT_SCHEMES`).
    :param plot: write the PNG plots.
    :param log: progress messages.
    :param progress: a progress bar over the points to compute, with the time left, on standard error
        (:func:`reqiba_sb3.common.progress.progress_bar`).
    :raises RuntimeError: if some point failed (the others are saved; a rerun retries the failed ones).
    """
    settings = settings or SweepSettings()
    defs = validate_sweeps(names, values, settings, reference, plot_metric, plot_protocol)
    plan = plan_sweeps(defs, values, settings)
    unique = {s.name: s for per in plan.values() for _, specs in per for s in specs}
    for path in remove_stale_temporaries(out_dir):
        log(f"removed {path}, left by an interrupted run")
    store = PointStore(out_dir)
    finished = load_finished(store, unique.values(), log)
    pending = [s for n, s in unique.items() if n not in finished]
    ran = run_points(pending, store, finished, settings, backend, workers, address, log, progress=progress)
    results = []
    for d in defs:
        rows, per_seed = sweep_rows(d, plan[d.name], finished, settings, reference)
        results.append(
            write_sweep_outputs(
                d,
                [v for v, _ in plan[d.name]],
                rows,
                out_dir,
                plot_metric,
                plot_protocol,
                plot_schemes,
                plot,
                reference=reference,
                budget=settings.budget_text(),
                per_seed_rows=per_seed,
                settings={"points": sorted(s.name for _, specs in plan[d.name] for s in specs)},
            )
        )
    return RunReport(results, ran, sorted(n for n in finished if n not in ran))


#: The points of each value of a sweep: sweep name -> [(value, its points)].
SweepPlan = dict[str, list[tuple[float, list[PointSpec]]]]


def validate_sweeps(
    names: Sequence[str],
    values: Mapping[str, Sequence[float]] | None,
    settings: SweepSettings,
    reference: str,
    plot_metric: str,
    plot_protocol: str,
) -> list[SweepDefinition]:
    """The definitions of the sweeps ``names`` (in order, without repeats), once the arguments of
    :func:`run_sweeps` are checked (``ReqibaValueError`` naming the argument otherwise)."""
    if not names:
        raise ReqibaValueError(f"no sweep given: allowed {sorted(SWEEPS)}")
    if plot_metric not in NORMALISED_METRICS:
        raise ReqibaValueError(f"plot_metric={plot_metric!r} is unknown: allowed {list(NORMALISED_METRICS)}")
    if plot_protocol not in PROTOCOLS:
        raise ReqibaValueError(f"plot_protocol={plot_protocol!r} is unknown: allowed {list(PROTOCOLS)}")
    if reference != "closest" and reference not in (settings.schemes or ()):
        raise ReqibaValueError(
            f"reference={reference!r} is invalid: allowed 'closest' or a scheme of {list(settings.schemes or ())}"
        )
    if not settings.learned and not settings.schemes:
        raise ReqibaValueError("nothing to run: interference and schemes are both empty (give at least one of them)")
    if plot_protocol == "heldout" and settings.eval_episodes == 0:
        raise ReqibaValueError("plot_protocol='heldout' needs eval_episodes >= 1")
    unknown = sorted(set(values or {}) - set(names))
    if unknown:
        raise ReqibaValueError(f"values given for sweep(s) {unknown} that are not run: {list(names)}")
    defs = [get_sweep(n) for n in dict.fromkeys(names)]
    for d in defs:
        if getattr(settings.base, d.field) != getattr(ReqibaConfig(), d.field):
            raise ReqibaValueError(
                f"sweep {d.name!r} varies {d.field}, which the base config also sets "
                f"({d.field}={getattr(settings.base, d.field)!r}): drop it from the base config"
            )
    return defs


def plan_sweeps(
    defs: Sequence[SweepDefinition], values: Mapping[str, Sequence[float]] | None, settings: SweepSettings
) -> SweepPlan:
    """The points of every value of every sweep, each point's scenario checked as the env will check it
    (channel limits, IPNN weights) before any point runs.

    :param defs: the sweeps.
    :param values: sweep name -> values (default: each definition's).
    :param settings: budgets and scheme choices.
    """
    plan: SweepPlan = {}
    for d in defs:
        vals = sweep_values(d, (values or {}).get(d.name), settings.base)
        plan[d.name] = [(v, plan_points(settings.base.replace(**{d.field: v}), settings)) for v in vals]
    scenarios = {json.dumps(s.config, sort_keys=True) for per in plan.values() for _, specs in per for s in specs}
    for text in sorted(scenarios):
        config = ReqibaConfig.from_dict(json.loads(text))
        check_channel_limits(config)
        check_scenario_weights(config)
    return plan


def load_finished(store: PointStore, specs: Iterable[PointSpec], log: Callable[[str], None]) -> dict[str, PointOutput]:
    """The points of ``specs`` already saved in ``store``, by name; a damaged point file is logged in
    one line and left to be recomputed."""
    finished: dict[str, PointOutput] = {}
    for spec in specs:
        try:
            out = store.load(spec)
        except DamagedPointError as err:
            log(f"warning: {err}: recomputing it")
            continue
        if out is not None:
            finished[spec.name] = out
    if finished:
        log(f"skipping {len(finished)} finished point(s):\n" + "\n".join(f"  {n}" for n in sorted(finished)))
    return finished


def run_points(
    pending: Sequence[PointSpec],
    store: PointStore,
    finished: dict[str, PointOutput],
    settings: SweepSettings,
    backend: str | Backend,
    workers: int | None,
    address: str | None,
    log: Callable[[str], None],
    *,
    progress: bool = False,
) -> dict[str, float]:
    """Compute the ``pending`` points on the backend, saving each (and adding it to ``finished``) as
    soon as it finishes; with ``progress``, a bar over the points on standard error.

    :return: name -> run time (s) of the points computed.
    :raises RuntimeError: if some point failed (the others are saved; a rerun retries the failed ones).
    """
    ran: dict[str, float] = {}
    if not pending:
        return ran
    failures: dict[str, BaseException] = {}
    owned = isinstance(backend, str)
    runner = make_backend(backend, workers, address) if isinstance(backend, str) else backend
    bar = progress_bar(total=len(pending), desc="sweep", unit="point", disable=not progress)
    try:
        log(f"running {len(pending)} point(s) on {runner.describe()}")
        options = PointOptions(settings.tensorboard, settings.save_models, int(settings.last_k or 1))
        start = time.perf_counter()
        for count, (i, out) in enumerate(runner.run(run_point_task, [(s, options) for s in pending]), start=1):
            name = pending[i].name
            bar.update(1)
            if isinstance(out, BaseException):
                failures[name] = out
                log(f"[{count}/{len(pending)}] FAILED {name}: {type(out).__name__}: {out}")
                continue
            store.save(out)
            finished[name] = out
            ran[name] = out.seconds
            log(
                f"[{count}/{len(pending)}] finished {name} in {out.seconds:.1f} s "
                f"({time.perf_counter() - start:.0f} s elapsed)"
            )
    finally:
        bar.close()
        if owned:
            runner.close()
    if failures:
        hint = ""
        if any(type(e).__name__ == "BrokenProcessPool" for e in failures.values()):
            hint = (
                " (a local worker process died: out of memory, killed, or, when run_sweeps is called from a "
                "script, a missing `if __name__ == '__main__':` guard, which spawned workers need)"
            )
        raise RuntimeError(
            f"{len(failures)} point(s) failed{hint} (the {len(ran)} others are saved; rerun to retry): "
            + "; ".join(f"{n}: {type(e).__name__}: {e}" for n, e in failures.items())
        )
    return ran


def sweep_rows(
    definition: SweepDefinition,
    plan: Sequence[tuple[float, Sequence[PointSpec]]],
    finished: Mapping[str, PointOutput],
    settings: SweepSettings,
    reference: str,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The :data:`SWEEP_COLUMNS` rows of one sweep (value x protocol x scheme, training seeds pooled) and
    its :data:`PER_SEED_COLUMNS` rows (value x protocol x scheme x training seed), from its finished points."""
    rows: list[dict[str, Any]] = []
    per_seed: list[dict[str, Any]] = []
    for v, specs in plan:
        recs = [r for s in specs for r in finished[s.name].records]
        where = {"sweep": definition.name, "parameter": definition.field, "value": v}
        args = (recs, reference, settings.online_episodes, settings.base.candidate_rule)
        rows += [{**where, **row} for row in aggregate_value(*args)]
        per_seed += [{**where, **row} for row in aggregate_value_per_seed(*args)]
    return rows, per_seed


def write_sweep_outputs(
    definition: SweepDefinition,
    values: Sequence[float],
    rows: Sequence[Mapping[str, Any]],
    out_dir: str | os.PathLike[str],
    metric: str = "ratio_of_means",
    protocol: str = "online",
    schemes: Sequence[str] | None = None,
    plot: bool = True,
    *,
    reference: str = "closest",
    budget: str | None = None,
    per_seed_rows: Sequence[Mapping[str, Any]] | None = None,
    settings: Mapping[str, Any] | None = None,
) -> SweepResult:
    """Write ``<stem>.csv``, ``<stem>_per_seed.csv`` (if ``per_seed_rows`` is given), ``<stem>.md`` and (if
    ``plot``) ``<stem>[_heldout]_throughput.png`` and ``<stem>[_heldout]_handovers.png`` into ``out_dir``;
    the stem is the sweep's name, or ``<sweep>_vs_<reference>`` for another reference than closest BS
    (e.g. the prior solution of Figs. 3-4), so that both live side by side.

    :param budget: the training/evaluation budget, printed in the Markdown header and the plot titles.
    :param per_seed_rows: the :data:`PER_SEED_COLUMNS` rows.
    :param settings: what else the rows depend on, for the provenance's settings hash (``run_sweeps``: the
        names of the points, which carry the digest of their scenario, seeds and budgets).
    """
    out = Path(out_dir)
    stem = output_stem(definition.name, reference)
    hashed = {"sweep": definition.name, "values": [float(v) for v in values], "reference": reference}
    hashed.update(settings or {})
    fields = provenance_fields(hashed, SWEEP_BEHAVIOUR)
    files: dict[str, Sequence[str]] = {f"{stem}.csv": SWEEP_FILE_COLUMNS, f"{stem}.md": []}
    paths = {"csv": write_csv_atomic(out / f"{stem}.csv", with_provenance(rows, fields), SWEEP_FILE_COLUMNS)}
    if per_seed_rows is not None:
        files[f"{stem}_per_seed.csv"] = PER_SEED_FILE_COLUMNS
        paths["per_seed_csv"] = write_csv_atomic(
            out / f"{stem}_per_seed.csv", with_provenance(per_seed_rows, fields), PER_SEED_FILE_COLUMNS
        )
    text = [f"# Sweep {definition.name}: {definition.label} ({definition.figures})\n"]
    if budget:
        text.append(f"Budget: {budget}.\n")
    for prot in PROTOCOLS:
        if any(r["protocol"] == prot for r in rows):
            text.append(sweep_markdown(definition, values, rows, prot, metric))
    text.append(provenance_line(fields) + "\n")
    paths["markdown"] = write_text_atomic(out / f"{stem}.md", "\n".join(text))
    record = provenance_record("sweep", hashed, SWEEP_BEHAVIOUR, files)
    paths["provenance"] = write_provenance_record(out, record, stem)
    if plot:
        paths.update(
            plot_sweep(
                definition, rows, out, metric=metric, protocol=protocol, schemes=schemes, stem=stem, budget=budget
            )
        )
    return SweepResult(definition, list(values), [dict(r) for r in rows], paths, [dict(r) for r in per_seed_rows or ()])


#: Behaviour of the sweep tables as the settings hash sees it.
SWEEP_BEHAVIOUR: dict[str, Any] = {
    "table": {"format": 1, "columns": list(SWEEP_COLUMNS), "per_seed_columns": list(PER_SEED_COLUMNS)},
    "summary": SUMMARY_RULE,
}
#: Columns of the written ``<stem>.csv`` and ``<stem>_per_seed.csv``.
SWEEP_FILE_COLUMNS: tuple[str, ...] = (*SWEEP_COLUMNS, *PROVENANCE_COLUMNS)
PER_SEED_FILE_COLUMNS: tuple[str, ...] = (*PER_SEED_COLUMNS, *PROVENANCE_COLUMNS)


def output_stem(sweep: str, reference: str = "closest") -> str:
    """File stem of a sweep's tables and plots: ``height``, or ``height_vs_prior_supervised``."""
    return sweep if reference == "closest" else f"{sweep}_vs_{reference}"


def sweep_markdown(
    definition: SweepDefinition,
    values: Sequence[float],
    rows: Sequence[Mapping[str, Any]],
    protocol: str = "online",
    metric: str = "ratio_of_means",
) -> str:
    """Four Markdown tables (schemes x values), robust statistics first: throughput, throughput / optimum
    (ratio of means), handovers per minute, then the throughput over the reference (``metric``); each cell
    the statistic and its 95% bootstrap interval (:data:`~reqiba_sb3.evaluation.statistics.CI_NOTE`)."""
    mine = [r for r in rows if r["protocol"] == protocol]
    if not mine:
        return ""
    schemes = list(dict.fromkeys(r["scheme"] for r in mine))
    cell = {(r["scheme"], r["value"]): r for r in mine}
    header = ["scheme", *(format_value(float(v)) for v in values)]
    what = {"online": "online (training episodes, last K)", "heldout": "held-out (greedy, held-out seeds)"}[protocol]
    ref = scheme_label(str(mine[0]["reference"]))
    episodes = sorted({int(r["episodes"]) for r in mine})
    seeds = sorted({int(r["training_seeds"]) for r in mine if r.get("training_seeds") not in (None, "")})
    where = f"episodes per seed {episodes}" + (f", training seeds of the learned rows {seeds}" if seeds else "")
    normalised = NORMALISED_METRICS[metric]
    out = []
    for column, digits in (
        ("throughput_mean", 1),
        ("fraction_of_optimum_ratio_of_means", 3),
        ("handover_rate_per_min_mean", 2),
        (normalised, 3),
    ):
        body = [[scheme_label(s), *(_cell(cell.get((s, v)), column, digits) for v in values)] for s in schemes]
        title = column_title(column, ref)
        out.append(f"**{definition.field}: {title}, {what}; {where}**\n\n" + markdown_table(header, body))
    return f"{CI_NOTE}.\n\n" + "\n".join(out)


def _cell(row: Mapping[str, Any] | None, column: str, digits: int) -> str:
    if row is None:
        return "-"
    if f"{column}_ci95_low" in row:
        return fmt_interval(row, column, digits)
    return fmt(row[column], digits)
