"""``reqiba sweep``: the paper's parameter sweeps (Figs. 3-15), resumable, on a process pool or Ray.

::

    reqiba sweep height --preset fast --episodes 300 --last-k 200 --eval-episodes 50
    reqiba sweep height --values 20 100 200 --seeds 0 1 --backend ray --address auto
    reqiba sweep height --seeds 0 1 2 3 4 --variant-seeds none=0,1,2 raw=0,1,2   # fewer for the ablations
    reqiba sweep all --preset paper                   # every sweep at the paper's protocol
    reqiba sweep --list                               # the sweeps and their default values

Writes into ``--out-dir`` (default ``results/sweeps``): ``<sweep>.csv`` (one row per value x scheme x
protocol), ``<sweep>.md``, ``<sweep>_throughput.png``, ``<sweep>_handovers.png``, and
``points/`` (one file per finished point: rerunning skips them), ``models/``, ``tensorboard/``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from reqiba_sb3.cli.args import add_config_arguments, config_from_args, parse_assignments
from reqiba_sb3.cli.fleet import run_sweep as run_fleet_sweep
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import CANDIDATE_RULES, CandidateRule
from reqiba_sb3.config.variants import INTERFERENCE_MODES
from reqiba_sb3.evaluation.runner import DEFAULT_SEED
from reqiba_sb3.evaluation.schemes import scheme_ids
from reqiba_sb3.experiments.sweep.backends import BACKENDS
from reqiba_sb3.experiments.sweep.definitions import NORMALISED_METRICS, PROTOCOLS, SWEEPS, sweep_values
from reqiba_sb3.experiments.sweep.points import plan_points
from reqiba_sb3.experiments.sweep.runner import run_sweeps
from reqiba_sb3.experiments.sweep.settings import SweepSettings, default_learned
from reqiba_sb3.experiments.sweep.store import PointStore
from reqiba_sb3.training.presets import PRESETS

#: The preset of ``reqiba sweep`` without ``--preset``: the same as ``reqiba train``'s (ours); ``--preset paper``
#: runs the paper's protocol (2000 training episodes, the mean of the last 1500).
DEFAULT_PRESET = "fast"

#: ``--interference`` values: a mode (trained under the scenario's candidate rule) or ``MODE:RULE``.
INTERFERENCE_CHOICES: tuple[str, ...] = (
    *INTERFERENCE_MODES,
    *(f"{mode}:{rule}" for rule in CANDIDATE_RULES for mode in INTERFERENCE_MODES),
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "sweeps",
        nargs="*",
        metavar="SWEEP",
        help=f"sweep(s) to run: {', '.join(SWEEPS)}, or 'all'; or fleet_size alone (a fleet of UAVs, no training)",
    )
    parser.add_argument("--list", action="store_true", help="list the sweeps and their default values, then exit")
    parser.add_argument("--values", type=float, nargs="+", default=None, help="values of the swept field (one sweep)")
    budget = parser.add_argument_group("budget")
    budget.add_argument(
        "--preset",
        choices=list(PRESETS),
        default=DEFAULT_PRESET,
        help=f"training preset (default {DEFAULT_PRESET}, as reqiba train; paper: the paper's protocol, 2000 episodes)",
    )
    budget.add_argument("--episodes", type=int, default=None, help="training episodes per point (default: preset's)")
    budget.add_argument(
        "--last-k", type=int, default=None, help="online protocol: mean over the last K training episodes (default 3/4)"
    )
    budget.add_argument("--eval-episodes", type=int, default=100, help="held-out episodes per value (0: none)")
    budget.add_argument("--eval-seed", type=int, default=DEFAULT_SEED, help=f"first held-out seed ({DEFAULT_SEED})")
    budget.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds (default 0)")
    budget.add_argument(
        "--variant-seeds",
        nargs="+",
        default=None,
        metavar="MODE[:RULE]=S,S,...",
        help="training seeds of some learned variants instead of --seeds, e.g. none=0,1,2 raw=0",
    )
    default = " ".join(mode if rule is CandidateRule.PAPER else f"{mode}:{rule}" for mode, rule in default_learned())
    budget.add_argument(
        "--interference",
        nargs="*",
        choices=INTERFERENCE_CHOICES,
        default=None,
        metavar="MODE[:RULE]",
        help=f"learned variants: an interference mode ({', '.join(INTERFERENCE_MODES)}) trained under the scenario's "
        f"candidate_rule, or MODE:RULE to train under another rule ({', '.join(CANDIDATE_RULES)}) (default: {default}, "
        "the scenario's rule for the bare modes; none given: baselines only)",
    )
    budget.add_argument(
        "--schemes", nargs="*", default=None, metavar="NAME", help="baselines (default: every available one)"
    )
    budget.add_argument("--hyperparams", nargs="*", metavar="NAME=VALUE", help="DoubleDQN overrides of the preset")
    budget.add_argument("--prior-weights", type=Path, default=None, help="weights file of prior_supervised")
    budget.add_argument("--random-seed", type=int, default=0, help="seed of the random baseline (default 0)")
    run = parser.add_argument_group("execution")
    run.add_argument("--backend", choices=BACKENDS, default="local", help="local process pool (default) or ray")
    run.add_argument("--workers", type=int, default=None, help="processes / Ray CPUs (default: all cores; 1: serial)")
    run.add_argument("--address", default=None, help="Ray cluster address (e.g. auto, ray://host:10001)")
    run.add_argument("--out-dir", type=Path, default=Path("results/sweeps"), help="output directory")
    parser.add_argument(
        "--formation-spread-m", type=float, default=None, help="fleet_size only: one spread (default 50 200 1000 m)"
    )
    run.add_argument("--plan", action="store_true", help="list the points and which are finished, then exit")
    run.add_argument("--no-models", action="store_true", help="do not keep the trained models")
    run.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard logs")
    out = parser.add_argument_group("tables and plots")
    out.add_argument("--reference", default="closest", help="scheme throughput is normalised by (default closest)")
    out.add_argument(
        "--plot-metric",
        choices=list(NORMALISED_METRICS),
        default="ratio_of_means",
        help="normalised-throughput statistic of the plots and tables (default ratio_of_means)",
    )
    out.add_argument("--plot-protocol", choices=PROTOCOLS, default="online", help="protocol plotted (default online)")
    out.add_argument(
        "--plot-schemes",
        nargs="+",
        default=None,
        choices=scheme_ids(),
        metavar="NAME",
        help=f"schemes drawn in the plots, of {', '.join(scheme_ids())} (default: the paper's schemes, REQIBA over "
        "predicted-SINR candidates, ipnn_sinr, genie_greedy and optimum)",
    )
    out.add_argument("--no-plots", action="store_true", help="no PNG plots")
    add_config_arguments(parser)


def run(args: argparse.Namespace) -> int:

    if args.list:
        for d in SWEEPS.values():
            shown = ", ".join(f"{v:g}" for v in d.values)
            print(f"{d.name:17s} {d.field:25s} values {shown:28s} ({d.figures})")
        return 0
    names = list(SWEEPS) if args.sweeps == ["all"] else list(args.sweeps)
    if "fleet_size" in names:  # the fleet sweep (reqiba_sb3.cli.fleet): its own protocol, no training
        if names != ["fleet_size"]:
            raise ReqibaValueError(f"fleet_size runs alone, not with {[n for n in names if n != 'fleet_size']}")
        return run_fleet_sweep(args, config_from_args(args))
    if not names:
        raise ReqibaValueError(f"no sweep given: allowed {', '.join(SWEEPS)} or 'all' (see --list)")
    unknown = [n for n in names if n not in SWEEPS]
    if unknown:
        raise ReqibaValueError(f"sweep(s) {unknown} unknown: allowed {list(SWEEPS)} or 'all'")
    if args.values is not None and len(names) != 1:
        raise ReqibaValueError(f"--values applies to one sweep, {len(names)} given: {names}")
    settings = SweepSettings(
        base=config_from_args(args),
        preset=args.preset,
        episodes=args.episodes,
        last_k=args.last_k,
        eval_episodes=args.eval_episodes,
        eval_seed=args.eval_seed,
        seeds=tuple(args.seeds),
        interference=None if args.interference is None else tuple(_learned(v) for v in args.interference),
        variant_seeds=_variant_seeds(args.variant_seeds),
        schemes=None if args.schemes is None else tuple(args.schemes),
        overrides=parse_assignments(args.hyperparams, "--hyperparams"),
        prior_weights=None if args.prior_weights is None else str(args.prior_weights),
        random_seed=args.random_seed,
        save_models=not args.no_models,
        tensorboard=not args.no_tensorboard,
    )
    values = {names[0]: args.values} if args.values is not None else None
    if args.plan:
        store = PointStore(args.out_dir)
        seen = set()
        for name in names:
            d = SWEEPS[name]
            for v in sweep_values(d, (values or {}).get(name), settings.base):
                for spec in plan_points(settings.base.replace(**{d.field: v}), settings):
                    if spec.name not in seen:
                        seen.add(spec.name)
                        state, damage = store.state(spec)
                        print(f"{state:9s} {spec.name}" + (f"  ({damage})" if damage else ""))
        return 0
    print(f"Sweeping {', '.join(names)}: {settings.budget_text()}", flush=True)
    start = time.perf_counter()
    report = run_sweeps(
        names,
        values=values,
        settings=settings,
        out_dir=args.out_dir,
        backend=args.backend,
        workers=args.workers,
        address=args.address,
        reference=args.reference,
        plot_metric=args.plot_metric,
        plot_protocol=args.plot_protocol,
        plot_schemes=args.plot_schemes,
        plot=not args.no_plots,
        progress=True,
    )
    for result in report.results:
        print()
        print(result.table(args.plot_protocol, args.plot_metric), end="")
        for kind, path in result.paths.items():
            print(f"{kind}: {path}")
    print(
        f"\n{len(report.ran)} point(s) computed, {len(report.skipped)} reused, in {time.perf_counter() - start:.1f} s"
    )
    return 0


def _variant_seeds(items: list[str] | None) -> dict[str | tuple[str, str], tuple[int, ...]]:
    """``["none=0,1,2", "ipnn:predicted_sinr=0"]`` -> ``{"none": (0, 1, 2), ("ipnn", "predicted_sinr"): (0,)}``."""
    out: dict[str | tuple[str, str], tuple[int, ...]] = {}
    for item in items or ():
        variant, sep, seeds = item.partition("=")
        try:
            parsed = tuple(int(s) for s in seeds.split(","))
        except ValueError:
            parsed = ()
        if not sep or not variant or not parsed:
            raise ReqibaValueError(
                f"--variant-seeds {item!r} is invalid: expected MODE[:RULE]=SEED,SEED,... (e.g. none=0,1,2)"
            )
        out[_learned(variant)] = parsed
    return out


def _learned(value: str) -> str | tuple[str, str]:
    """``MODE`` -> ``MODE`` (the scenario's rule); ``MODE:RULE`` -> ``(MODE, RULE)``."""
    mode, sep, rule = value.partition(":")
    return (mode, rule) if sep else mode
