"""``python -m reqiba_sb3.cli.candidate_table OUT_DIR SWEEP``: the candidate-stage table of a finished sweep
(:mod:`reqiba_sb3.experiments.sweep.candidate_table`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from reqiba_sb3.experiments.sweep.candidate_table import candidate_table
from reqiba_sb3.experiments.sweep.settings import SweepSettings


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", help="the sweep's output directory")
    parser.add_argument("sweep", help="the sweep's name (e.g. height)")
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--episodes", type=int, default=None)
    parser.add_argument("--last-k", type=int, default=None)
    parser.add_argument("--eval-episodes", type=int, default=100)
    args = parser.parse_args(argv)
    settings = SweepSettings(
        preset=args.preset, episodes=args.episodes, last_k=args.last_k, eval_episodes=args.eval_episodes
    )
    print(candidate_table(args.out_dir, args.sweep, settings), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
