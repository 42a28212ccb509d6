"""``python -m reqiba_sb3.cli.paired_table DIR [DIR ...] --reference S``: the paired comparison of schemes
from ``reqiba evaluate`` outputs (:mod:`reqiba_sb3.experiments.paired_table`)."""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence

from reqiba_sb3.experiments.paired_table import markdown, paired_rows, read_episodes


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+", help="output directories of reqiba evaluate (with episodes.csv)")
    parser.add_argument("--reference", required=True, help="the scheme the others are compared with")
    parser.add_argument("--labels", nargs="*", help="a label per directory (default: its name)")
    args = parser.parse_args(argv)
    labels = args.labels or [os.path.basename(os.path.normpath(d)) for d in args.dirs]
    if len(labels) != len(args.dirs):
        parser.error(f"--labels has {len(labels)} entries for {len(args.dirs)} directories")
    try:
        tables = [
            (label, paired_rows(read_episodes(os.path.join(d, "episodes.csv")), args.reference))
            for label, d in zip(labels, args.dirs, strict=True)
        ]
    except ValueError as err:
        parser.error(str(err))
    print(markdown(tables, args.reference))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
