"""``reqiba prior-train``: generate the prior classifier's dataset and (re)train it.

Writes a safetensors weights file (atomically) whose metadata records the configuration, seeds,
dataset size and held-out accuracy. To refresh the shipped weights::

    reqiba prior-train --out reqiba_sb3/baselines/weights/prior_classifier.safetensors
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from reqiba_sb3.baselines.prior.dataset import PriorDataset, generate_prior_dataset
from reqiba_sb3.cli.args import add_config_arguments, config_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("prior_classifier.safetensors"), help="weights file to write")
    parser.add_argument("--scenarios", type=int, default=10000, help="Monte-Carlo trials (scenarios) (default 10000)")
    parser.add_argument("--positions", type=int, default=10, help="trajectory positions sampled per trial (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="dataset and training seed (default 0)")
    parser.add_argument("--height-min-m", type=float, default=20.0, help="lowest UAV height in m (default 20)")
    parser.add_argument("--height-max-m", type=float, default=200.0, help="highest UAV height in m (default 200)")
    parser.add_argument("--n-nearest", type=int, default=5, help="interferers per candidate (default 5)")
    parser.add_argument("--epochs", type=int, default=8, help="training epochs (default 8)")
    parser.add_argument("--batch-size", type=int, default=256, help="minibatch size (default 256)")
    parser.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (default 1e-3)")
    parser.add_argument("--dataset", type=Path, default=None, help="load this .npz dataset instead of generating one")
    parser.add_argument("--save-dataset", type=Path, default=None, help="also write the generated dataset (.npz)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_config_arguments(parser)


def run(args: argparse.Namespace) -> int:
    # Imported where used: it imports torch, which importing this module must not (the torch-free import).
    from reqiba_sb3.baselines.prior.train import train_prior

    config = config_from_args(args)
    start = time.perf_counter()
    if args.dataset is not None:
        dataset = PriorDataset.load(args.dataset)
    else:
        dataset = generate_prior_dataset(
            config,
            args.scenarios,
            args.positions,
            seed=args.seed,
            height_min_m=args.height_min_m,
            height_max_m=args.height_max_m,
            n_nearest=args.n_nearest,
            progress=not args.no_progress,
        )
        if args.save_dataset is not None:
            print(f"dataset: {dataset.save(args.save_dataset)}")
    dataset_seconds = time.perf_counter() - start
    model, report = train_prior(
        dataset,
        config.n_candidates,
        args.n_nearest,
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
    )
    metadata = {
        "config": config.to_dict(),
        "dataset": {
            "source": str(args.dataset) if args.dataset is not None else "generated",
            "scenarios": args.scenarios,
            "positions_per_scenario": args.positions,
            "seed": args.seed,
            "height_range_m": [args.height_min_m, args.height_max_m],
            "samples": len(dataset),
            "seconds": round(dataset_seconds, 3),
        },
        "training": {"epochs": args.epochs, "batch_size": args.batch_size, "lr": args.lr, "seed": args.seed},
        "report": report.to_dict(),
    }
    path = model.save(args.out, metadata)
    print(json.dumps(report.to_dict(), indent=2))
    print(
        f"held-out accuracy {report.test_accuracy:.3f} (closest slot {report.closest_accuracy:.3f}, strongest slot "
        f"{report.strongest_accuracy:.3f}); rate ratio {report.test_rate_ratio:.3f}; "
        f"dataset {dataset_seconds:.1f} s, training {report.train_seconds:.1f} s"
    )
    print(f"weights: {path}")
    return 0
