"""``reqiba evaluate``: schemes and trained models on the same held-out seeds -> table (CSV + Markdown).

Episodes are the worlds ``env.reset(seed=s)`` draws for ``s = seed .. seed + episodes - 1``.
Prints the summary table and writes ``summary.csv``, ``summary.md`` and ``episodes.csv`` into
``--out-dir``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from reqiba_sb3.baselines import BASELINES, available_baselines
from reqiba_sb3.cli.args import add_config_arguments, config_values
from reqiba_sb3.cli.fleet import add_fleet_arguments, run_evaluate
from reqiba_sb3.common.checks import check_int, check_seed
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.common.files import writable_dir
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.evaluation.models import ModelScheme, describe_scenario, evaluation_config
from reqiba_sb3.evaluation.runner import DEFAULT_SEED, evaluate_schemes
from reqiba_sb3.evaluation.schemes import make_schemes
from reqiba_sb3.evaluation.statistics import CI_NOTE
from reqiba_sb3.ipnn.inference import check_scenario_weights


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--schemes",
        nargs="*",
        default=None,
        metavar="NAME",
        help=f"baselines to evaluate (default: all available of {', '.join(BASELINES)}); 'none' for models only",
    )
    parser.add_argument(
        "--model",
        action="append",
        default=[],
        metavar="[LABEL=]PATH",
        help="a trained SB3 model .zip to evaluate (repeatable); the label defaults to the file stem "
        "(a PATH that exists is taken whole, '=' included)",
    )
    parser.add_argument("--episodes", type=int, default=100, help="held-out episodes (default 100)")
    parser.add_argument(
        "--seed", type=int, default=DEFAULT_SEED, help=f"first held-out reset seed (default {DEFAULT_SEED})"
    )
    parser.add_argument("--out-dir", type=Path, default=Path("results/evaluate"), help="output directory")
    parser.add_argument("--no-optimum", action="store_true", help="skip the exact optimum (no fraction-of-optimum)")
    parser.add_argument("--prior-weights", type=Path, default=None, help="weights file of prior_supervised")
    parser.add_argument("--random-seed", type=int, default=0, help="seed of the random scheme (default 0)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--allow-config-change",
        action="store_true",
        help="evaluate --model files on a scenario other than the one they were trained on (the scenario flags)",
    )
    add_config_arguments(parser)
    add_fleet_arguments(parser, learned=False)


def model_spec(spec: str) -> tuple[str | None, str]:
    """``(label, path)`` of a ``--model [LABEL=]PATH`` value: the whole value when it names an existing file
    (a path may hold ``=``, e.g. ``runs/lr=1e-3/model.zip``), else the label before the first ``=``.

    :param spec: the value given to ``--model``.
    """
    if Path(spec).is_file():
        return None, spec
    label, sep, path = spec.partition("=")
    return (label or None, path) if sep else (None, spec)


def run(args: argparse.Namespace) -> int:

    values = config_values(args)
    writable_dir(args.out_dir, "--out-dir")  # before the evaluation, not after it
    if args.fleet is not None:  # a fleet of UAVs (reqiba_sb3.cli.fleet)
        config = ReqibaConfig.from_dict(values)
        check_scenario_weights(config)
        return run_evaluate(args, config)
    check_int("--episodes", args.episodes, 1)
    check_seed("--seed", args.seed, max(args.episodes, 1))
    check_seed("--random-seed", args.random_seed)
    names = available_baselines() if args.schemes is None else [n for n in args.schemes if n != "none"]
    unknown = sorted(set(names) - set(BASELINES))
    if unknown:
        raise ReqibaValueError(f"unknown scheme(s) {unknown}: allowed {sorted(BASELINES)}")
    schemes = make_schemes(names, prior_weights=args.prior_weights, random_seed=args.random_seed)
    models = []
    for spec in args.model:
        label, model_path = model_spec(spec)
        models.append(ModelScheme.from_file(model_path, label))
    if not schemes and not models:
        raise ReqibaValueError("nothing to evaluate: give --schemes and/or --model")
    # A model plays the scenario it was trained on; the scenario flags may change it only with
    # --allow-config-change (refused otherwise, naming the differing fields).
    config = evaluation_config(models, values, allow_config_change=args.allow_config_change)
    check_scenario_weights(config)
    print(f"scenario: {describe_scenario(config)}")
    schemes = [*schemes, *models]
    seeds = range(args.seed, args.seed + args.episodes)
    start = time.perf_counter()
    result = evaluate_schemes(config, schemes, seeds, optimum=not args.no_optimum, progress=not args.no_progress)
    seconds = time.perf_counter() - start
    paths = result.write(args.out_dir)
    print(result.to_markdown(), end="")
    print(
        f"\n{args.episodes} held-out episodes (seeds {args.seed}..{args.seed + args.episodes - 1}) in {seconds:.1f} s; "
        f"ratios of means over the same episodes; {CI_NOTE}"
    )
    for kind, path in paths.items():
        print(f"{kind}: {path}")
    return 0
