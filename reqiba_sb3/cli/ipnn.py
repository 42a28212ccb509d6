"""``python -m reqiba_sb3.cli.ipnn {dataset,train} ...``: same as ``reqiba ipnn-dataset`` / ``reqiba ipnn-train``."""

from __future__ import annotations

import argparse
import sys

from reqiba_sb3.cli import ipnn_dataset as dataset_cli
from reqiba_sb3.cli import ipnn_train as train_cli


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m reqiba_sb3.cli.ipnn", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module, text in (
        ("dataset", dataset_cli, "generate the IPNN Monte-Carlo dataset"),
        ("train", train_cli, "(re)train the interference prediction network"),
    ):
        module.add_arguments(sub.add_parser(name, help=text, description=text))
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    return int((dataset_cli if args.command == "dataset" else train_cli).run(args))


if __name__ == "__main__":
    raise SystemExit(main())
