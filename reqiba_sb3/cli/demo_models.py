"""``python -m reqiba_sb3.cli.demo_models [--agents NAME ...] [--episodes N]``: regenerate the models that
``reqiba demo`` ships (:func:`reqiba_sb3.experiments.demo.models.regenerate`; ``make demo-models``)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from reqiba_sb3.experiments.demo.models import DEMO_AGENTS, REGENERATE_COMMAND, SHIPPED_DIR, regenerate


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=REGENERATE_COMMAND, description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, default=SHIPPED_DIR, help=f"default: {SHIPPED_DIR}")
    parser.add_argument("--episodes", type=int, default=None, help="training episodes (default: the preset's)")
    names = [a.name for a in DEMO_AGENTS]
    parser.add_argument("--agents", nargs="+", choices=names, default=names, help="the agents (default: all)")
    args = parser.parse_args(argv)
    regenerate([a for a in DEMO_AGENTS if a.name in args.agents], out_dir=args.out_dir, episodes=args.episodes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
