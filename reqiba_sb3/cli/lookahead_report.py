"""``python -m reqiba_sb3.cli.lookahead_report``: the look-ahead table (docs/lookahead.md), trained and scored
case by case, resumable (:mod:`reqiba_sb3.experiments.lookahead_report`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from reqiba_sb3.cli.args import parse_assignments
from reqiba_sb3.cli.main import USAGE_ERROR, USER_ERRORS, error_text
from reqiba_sb3.experiments.lookahead_report import ReportSettings, run_report
from reqiba_sb3.training.presets import preset_scenario

COMMAND = "python -m reqiba_sb3.cli.lookahead_report"


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, required=True)
    parser.add_argument("--train-seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--eval-seed", type=int, default=2_000_000)
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--heights", type=float, nargs="*", default=[20.0, 50.0, 100.0, 150.0, 200.0])
    parser.add_argument("--turn-cases", nargs="*", default=["100:0.5"], metavar="HEIGHT:Q")
    parser.add_argument("--preset", default="lookahead")
    parser.add_argument("--episodes", type=int, default=None, help="training episodes (default: the preset's)")
    parser.add_argument("--env", nargs="*", default=[], metavar="FIELD=VALUE", help="scenario fields over the preset's")
    parser.add_argument("--hyperparams", nargs="*", default=[], metavar="NAME=VALUE")
    parser.add_argument("--table-only", action="store_true", help="tabulate the finished runs, train nothing")
    parser.add_argument(
        "--held-out-backfill",
        action="store_true",
        help="complete records of an earlier version on their held-out episodes only (no training replay)",
    )
    args = parser.parse_args(argv)
    settings = ReportSettings(
        preset=args.preset,
        episodes=args.episodes,
        eval_seed=args.eval_seed,
        eval_episodes=args.eval_episodes,
        command=" ".join([COMMAND, *(a for a in argv if a not in ("--table-only", "--held-out-backfill"))]),
    )
    scenario = {**preset_scenario(args.preset), **parse_assignments(args.env, "--env")}
    hyperparams = parse_assignments(args.hyperparams, "--hyperparams")
    turns = [(float(h), float(q)) for h, q in (c.split(":") for c in args.turn_cases)]
    cases = [(h, 0.0) for h in args.heights] + turns
    try:
        run_report(
            args.out_dir,
            cases,
            args.train_seeds,
            settings,
            scenario,
            hyperparams,
            table_only=args.table_only,
            online=not args.held_out_backfill,
        )
    except USER_ERRORS as err:  # one line, as from the reqiba command
        parser.exit(USAGE_ERROR, f"{parser.prog}: error: {error_text(err)}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
