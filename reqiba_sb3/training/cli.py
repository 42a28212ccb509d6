"""``reqiba train``: train REQIBA (or an ablation) with Double DQN on ``Reqiba-v0``.

Settings come from an optional YAML/JSON file and then from flags (flags win)::

    reqiba train --config train.yml --env uav_height_m=50 --episodes 300 --seed 1 \\
        --tensorboard-log runs --output models/reqiba_h50.zip

The file may hold ``env`` (ReqibaConfig fields), ``preset``, ``variant``, ``episodes``, ``seed``,
``n_envs``, ``hyperparams`` (DoubleDQN keyword arguments overriding the preset),
``policy_kwargs``, ``tensorboard_log``, ``output``, ``eval_freq``, ``eval_seeds``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from reqiba_sb3.cli_args import parse_assignments
from reqiba_sb3.config import ReqibaConfig

FILE_KEYS = (
    "env",
    "preset",
    "variant",
    "episodes",
    "seed",
    "n_envs",
    "hyperparams",
    "policy_kwargs",
    "tensorboard_log",
    "output",
    "eval_freq",
    "eval_seeds",
)


def load_settings_file(path: str | None) -> dict[str, Any]:
    """Settings from a YAML or JSON file (unknown keys are an error)."""
    if path is None:
        return {}
    text = Path(path).read_text(encoding="utf-8")
    data = json.loads(text) if path.endswith(".json") else yaml.safe_load(text)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"--config {path}: expected a mapping at the top level, got {type(data).__name__}")
    unknown = sorted(set(data) - set(FILE_KEYS))
    if unknown:
        raise ValueError(f"--config {path}: unknown key(s) {unknown}: allowed {list(FILE_KEYS)}")
    return data


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", help="YAML/JSON settings file (see the module docstring)")
    parser.add_argument("--env", nargs="*", metavar="FIELD=VALUE", help="ReqibaConfig fields, e.g. uav_height_m=50")
    parser.add_argument("--preset", choices=["paper", "fast"], help="hyperparameter preset (default: paper)")
    parser.add_argument("--variant", choices=["ipnn", "none", "raw"], help="interference input (default: ipnn)")
    parser.add_argument("--episodes", type=int, help="training episodes (default: the preset's)")
    parser.add_argument("--seed", type=int, help="seed of the model and the envs (default: 0)")
    parser.add_argument("--n-envs", type=int, help="parallel envs (default: 1)")
    parser.add_argument(
        "--hyperparams", nargs="*", metavar="NAME=VALUE", help="DoubleDQN overrides, e.g. batch_size=512"
    )
    parser.add_argument("--tensorboard-log", help="TensorBoard directory (default: runs)")
    parser.add_argument("--output", help="model path (default: models/reqiba_<variant>_seed<seed>.zip)")
    parser.add_argument("--eval-freq", type=int, help="evaluate the greedy policy every N steps (0: never)")
    parser.add_argument("--no-progress-bar", action="store_true", help="hide the progress bar")


def resolve(args: argparse.Namespace) -> dict[str, Any]:
    """Merge the settings file and the flags into the arguments of :func:`train`."""
    s = load_settings_file(args.config)
    env = dict(s.get("env") or {})
    env.update(parse_assignments(args.env, "--env"))
    hyper = dict(s.get("hyperparams") or {})
    hyper.update(parse_assignments(args.hyperparams, "--hyperparams"))
    pick = {k: getattr(args, k) for k in ("preset", "variant", "episodes", "seed", "n_envs", "eval_freq")}
    pick["tensorboard_log"] = args.tensorboard_log
    pick["output"] = args.output
    merged = {k: (v if v is not None else s.get(k)) for k, v in pick.items()}
    variant = merged["variant"] or "ipnn"
    seed = 0 if merged["seed"] is None else merged["seed"]
    return {
        "config": ReqibaConfig.from_dict(env),
        "preset_name": merged["preset"] or "paper",
        "variant": variant,
        "episodes": merged["episodes"],
        "seed": seed,
        "n_envs": merged["n_envs"] or 1,
        "overrides": hyper,
        "policy_kwargs": s.get("policy_kwargs"),
        "tensorboard_log": merged["tensorboard_log"] or "runs",
        "output": merged["output"] or f"models/reqiba_{variant}_seed{seed}.zip",
        "eval_freq": merged["eval_freq"] or 0,
        "eval_seeds": s.get("eval_seeds"),
    }


def run(args: argparse.Namespace) -> int:
    from reqiba_sb3.callbacks import ReqibaEvalCallback
    from reqiba_sb3.training.train import VARIANT_LABELS, train

    settings = resolve(args)
    eval_freq = settings.pop("eval_freq")
    eval_seeds = settings.pop("eval_seeds")
    callbacks = []
    if eval_freq > 0:
        kwargs = {"eval_seeds": eval_seeds} if eval_seeds else {}
        out_dir = Path(settings["output"]).with_suffix("")
        callbacks.append(
            ReqibaEvalCallback(
                eval_freq=eval_freq,
                env_kwargs=settings["config"].to_dict(),
                best_model_save_path=str(out_dir.parent / f"{out_dir.name}_best"),
                **kwargs,
            )
        )
    cfg: ReqibaConfig = settings["config"]
    defaults = ReqibaConfig.paper().to_dict()
    changed = {k: v for k, v in cfg.to_dict().items() if v != defaults[k]}
    where = f"paper defaults except {changed}" if changed else "paper defaults (Table I)"
    print(
        f"Training {VARIANT_LABELS[settings['variant']]} ({settings['preset_name']} preset, seed {settings['seed']}) "
        f"on Reqiba-v0, {where}"
    )
    start = time.perf_counter()
    result = train(
        **settings,
        callbacks=callbacks,
        progress_bar=not args.no_progress_bar,
        tb_log_name=f"reqiba_{settings['variant']}",
    )
    elapsed = time.perf_counter() - start
    episodes = result.episodes
    last = episodes[-min(len(episodes), 100) :]
    thr = np.mean([e["throughput"] for e in last])
    closest = np.mean([e["closest_throughput"] for e in last])
    ho = np.mean([e["handover_rate_per_min"] for e in last])
    print(
        f"{len(episodes)} episodes in {elapsed:.0f} s; last {len(last)} episodes: throughput {thr:.1f} "
        f"(closest BS {closest:.1f}, ratio {thr / closest:.3f}), {ho:.1f} handovers/min"
    )
    print(f"model: {result.model_path}")
    print(f"TensorBoard: tensorboard --logdir {settings['tensorboard_log']}")
    return 0
