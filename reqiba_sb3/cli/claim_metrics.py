"""``python -m reqiba_sb3.cli.claim_metrics CSV --scheme S [--versus ...]``: both normalised-throughput
statistics of a claim from a sweep CSV (:mod:`reqiba_sb3.experiments.sweep.claim_metrics`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from reqiba_sb3.cli.main import USAGE_ERROR, USER_ERRORS, error_text
from reqiba_sb3.experiments.sweep.claim_metrics import claim_rows, markdown, read_sweep_csv
from reqiba_sb3.experiments.sweep.definitions import PROTOCOLS


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", type=Path, help="a sweep CSV (reqiba sweep's <sweep>.csv)")
    parser.add_argument("--scheme", required=True, help="the scheme of the claim, e.g. ddqn_ipnn")
    parser.add_argument("--versus", nargs="*", default=[], help="schemes compared with (the best of them by each)")
    parser.add_argument("--protocol", nargs="+", choices=PROTOCOLS, default=list(PROTOCOLS))
    args = parser.parse_args(argv)
    try:
        rows = read_sweep_csv(args.csv)
        print(markdown(claim_rows(rows, args.scheme, args.versus, args.protocol)), end="")
    except USER_ERRORS as err:  # one line, as from the reqiba command
        parser.exit(USAGE_ERROR, f"{parser.prog}: error: {error_text(err)}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
