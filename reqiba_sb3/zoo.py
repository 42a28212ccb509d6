"""rl-zoo3 entry point that knows :class:`reqiba_sb3.DoubleDQN` (rl-zoo3's ``--algo`` list is closed).

    python -m reqiba_sb3.zoo train --algo double_dqn --env Reqiba-v0 --gym-packages reqiba_sb3 \\
        -conf zoo_configs/double_dqn.yml
    python -m reqiba_sb3.zoo enjoy --algo double_dqn --env Reqiba-v0 --gym-packages reqiba_sb3 \\
        --folder logs --exp-id 1 --no-render -n 500

Every other argument is rl-zoo3's own (``python -m rl_zoo3.train --help``). Torch runs with
``REQIBA_TORCH_THREADS`` threads (default 1: fastest for these small networks); the process is set up
as ``reqiba`` commands set theirs up (:func:`reqiba_sb3.common.process.set_up_process`).
"""

from __future__ import annotations

import os
import sys

#: algorithm name on the rl-zoo3 command line -> "module:class"
ZOO_ALGOS = {"double_dqn": "reqiba_sb3.algorithms:DoubleDQN"}
COMMANDS = ("train", "enjoy")


def register_algorithms() -> None:
    """Add the REQIBA algorithms to rl-zoo3's algorithm table (idempotent)."""
    import importlib

    from rl_zoo3.utils import ALGOS

    for name, target in ZOO_ALGOS.items():
        module, cls = target.split(":")
        ALGOS.setdefault(name, getattr(importlib.import_module(module), cls))


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        print(f"usage: python -m reqiba_sb3.zoo {{{','.join(COMMANDS)}}} [rl-zoo3 arguments]", file=sys.stderr)
        return 2
    command, rest = argv[0], argv[1:]
    from reqiba_sb3.common.process import set_up_process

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
