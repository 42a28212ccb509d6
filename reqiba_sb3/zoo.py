"""rl-zoo3 entry point that knows :class:`reqiba_sb3.DoubleDQN` (rl-zoo3's ``--algo`` list is closed).

    python -m reqiba_sb3.zoo train --algo double_dqn --env Reqiba-v0 --gym-packages reqiba_sb3 \\
        -conf double_dqn.yml
    python -m reqiba_sb3.zoo enjoy --algo double_dqn --env Reqiba-v0 --gym-packages reqiba_sb3 \\
        --folder logs --exp-id 1 --no-render -n 500
    python -m reqiba_sb3.zoo configs        # the shipped hyperparameter files and where they are

The hyperparameter files ship inside the package (``reqiba_sb3/zoo_configs/``, also linked as the
repository's ``zoo_configs/``): ``-conf`` (``--conf-file``) takes a path, or the name of a shipped file
(``double_dqn.yml`` or ``double_dqn``) when no such path exists. Stock rl-zoo3 (``python -m rl_zoo3.train``)
needs the path: ``python -m reqiba_sb3.zoo configs`` prints it.

Every other argument is rl-zoo3's own (``python -m rl_zoo3.train --help``). Torch runs with
``REQIBA_TORCH_THREADS`` threads (default 1: fastest for these small networks); the process is set up
as ``reqiba`` commands set theirs up (:func:`reqiba_sb3.common.process.set_up_process`).
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path

from reqiba_sb3.common.errors import ReqibaExtraError
from reqiba_sb3.common.extras import require
from reqiba_sb3.common.process import set_up_process

#: algorithm name on the rl-zoo3 command line -> "module:class"
ZOO_ALGOS = {"double_dqn": "reqiba_sb3.algorithms:DoubleDQN"}
COMMANDS = ("train", "enjoy", "configs")
#: The shipped rl-zoo3 hyperparameter files (package data).
CONFIG_DIR = Path(__file__).resolve().parent / "zoo_configs"
CONF_FLAGS = ("-conf", "--conf-file")
USAGE = (
    "usage: python -m reqiba_sb3.zoo {train,enjoy} [rl-zoo3 arguments] | configs\n"
    "  train, enjoy: rl-zoo3's train and enjoy with --algo double_dqn (reqiba_sb3.DoubleDQN) added;\n"
    "                -conf takes a path or a shipped file's name (see configs)\n"
    "  configs:      list the shipped hyperparameter files and their paths"
)


def shipped_configs() -> dict[str, Path]:
    """The shipped rl-zoo3 hyperparameter files: name (``double_dqn.yml``) -> path."""
    return {p.name: p for p in sorted(CONFIG_DIR.glob("*.yml"))}


def resolve_config(value: str) -> str:
    """The ``-conf`` value as rl-zoo3 gets it: ``value`` if it is an existing path, else the path of the shipped
    file it names (``double_dqn`` or ``double_dqn.yml``), else ``value`` unchanged (rl-zoo3 reports it).

    :param value: the ``-conf`` argument.
    """
    if Path(value).exists():
        return value
    shipped = shipped_configs()
    name = Path(value).name
    for candidate in (name, f"{name}.yml"):
        if candidate in shipped and Path(value).parent in (Path("."), Path("zoo_configs")):
            return str(shipped[candidate])
    return value


def _with_shipped_configs(args: list[str]) -> list[str]:
    out = list(args)
    for i, arg in enumerate(out):
        if arg in CONF_FLAGS and i + 1 < len(out):
            out[i + 1] = resolve_config(out[i + 1])
        elif arg.startswith("--conf-file="):
            out[i] = "--conf-file=" + resolve_config(arg.split("=", 1)[1])
    return out


def register_algorithms() -> None:
    """Add the REQIBA algorithms to rl-zoo3's algorithm table (idempotent)."""
    # Imported where used: rl-zoo3 (the optional zoo extra) and torch, which importing this module must not
    # (``python -m reqiba_sb3.zoo`` names the missing extra in one line).
    from rl_zoo3.utils import ALGOS

    for name, target in ZOO_ALGOS.items():
        module, cls = target.split(":")
        ALGOS.setdefault(name, getattr(importlib.import_module(module), cls))


def main(argv: list[str] | None = None) -> int:
    """``python -m reqiba_sb3.zoo``: exit status 0, or 2 with one line on stderr (bad command, missing extra)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] in (["-h"], ["--help"]):
        print(USAGE)
        return 0
    if not argv or argv[0] not in COMMANDS:
        print(USAGE, file=sys.stderr)
        return 2
    command, rest = argv[0], _with_shipped_configs(argv[1:])
    if command == "configs":
        for name, path in shipped_configs().items():
            print(f"{name:28s} {path}")
        return 0
    try:
        require("rl_zoo3", "zoo", f"python -m reqiba_sb3.zoo {command}")
    except ReqibaExtraError as err:
        print(f"python -m reqiba_sb3.zoo: error: {err}", file=sys.stderr)
        return 2
    set_up_process()
    register_algorithms()
    import torch

    torch.set_num_threads(int(os.environ.get("REQIBA_TORCH_THREADS", "1")))
    sys.argv = [f"rl_zoo3.{command}", *rest]
    if command == "train":
        from rl_zoo3.train import train

        train()
    else:
        from rl_zoo3.enjoy import enjoy

        enjoy()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
