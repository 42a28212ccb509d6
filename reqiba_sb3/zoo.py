"""rl-zoo3 entry point that knows :class:`reqiba_sb3.DoubleDQN` (rl-zoo3's ``--algo`` list is closed).

    python -m reqiba_sb3.zoo train --algo double_dqn --env Reqiba-v0 --gym-packages reqiba_sb3 \\
        -conf double_dqn.yml
    python -m reqiba_sb3.zoo enjoy --algo double_dqn --env Reqiba-v0 --gym-packages reqiba_sb3 \\
        --folder logs --exp-id 1 --no-render -n 500
    python -m reqiba_sb3.zoo configs        # the shipped hyperparameter files and where they are
    python -m reqiba_sb3.zoo inspect logs/double_dqn/Reqiba-v0_1   # a received run's settings, safely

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
from typing import Any

import yaml

from reqiba_sb3.common.errors import ReqibaError, ReqibaExtraError, ReqibaFileError, cut
from reqiba_sb3.common.extras import require
from reqiba_sb3.common.file_reading import read_bytes
from reqiba_sb3.common.process import set_up_process
from reqiba_sb3.common.yaml_loader import MAX_FILE_BYTES, ReqibaSafeLoader, check_expansion

#: algorithm name on the rl-zoo3 command line -> "module:class"
ZOO_ALGOS = {"double_dqn": "reqiba_sb3.algorithms:DoubleDQN"}
COMMANDS = ("train", "enjoy", "configs", "inspect")
#: The shipped rl-zoo3 hyperparameter files (package data).
CONFIG_DIR = Path(__file__).resolve().parent / "zoo_configs"
CONF_FLAGS = ("-conf", "--conf-file")
USAGE = (
    "usage: python -m reqiba_sb3.zoo {train,enjoy} [rl-zoo3 arguments] | configs | inspect PATH\n"
    "  train, enjoy: rl-zoo3's train and enjoy with --algo double_dqn (reqiba_sb3.DoubleDQN) added;\n"
    "                -conf takes a path or a shipped file's name (see configs)\n"
    "  configs:      list the shipped hyperparameter files and their paths\n"
    "  inspect PATH: the settings of a zoo run (its config.yml, or a directory holding one) read without\n"
    "                running anything (enjoy runs what a received config.yml holds)"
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


#: The one Python tag rl-zoo3 writes into a run's ``config.yml`` (an ``OrderedDict`` of the hyperparameters).
ZOO_ORDERED_DICT = "tag:yaml.org,2002:python/object/apply:collections.OrderedDict"


class ZooLogLoader(ReqibaSafeLoader):
    """The project's safe loader, reading rl-zoo3's ``OrderedDict`` tag as a plain mapping of its
    ``[key, value]`` pairs; every other Python tag (``!!python/object/apply:os.system``, ...) is refused,
    so nothing a received file names is imported or called (rl-zoo3's ``enjoy`` reads the same file
    with ``yaml.UnsafeLoader``)."""


def _ordered_dict(loader: ZooLogLoader, node: yaml.Node) -> dict[str, Any]:
    if not isinstance(node, yaml.SequenceNode):
        raise yaml.constructor.ConstructorError(None, None, "expected the list of [key, value] pairs", node.start_mark)
    args = loader.construct_sequence(node, deep=True)
    pairs = args[0] if len(args) == 1 and isinstance(args[0], list) else None
    if pairs is None or not all(isinstance(p, list) and len(p) == 2 and isinstance(p[0], str) for p in pairs):
        raise yaml.constructor.ConstructorError(None, None, "expected one list of [key, value] pairs", node.start_mark)
    return {k: v for k, v in pairs}


ZooLogLoader.add_constructor(ZOO_ORDERED_DICT, _ordered_dict)


def read_zoo_config(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The hyperparameters of an rl-zoo3 run's ``config.yml`` (:class:`ZooLogLoader`; at most
    :data:`~reqiba_sb3.common.yaml_loader.MAX_FILE_BYTES`, aliases bounded).

    :raises ReqibaFileError: one line naming the file (a Python tag other than the ``OrderedDict``, invalid YAML).
    """
    where = f"zoo config {path}"
    text = read_bytes(path, MAX_FILE_BYTES, "zoo config").decode("utf-8", errors="replace")
    loader = ZooLogLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            raise ReqibaFileError(f"{where} is empty")
        check_expansion(node)
        data = loader.construct_document(node)
    except (yaml.YAMLError, RecursionError) as err:
        raise ReqibaFileError(f"{where} is refused (nothing in it was run): {cut(str(err), 200)}") from None
    finally:
        loader.dispose()
    if not isinstance(data, dict):
        raise ReqibaFileError(f"{where} must hold a mapping of hyperparameters, got {type(data).__name__}")
    return data


def inspect_run(path: str | os.PathLike[str]) -> int:
    """Print the settings of a zoo run (``config.yml`` or a directory holding one, searched two levels deep)."""
    p = Path(path)
    files = (
        [p] if not p.is_dir() else sorted([*p.glob("config.yml"), *p.glob("*/config.yml"), *p.glob("*/*/config.yml")])
    )
    if not files:
        raise ReqibaFileError(f"{p} holds no config.yml (an rl-zoo3 run directory, e.g. logs/double_dqn/Reqiba-v0_1)")
    read = {file: read_zoo_config(file) for file in files[:20]}  # every file read before anything is printed
    for file, settings in read.items():
        print(f"{file}:")
        for key, value in settings.items():
            print(f"  {key}: {cut(repr(value), 200)}")
    print(
        "read without running anything. Do not run `enjoy` on a run you received: rl-zoo3 loads config.yml "
        "with yaml.UnsafeLoader and the model with SB3's unpickling loader. A reqiba-sb3 model file "
        "(reqiba_sb3.model_files.save_model) is evaluated safely by `reqiba evaluate --model FILE`."
    )
    return 0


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
    if command == "inspect":
        if len(rest) != 1:
            print(USAGE, file=sys.stderr)
            return 2
        try:
            return inspect_run(rest[0])
        except (ReqibaError, OSError) as err:
            print(f"python -m reqiba_sb3.zoo: error: {cut(str(err), 900)}", file=sys.stderr)
            return 2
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
