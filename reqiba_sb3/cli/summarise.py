"""``python -m reqiba_sb3.cli.summarise DIR [--env FIELD=VALUE ...]``: rebuild a ``reqiba evaluate``
directory's ``summary.csv``, ``summary.md`` and ``provenance.json`` from its ``episodes.csv`` by today's
summary rule (:func:`~reqiba_sb3.evaluation.runner.rebuild_summary`; nothing is played again). The scenario
flags name the scenario the episodes were played on (the settings hash covers it)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from reqiba_sb3.cli.args import add_config_arguments, config_values
from reqiba_sb3.common.errors import ReqibaError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.evaluation.runner import rebuild_summary


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("dirs", nargs="+", type=Path, help="reqiba evaluate output directories (with episodes.csv)")
    add_config_arguments(parser)
    args = parser.parse_args(argv)
    try:
        config = ReqibaConfig.from_dict(config_values(args))
        for d in args.dirs:
            paths = rebuild_summary(d, config)
            print(f"{d}: {', '.join(str(p) for p in paths.values())}")
    except (ReqibaError, OSError) as err:
        print(f"summarise: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
