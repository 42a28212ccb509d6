"""The ``reqiba`` command line: one subcommand per module, imported only when used.

Each subcommand module defines ``add_arguments(parser: argparse.ArgumentParser) -> None`` and
``run(args: argparse.Namespace) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: subcommand -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("reqiba_sb3.experiments.demo", "main job: train REQIBA on the default scenario, evaluate it, plot"),
    "train": ("reqiba_sb3.training.cli", "train a (Double) DQN policy on Reqiba-v0"),
    "evaluate": ("reqiba_sb3.evaluation.cli", "evaluate schemes and trained models on held-out seeds"),
    "sweep": ("reqiba_sb3.experiments.sweep_cli", "run a paper-figure parameter sweep"),
    "ipnn-dataset": ("reqiba_sb3.ipnn.dataset_cli", "generate the IPNN Monte-Carlo dataset"),
    "ipnn-train": ("reqiba_sb3.ipnn.train_cli", "(re)train the interference prediction network"),
    "prior-train": ("reqiba_sb3.baselines.prior_train_cli", "(re)train the prior static classifier baseline"),
}


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="reqiba", description="REQIBA on Reqiba-v0: train, evaluate, sweep, demo.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    wanted = None
    if argv:
        wanted = next((a for a in argv if not a.startswith("-")), None)
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == wanted:  # only the chosen subcommand's module is imported
            importlib.import_module(module).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    module = importlib.import_module(SUBCOMMANDS[args.command][0])
    return int(module.run(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
