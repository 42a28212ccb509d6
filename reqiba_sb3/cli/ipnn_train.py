"""``reqiba ipnn-train``: generate (or load) a dataset, train the IPNN, save weights + metadata."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from reqiba_sb3.cli.ipnn_dataset import add_trial_arguments, parse_overrides
from reqiba_sb3.common.files import atomic_write
from reqiba_sb3.ipnn.weights import ACTIVATION_NAMES, ARCHITECTURE_PRESETS, FEATURE_SETS
from reqiba_sb3.training.ipnn import TrainSettings, band_table, train_ipnn
from reqiba_sb3.training.ipnn_dataset import generate_dataset, load_dataset

_DEFAULTS = TrainSettings()


def _int_list(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of integers") from None


def _name_list(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(","))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_trial_arguments(parser)
    parser.add_argument("--dataset", help="train on this .npz (from reqiba ipnn-dataset) instead of generating one")
    parser.add_argument(
        "--architecture",
        choices=list(ARCHITECTURE_PRESETS),
        default="default",
        help="named architecture: 'default' (ours: elevation features, 32,32 tanh) or 'paper' (the paper's "
        "inputs and 10,20,20 linear,linear,tanh); --features/--hidden/--activations override its parts",
    )
    parser.add_argument("--features", choices=list(FEATURE_SETS), help="input feature set (default: the preset's)")
    parser.add_argument("--hidden", type=_int_list, help="hidden layer sizes, e.g. 32,32 (default: the preset's)")
    parser.add_argument(
        "--activations",
        type=_name_list,
        help=f"one activation per hidden layer from {', '.join(ACTIVATION_NAMES)} (default: the preset's)",
    )
    parser.add_argument(
        "--held-out-trials", type=int, default=_DEFAULTS.held_out_trials, help="trials of the held-out set"
    )
    parser.add_argument("--batch-size", type=int, default=_DEFAULTS.batch_size)
    parser.add_argument("--lr", type=float, default=_DEFAULTS.lr, help="initial Adam learning rate")
    parser.add_argument("--max-epochs", type=int, default=_DEFAULTS.max_epochs)
    parser.add_argument("--patience", type=int, default=_DEFAULTS.patience, help="early-stopping patience (epochs)")
    parser.add_argument(
        "--out", default="ipnn.safetensors", help="weights file (a .json copy of the metadata is written next to it)"
    )
    parser.add_argument("--verbose", action="store_true", help="print the validation RMSE of every epoch")


def _write_json(path: Path, data: dict[str, Any]) -> None:
    def write(tmp: str) -> None:
        with open(tmp, "w") as fh:
            json.dump(data, fh, indent=2, sort_keys=True)
            fh.write("\n")

    atomic_write(path, write)


def run(args: argparse.Namespace) -> int:
    dataset = None
    if args.dataset:
        dataset = load_dataset(args.dataset)
        config, n_trials, floor, log_fraction = (
            dataset.config,
            len(dataset),
            dataset.gain_floor_db,
            dataset.log_fraction,
        )
    else:
        config, n_trials, floor = parse_overrides(args.set), args.trials, args.gain_floor_db
        log_fraction = args.log_fraction
    preset = ARCHITECTURE_PRESETS[args.architecture]
    settings = TrainSettings(
        n_trials=n_trials,
        seed=args.seed,
        hidden_sizes=args.hidden or preset["hidden_sizes"],
        activations=args.activations or preset["activations"],
        features=args.features or preset["features"],
        gain_floor_db=floor,
        log_fraction=log_fraction,
        held_out_trials=args.held_out_trials,
        batch_size=args.batch_size,
        lr=args.lr,
        max_epochs=args.max_epochs,
        patience=args.patience,
    )
    dataset_s = None
    if dataset is None:
        print(
            f"generating {n_trials} trials, UAV heights U[{args.height_min:g}, {args.height_max:g}] m, "
            f"{100 * log_fraction:g} % with a log-uniform BS distance"
        )
        start = time.perf_counter()
        dataset = generate_dataset(
            n_trials,
            args.seed,
            config,
            (args.height_min, args.height_max),
            floor,
            progress=not args.no_progress,
            log_fraction=log_fraction,
        )
        dataset_s = round(time.perf_counter() - start, 2)
        print(f"dataset generated in {dataset_s:.1f} s")
    start = time.perf_counter()
    result = train_ipnn(settings, dataset, progress=not args.no_progress, log=print if args.verbose else None)
    elapsed = time.perf_counter() - start
    if dataset_s is not None:
        result.record["dataset_seconds"] = dataset_s
    out = Path(args.out)
    result.model.save(out, dataset.config, result.record)
    _write_json(
        out.with_suffix(".json"),
        {"architecture": result.model.architecture, "config": dataset.config.to_dict(), "training": result.record},
    )
    record = result.record
    held = record["held_out"]
    lo, hi = record["held_out_set"]["distance_range_m"]
    print(
        f"architecture {result.model.architecture}\n"
        f"trained on {record['split']['train']} samples, {record['epochs']} epochs "
        f"(best {record['best_epoch']}) in {record['training_seconds']:.1f} s "
        f"({elapsed:.1f} s with the held-out set)\n"
        f"held-out ({held['n']} samples, BS distance uniform in [{lo:g}, {hi:g}] m): RMSE {held['rmse_db']:.3f} dB, "
        f"MAE {held['mae_db']:.3f} dB, p95 {held['p95_db']:.3f} dB, max {held['max_db']:.2f} dB\n"
        f"held-out RMSE by UAV height: "
        + ", ".join(f"{band} m {v:.3f} dB" for band, v in held["rmse_db_by_height_m"].items())
        + "\nheld-out errors by distance band and LoS state (dB):\n"
        + band_table(held)
        + f"\nweights -> {out} (metadata copy {out.with_suffix('.json')})"
    )
    return 0
