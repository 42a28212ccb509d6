"""``reqiba demo``: the shipped models against every baseline, then train, evaluate and plot
(:mod:`reqiba_sb3.experiments.demo.run`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from reqiba_sb3.common.checks import check_int
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.common.files import writable_dir
from reqiba_sb3.experiments.demo.run import FIRST_EPISODES, DemoSettings, run_demo
from reqiba_sb3.training.presets import PRESETS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=list(PRESETS), default="fast", help="training preset (default: fast)")
    parser.add_argument("--episodes", type=int, help="training episodes (default: the preset's)")
    parser.add_argument("--eval-episodes", type=int, default=100, help="held-out evaluation episodes (default: 100)")
    parser.add_argument(
        "--first-episodes",
        type=int,
        default=FIRST_EPISODES,
        help=f"held-out episodes of the first comparison of the shipped models (default: {FIRST_EPISODES}; 0: none)",
    )
    parser.add_argument("--no-train", action="store_true", help="stop after the first comparison")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    parser.add_argument("--out-dir", default="results/demo", help="output folder (default: results/demo)")


def run(args: argparse.Namespace) -> int:
    check_int("--eval-episodes", args.eval_episodes, 1)
    check_int("--first-episodes", args.first_episodes, 0)
    check_int("--episodes", args.episodes, 1, allow_none=True, note="(or leave it out: the preset's)")
    if args.no_train and args.first_episodes == 0:
        raise ReqibaValueError("--no-train with --first-episodes 0 leaves nothing to do: give --first-episodes N")
    out = Path(args.out_dir)
    writable_dir(out, "--out-dir")
    settings = DemoSettings(
        preset=args.preset,
        episodes=args.episodes,
        eval_episodes=args.eval_episodes,
        first_episodes=args.first_episodes,
        no_train=args.no_train,
        seed=args.seed,
        out_dir=out,
    )
    return run_demo(settings)
