"""The fleet sweep over size and spread, resumable: one JSON file per (height, spread, N) point.

The same protocol as ``reqiba sweep fleet_size`` (:func:`reqiba_sb3.fleet.sweep.run_fleet_sweep`): held-out
worlds of reset seeds ``--seed .. --seed + episodes - 1``, Table I with ``candidate_rule="predicted_sinr"``,
formation turns, ``sharing="equal"``; the non-learned schemes (deterministic, no training seeds) as fractions of
``fleet_optimum`` (ratio of means over the episodes), or of the named bound ``fleet_group_bound`` where the
joint grid is above the sweep's ``SWEEP_MAX_STATES``. A finished point is skipped on a rerun; at the end
``fleet_size.csv`` and ``fleet_size.png`` are written into ``--out`` from every point of ``--heights``.

    nice -n 10 python scripts/fleet_sweep.py --out docs/results/fleet [--episodes 30] [--heights 100]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
from pathlib import Path
from typing import Any

from reqiba_sb3.common.files import write_text_atomic
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.fleet.sweep import DEFAULT_SIZES, DEFAULT_SPREADS, run_fleet_sweep, write_sweep


def _cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    out = Path(args.out)
    runs = out / "sweep_runs"
    runs.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    for height in args.heights:
        config = ReqibaConfig(uav_height_m=height, candidate_rule="predicted_sinr")
        for spread in args.spreads:
            for n in args.sizes:
                path = runs / f"h{height:g}_s{spread:g}_n{n}.json"
                if not path.exists():
                    start = _cpu_seconds()
                    point = run_fleet_sweep(config, [n], [spread], args.episodes, args.seed)
                    for r in point:
                        r["uav_height_m"] = height
                    record = {"rows": point, "cpu_seconds": _cpu_seconds() - start, "loadavg": os.getloadavg()}
                    write_text_atomic(path, json.dumps(record))
                    print(f"h={height:g} spread={spread:g} N={n} done", flush=True)
                rows += json.loads(path.read_text())["rows"]
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=2_000_000, help="first held-out reset seed")
    parser.add_argument("--heights", type=float, nargs="+", default=[100.0])
    parser.add_argument("--sizes", type=int, nargs="+", default=list(DEFAULT_SIZES))
    parser.add_argument("--spreads", type=float, nargs="+", default=list(DEFAULT_SPREADS))
    args = parser.parse_args()
    rows = run(args)
    write_sweep(rows, Path(args.out))


if __name__ == "__main__":
    main()
