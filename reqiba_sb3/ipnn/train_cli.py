"""``reqiba ipnn-train``: generate (or load) a dataset, train the IPNN, save weights + metadata."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from reqiba_sb3.files import atomic_write
from reqiba_sb3.ipnn.dataset import generate_dataset, load_dataset
from reqiba_sb3.ipnn.dataset_cli import add_trial_arguments, parse_overrides
from reqiba_sb3.ipnn.training import TrainSettings, train_ipnn
from reqiba_sb3.ipnn.weights import PAPER_ACTIVATIONS, PAPER_HIDDEN_SIZES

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
        "--hidden", type=_int_list, default=PAPER_HIDDEN_SIZES, help="hidden layer sizes (default 10,20,20)"
    )
    parser.add_argument(
        "--activations",
        type=_name_list,
        default=PAPER_ACTIVATIONS,
        help="one activation per hidden layer: linear, tanh, relu (default linear,linear,tanh)",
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
        config, n_trials, floor = dataset.config, len(dataset), dataset.gain_floor_db
    else:
        config, n_trials, floor = parse_overrides(args.set), args.trials, args.gain_floor_db
    settings = TrainSettings(
        n_trials=n_trials,
        seed=args.seed,
        hidden_sizes=args.hidden,
        activations=args.activations,
        gain_floor_db=floor,
        batch_size=args.batch_size,
        lr=args.lr,
        max_epochs=args.max_epochs,
        patience=args.patience,
    )
    dataset_s = None
    if dataset is None:
        print(f"generating {n_trials} trials, UAV heights U[{args.height_min:g}, {args.height_max:g}] m")
        start = time.perf_counter()
        dataset = generate_dataset(
            n_trials, args.seed, config, (args.height_min, args.height_max), floor, progress=not args.no_progress
        )
        dataset_s = round(time.perf_counter() - start, 2)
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
    held = result.record["held_out"]
    print(
        f"trained on {result.record['split']['train']} samples, {result.record['epochs']} epochs "
        f"(best {result.record['best_epoch']}) in {elapsed:.1f} s\n"
        f"held-out ({held['n']} samples): RMSE {held['rmse_db']:.3f} dB, MAE {held['mae_db']:.3f} dB, "
        f"p95 {held['p95_db']:.3f} dB, max {held['max_db']:.2f} dB\n"
        f"held-out RMSE by UAV height: "
        + ", ".join(f"{band} m {v:.3f} dB" for band, v in held["rmse_db_by_height_m"].items())
        + f"\nweights -> {out} (metadata copy {out.with_suffix('.json')})"
    )
    return 0
