"""``python -m reqiba_sb3.cli.claim_metrics CSV --scheme S [--versus ...]``: both normalised-throughput
statistics of a claim from a sweep CSV (:mod:`reqiba_sb3.experiments.sweep.claim_metrics`)."""

from __future__ import annotations

import argparse
import csv
from collections.abc import Sequence
from pathlib import Path

from reqiba_sb3.experiments.sweep.claim_metrics import claim_rows, markdown
from reqiba_sb3.experiments.sweep.definitions import PROTOCOLS


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", type=Path, help="a sweep CSV (reqiba sweep's <sweep>.csv)")
    parser.add_argument("--scheme", required=True, help="the scheme of the claim, e.g. ddqn_ipnn")
    parser.add_argument("--versus", nargs="*", default=[], help="schemes compared with (the best of them by each)")
    parser.add_argument("--protocol", nargs="+", choices=PROTOCOLS, default=list(PROTOCOLS))
    args = parser.parse_args(argv)
    with open(args.csv, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    print(markdown(claim_rows(rows, args.scheme, args.versus, args.protocol)), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
