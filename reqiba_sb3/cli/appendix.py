"""``reqiba appendix``: the paper's Appendix (the SINR CDF under Nakagami-m fading) checked and measured.

::

    reqiba appendix --out-dir docs/results                                  # sections 1-4 (~minutes)
    reqiba appendix --out-dir docs/results --fading-sweep results/fading/height.csv \\
        --reference-sweep docs/results/height.csv --value 100               # + REQIBA with fading on

Writes ``sinr_cdf.md``, ``sinr_cdf.png`` and ``coverage_vs_height.png`` into ``--out-dir``. The
fading sweep is run beforehand with ``reqiba sweep height --values 100 --env fading=nakagami ...``;
``--reference-sweep`` is the same sweep without fading. The scenario flags (``--env`` etc.) change
the base scenario of sections 1-4 (its height is replaced by each height of the report).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from reqiba_sb3.cli.args import add_config_arguments, config_from_args
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.common.file_reading import MAX_JSON_BYTES, read_bytes
from reqiba_sb3.common.files import writable_dir


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out-dir", type=Path, default=Path("results/appendix"), help="output directory")
    budget = parser.add_argument_group("budget")
    budget.add_argument("--draws", type=int, default=40_000, help="Monte Carlo draws per case (default 40000)")
    budget.add_argument("--env-scenes", type=int, default=300, help="env episodes per height, section 2 (300)")
    budget.add_argument("--los-scenes", type=int, default=40, help="building grids per height, section 3 (40)")
    budget.add_argument("--coverage-scenes", type=int, default=100, help="env episodes per height, section 4 (100)")
    budget.add_argument("--seed", type=int, default=0, help="seed of every generator (default 0)")
    sweep = parser.add_argument_group("REQIBA with fading (section 5)")
    sweep.add_argument("--fading-sweep", type=Path, default=None, help="CSV of a `reqiba sweep` with fading on")
    sweep.add_argument("--reference-sweep", type=Path, default=None, help="CSV of the same sweep without fading")
    sweep.add_argument("--value", type=float, default=100.0, help="value of the swept field compared (default 100)")
    sweep.add_argument("--sweep-note", default="", help="a sentence added to the sweeps' budget (e.g. the seeds)")
    add_config_arguments(parser)


def run(args: argparse.Namespace) -> int:
    # Imported where used: it imports torch, which importing this module must not (the torch-free import).
    from reqiba_sb3.experiments.appendix.compute import compute, read_sweep_rows
    from reqiba_sb3.experiments.appendix.report import write_report
    from reqiba_sb3.experiments.appendix.results import AppendixSettings
    from reqiba_sb3.experiments.appendix.text import fading_section

    for name in ("draws", "env_scenes", "los_scenes", "coverage_scenes"):
        if getattr(args, name) < 1:
            flag = "--" + name.replace("_", "-")
            raise ReqibaValueError(f"{flag}={getattr(args, name)} is invalid: allowed an integer >= 1")
    if (args.fading_sweep is None) != (args.reference_sweep is None):
        raise ReqibaValueError("--fading-sweep and --reference-sweep go together: give both or neither")
    out = writable_dir(args.out_dir, "--out-dir")
    fading_markdown = None
    if args.fading_sweep is not None:
        fading = read_sweep_rows(args.fading_sweep, args.value)
        reference = read_sweep_rows(args.reference_sweep, args.value)
        budget = (
            f"With fading: `{args.fading_sweep}` ({sweep_budget(args.fading_sweep)}). "
            f"Without: `{args.reference_sweep}` ({sweep_budget(args.reference_sweep)}). {args.sweep_note}"
        ).rstrip()
        fading_markdown = fading_section(fading, reference, budget)
    settings = AppendixSettings(
        base=config_from_args(args),
        draws=args.draws,
        env_scenes=args.env_scenes,
        los_scenes=args.los_scenes,
        coverage_scenes=args.coverage_scenes,
        seed=args.seed,
    )
    results = compute(settings, progress=True)
    for kind, path in write_report(out, settings, results, fading_markdown).items():
        print(f"{kind}: {path}")
    return 0


def sweep_budget(csv_path: Path) -> str:
    """The ``Budget:`` sentence of the sweep's Markdown beside its CSV, or a note that it is missing."""
    md = csv_path.with_suffix(".md")
    if md.is_file():  # a regular file (not a FIFO), read within a bound
        text = read_bytes(md, MAX_JSON_BYTES, "sweep Markdown").decode("utf-8", errors="replace")
        for line in text.splitlines():
            if line.startswith("Budget:"):
                return line.removeprefix("Budget:").strip().rstrip(".")
    return "budget not recorded"
