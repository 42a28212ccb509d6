"""``reqiba train``: train REQIBA (or an ablation) with Double DQN on ``Reqiba-v0``.

Settings come from an optional YAML/JSON file and then from flags (flags win)::

    reqiba train --config train.yml --env uav_height_m=50 --episodes 300 --seed 1 \\
        --tensorboard-log runs --output models/reqiba_h50.zip

The file may hold ``env`` (ReqibaConfig fields), ``preset``, ``interference``, ``episodes``,
``seed``, ``n_envs``, ``hyperparams`` (DoubleDQN keyword arguments overriding the preset),
``policy_kwargs``, ``tensorboard_log``, ``output``, ``eval_freq``, ``eval_seeds``. The scenario is
the preset's scenario fields (``--preset lookahead`` sets the look-ahead), then the file's ``env``
mapping, then ``--env FIELD=VALUE ...``, then each field's own flag (``--uav-height-m 50``), later
ones winning. Values are read with YAML 1.2 floats (``1e-4`` is a
number, :mod:`reqiba_sb3.common.yaml_loader`).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from reqiba_sb3.algorithms.hyperparams import warn_if_untrained
from reqiba_sb3.callbacks import ReqibaEvalCallback
from reqiba_sb3.cli.args import add_field_arguments, field_values, parse_assignments
from reqiba_sb3.cli.fleet import add_fleet_arguments, run_train
from reqiba_sb3.common.checks import MAX_SEED, check_int
from reqiba_sb3.common.errors import ReqibaFileError, shorten
from reqiba_sb3.common.files import remove_stale_temporaries, writable_dir
from reqiba_sb3.common.yaml_loader import read_mapping_file
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.config.variants import INTERFERENCE_MODES, learned_label
from reqiba_sb3.training.presets import PRESETS, format_duration, preset_scenario
from reqiba_sb3.training.train import plan_training, run_training

FILE_KEYS = (
    "env",
    "preset",
    "interference",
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
#: Old settings-file keys and their new names.
RENAMED_KEYS = {"variant": "interference"}
_MAPPING_KEYS = ("env", "hyperparams", "policy_kwargs")
#: The preset of ``reqiba train`` without ``--preset`` (ours: as good as ``paper`` on held-out episodes at a
#: sixth of its time, docs/training.md); ``--preset paper`` is the paper's Table II.
DEFAULT_PRESET = "fast"


def load_settings_file(path: str | os.PathLike[str] | None) -> dict[str, Any]:
    """Settings from a YAML or JSON file (unknown keys and wrongly typed sections are an error naming the file)."""
    if path is None:
        return {}
    data = read_mapping_file(path, "settings file")
    renamed = sorted(set(data) & set(RENAMED_KEYS))
    if renamed:
        raise ReqibaFileError(
            f"settings file {path}: key(s) {renamed} renamed: use {[RENAMED_KEYS[k] for k in renamed]}"
        )
    unknown = sorted(set(data) - set(FILE_KEYS))
    if unknown:
        raise ReqibaFileError(f"settings file {path}: unknown key(s) {shorten(unknown)}: allowed {list(FILE_KEYS)}")
    for key in _MAPPING_KEYS:
        if data.get(key) is not None and not isinstance(data[key], Mapping):
            raise ReqibaFileError(
                f"settings file {path}: {key!r} must be a mapping (KEY: VALUE lines), not {type(data[key]).__name__}"
            )
    seeds = data.get("eval_seeds")
    if seeds is not None and not (
        isinstance(seeds, list)
        and all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= MAX_SEED for x in seeds)
    ):
        raise ReqibaFileError(
            f"settings file {path}: eval_seeds={shorten(seeds)} is invalid: allowed a list of integers in 0..{MAX_SEED}"
        )
    return data


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", help="YAML/JSON settings file (see the module docstring)")
    parser.add_argument("--env", nargs="*", metavar="FIELD=VALUE", help="ReqibaConfig fields, e.g. uav_height_m=50")
    parser.add_argument(
        "--preset",
        choices=list(PRESETS),
        help="hyperparameter preset, with its scenario fields if any (default fast: ~1.5 min; paper: the paper's "
        "Table II and 2000 episodes, ~25 min)",
    )
    parser.add_argument(
        "--interference",
        choices=list(INTERFERENCE_MODES),
        help="interference input of the learned variant (default: ipnn = REQIBA)",
    )
    parser.add_argument("--episodes", type=int, help="training episodes (default: the preset's)")
    parser.add_argument("--seed", type=int, help="seed of the model and the envs (default: 0)")
    parser.add_argument("--n-envs", type=int, help="parallel envs (default: 1)")
    parser.add_argument(
        "--hyperparams", nargs="*", metavar="NAME=VALUE", help="DoubleDQN overrides, e.g. batch_size=512"
    )
    parser.add_argument("--tensorboard-log", help="TensorBoard directory (default: runs)")
    parser.add_argument("--output", help="model path (default: models/reqiba_<interference>_seed<seed>.zip)")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing model file that the settings file's `output` names (--output always replaces)",
    )
    parser.add_argument("--eval-freq", type=int, help="evaluate the greedy policy every N steps (0: never)")
    parser.add_argument("--no-progress-bar", action="store_true", help="hide the progress bar")
    add_field_arguments(parser.add_argument_group("scenario", "ReqibaConfig fields (override --config and --env)"))
    add_fleet_arguments(parser, learned=True)


def resolve(args: argparse.Namespace) -> dict[str, Any]:
    """Merge the settings file and the flags into the arguments of :func:`train` (plus ``eval_freq``,
    ``eval_seeds`` and ``preset_defaulted``: no preset given, :data:`DEFAULT_PRESET` used)."""
    s = load_settings_file(args.config)
    hyper = dict(s.get("hyperparams") or {})
    hyper.update(parse_assignments(args.hyperparams, "--hyperparams"))
    pick = {k: getattr(args, k) for k in ("preset", "interference", "episodes", "seed", "n_envs", "eval_freq")}
    pick["tensorboard_log"] = args.tensorboard_log
    pick["output"] = args.output
    merged = {k: (v if v is not None else s.get(k)) for k, v in pick.items()}
    preset_name = merged["preset"] or DEFAULT_PRESET
    env = preset_scenario(preset_name)  # a preset may carry scenario fields; everything below overrides them
    env.update(s.get("env") or {})
    env.update(parse_assignments(args.env, "--env"))
    env.update(field_values(args))
    interference = "ipnn" if merged["interference"] is None else merged["interference"]
    seed = 0 if merged["seed"] is None else merged["seed"]
    eval_freq = 0 if merged["eval_freq"] is None else merged["eval_freq"]
    check_int("eval_freq", eval_freq, 0, note="(0: never)")
    if merged["episodes"] is not None:  # a settings file's value may be anything
        check_int("episodes", merged["episodes"], 1)
    for key in ("preset", "interference", "tensorboard_log", "output"):
        if merged[key] is not None and not isinstance(merged[key], str):
            raise ReqibaFileError(
                f"settings file {args.config}: {key}={shorten(merged[key])} is a {type(merged[key]).__name__}: "
                "allowed a string"
            )
    output = merged["output"] or f"models/reqiba_{interference}_seed{seed}.zip"
    if args.output is None and s.get("output") is not None and not getattr(args, "overwrite", False):
        if os.path.lexists(output):  # a received settings file may name any file of yours
            raise ReqibaFileError(
                f"settings file {args.config}: output={shorten(output)} exists: refused (a settings file never "
                "replaces a file): pass --output PATH (or --overwrite) to write there"
            )
    return {
        "config": ReqibaConfig.from_dict(env),
        "preset_name": preset_name,
        "interference": interference,
        "episodes": merged["episodes"],
        "seed": seed,
        "n_envs": 1 if merged["n_envs"] is None else merged["n_envs"],
        "overrides": hyper,
        "policy_kwargs": s.get("policy_kwargs"),
        "tensorboard_log": merged["tensorboard_log"] or "runs",
        "output": output,
        "eval_freq": eval_freq,
        "eval_seeds": s.get("eval_seeds"),
        "preset_defaulted": merged["preset"] is None,
    }


def check_output(path: str | os.PathLike[str]) -> None:
    """Refuse, before training, an output path that could not be written afterwards."""
    out = Path(path)
    if out.is_dir():
        raise IsADirectoryError(f"--output {out} is a directory: give the model file's path, e.g. {out / 'model.zip'}")
    writable_dir(out.parent, f"--output {out}: its directory")


def run(args: argparse.Namespace) -> int:
    if args.fleet is not None:  # a fleet of UAVs (reqiba_sb3.cli.fleet)
        settings = resolve(args)
        if args.output is None:
            settings["output"] = f"models/fleet_{args.fleet_mode}_n{args.fleet}_seed{settings['seed']}.zip"
        return run_train(args, settings)
    settings = resolve(args)
    eval_freq = settings.pop("eval_freq")
    eval_seeds = settings.pop("eval_seeds")
    defaulted = settings.pop("preset_defaulted")
    # Every argument checked once, before anything is printed or built.
    plan = plan_training(
        settings["config"],
        **{k: settings[k] for k in ("preset_name", "interference", "seed", "n_envs", "episodes", "overrides")},
        policy_kwargs=settings["policy_kwargs"],
    )
    check_output(settings["output"])
    model_dir = Path(settings["output"]).parent
    for path in remove_stale_temporaries(model_dir, recursive=False):
        print(f"removed {path}, left by an interrupted run")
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
    label = learned_label(settings["interference"], cfg.candidate_rule)
    name = plan.preset.name
    estimate = format_duration(plan.preset.estimated_seconds(plan.episodes, cfg.episode_steps))
    which = f"{name} preset, the default" if defaulted else f"{name} preset"
    print(f"Training {label} ({which}; {plan.episodes} episodes, seed {plan.seed}) on Reqiba-v0, {where}")
    note = ""
    if defaulted:
        paper = PRESETS["paper"]
        paper_time = format_duration(paper.estimated_seconds(paper.episodes, cfg.episode_steps))
        note = f"; --preset paper (the paper's Table II, {paper.episodes} episodes) takes about {paper_time}"
    print(f"Estimated time: about {estimate} on a 2-core machine (a busy one takes longer){note}", flush=True)
    warn_if_untrained(plan.hyperparams, plan.episodes, cfg.episode_steps, plan.n_envs)
    start = time.perf_counter()
    result = run_training(
        plan,
        tensorboard_log=settings["tensorboard_log"],
        output=settings["output"],
        callbacks=callbacks,
        progress_bar=not args.no_progress_bar,
        tb_log_name=f"reqiba_{settings['interference']}",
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
