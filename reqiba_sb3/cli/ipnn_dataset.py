"""``reqiba ipnn-dataset``: generate the IPNN Monte-Carlo dataset and write it to an ``.npz`` file."""

from __future__ import annotations

import argparse
import time

import numpy as np

from reqiba_sb3.cli.args import parse_assignments
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.training.ipnn_dataset import (
    DEFAULT_GAIN_FLOOR_DB,
    DEFAULT_HEIGHT_RANGE_M,
    DEFAULT_LOG_FRACTION,
    floor_fraction,
    generate_dataset,
    save_dataset,
)

DEFAULT_TRIALS = 200_000


def parse_overrides(items: list[str] | None) -> ReqibaConfig:
    """A ``ReqibaConfig`` from ``--set FIELD=VALUE`` strings (values parsed as YAML scalars)."""
    return ReqibaConfig.from_dict(parse_assignments(items, "--set"))


def add_trial_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments shared with ``reqiba ipnn-train`` that define how trials are generated."""
    parser.add_argument("--trials", type=int, default=DEFAULT_TRIALS, help="Monte-Carlo trials (= samples)")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--height-min", type=float, default=DEFAULT_HEIGHT_RANGE_M[0], help="lowest UAV height (m)")
    parser.add_argument("--height-max", type=float, default=DEFAULT_HEIGHT_RANGE_M[1], help="highest UAV height (m)")
    parser.add_argument(
        "--gain-floor-db",
        type=float,
        default=DEFAULT_GAIN_FLOOR_DB,
        help="floor of the BS array gain in the target, dB relative to its peak (negative)",
    )
    parser.add_argument(
        "--log-fraction",
        type=float,
        default=DEFAULT_LOG_FRACTION,
        help="fraction of trials whose BS is at a log-uniform distance (the rest: uniform over the area, "
        "the paper's trials; 0 = exactly the paper's dataset)",
    )
    parser.add_argument(
        "--set", action="append", metavar="FIELD=VALUE", help="override a ReqibaConfig field (repeatable)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_trial_arguments(parser)
    parser.add_argument("--out", default="ipnn_dataset.npz", help="output .npz file")


def run(args: argparse.Namespace) -> int:
    config = parse_overrides(args.set)
    start = time.perf_counter()
    dataset = generate_dataset(
        args.trials,
        seed=args.seed,
        config=config,
        height_range_m=(args.height_min, args.height_max),
        gain_floor_db=args.gain_floor_db,
        progress=not args.no_progress,
        log_fraction=args.log_fraction,
    )
    elapsed = time.perf_counter() - start
    path = save_dataset(dataset, args.out)
    print(
        f"{len(dataset)} samples in {elapsed:.1f} s -> {path}\n"
        f"  BS distance below 300 m in {100 * np.mean(dataset.distance_m < 300):.1f} % of samples "
        f"(log-uniform distance in {100 * dataset.log_fraction:g} % of trials)\n"
        f"  LoS fraction {np.mean(dataset.los):.3f}, target changed by the gain floor on "
        f"{100 * floor_fraction(dataset):.2f} % of samples\n"
        f"  target range {dataset.target_dbm.min():.1f} .. {dataset.target_dbm.max():.1f} dBm"
    )
    return 0
