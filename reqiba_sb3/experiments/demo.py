"""``reqiba demo``: the main job, end to end on the default scenario.

Trains REQIBA (frozen IPNN + dueling Double DQN, the ``fast`` preset by default: ~5 minutes here),
evaluates it on held-out episodes against every baseline and the exact optimum, prints the table,
and writes the model, TensorBoard logs, the tables and a plot::

    reqiba demo [--preset fast|paper] [--episodes N] [--eval-episodes 100] [--out-dir results/demo]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.files import atomic_write

REQIBA_LABEL = "REQIBA (IPNN+DDQN)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=["fast", "paper"], default="fast", help="training preset (default: fast)")
    parser.add_argument("--episodes", type=int, help="training episodes (default: the preset's)")
    parser.add_argument("--eval-episodes", type=int, default=100, help="held-out evaluation episodes (default: 100)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    parser.add_argument("--out-dir", default="results/demo", help="output folder (default: results/demo)")


def run(args: argparse.Namespace) -> int:
    from reqiba_sb3.baselines import BASELINES
    from reqiba_sb3.evaluation import DEFAULT_SEED, ModelScheme, evaluate_schemes
    from reqiba_sb3.training import train

    if args.eval_episodes < 1:
        raise ValueError(f"--eval-episodes={args.eval_episodes} is invalid: allowed >= 1")
    out = Path(args.out_dir)
    config = ReqibaConfig.paper()
    print(f"[1/3] Training REQIBA on the default scenario (Table I), preset {args.preset!r}, seed {args.seed}")
    start = time.perf_counter()
    result = train(
        config,
        episodes=args.episodes,
        preset_name=args.preset,
        seed=args.seed,
        tensorboard_log=out / "tensorboard",
        tb_log_name="reqiba",
        output=out / "reqiba.zip",
        progress_bar=True,
    )
    train_s = time.perf_counter() - start
    print(f"      {len(result.episodes)} episodes in {train_s:.0f} s -> {result.model_path}")

    print(f"[2/3] Evaluating REQIBA, every baseline and the optimum on {args.eval_episodes} held-out episodes")
    # The saved file, loaded without running code from it (what `reqiba evaluate --model` plays).
    schemes: dict[str, Any] = {REQIBA_LABEL: ModelScheme.from_file(result.model_path, REQIBA_LABEL)}
    schemes.update({name: name for name in BASELINES if name != "optimum"})
    schemes["optimum"] = "optimum"
    seeds = range(DEFAULT_SEED, DEFAULT_SEED + args.eval_episodes)
    evaluation = evaluate_schemes(config, schemes, seeds, progress=True)
    paths = evaluation.write(out / "evaluation")
    print()
    print(evaluation.to_markdown())
    print()

    print("[3/3] Plotting")
    plot_path = atomic_write(out / "demo.png", lambda tmp: _plot(result.episodes, evaluation.rows, tmp))
    print(f"Done in {time.perf_counter() - start:.0f} s. Outputs:")
    print(f"  model:        {result.model_path}")
    print(f"  tables:       {paths['summary_md']} (also {paths['summary_csv'].name}, {paths['episodes_csv'].name})")
    print(f"  plot:         {plot_path}")
    print(f"  TensorBoard:  tensorboard --logdir {out / 'tensorboard'}   (Custom Scalars tab: the REQIBA board)")
    return 0


def _rolling(values: np.ndarray, window: int) -> np.ndarray:
    kernel = np.ones(window) / window
    return np.convolve(values, kernel, mode="valid")


def _plot(episodes: Sequence[dict[str, float]], rows: Sequence[dict[str, Any]], path: str) -> None:
    """Training curve (left) and the held-out comparison of every scheme (right)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 4.5), dpi=110)
    FigureCanvasAgg(fig)
    ax1, ax2, ax3 = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.2, 1, 1]})
    thr = np.array([e["throughput"] for e in episodes])
    closest = np.array([e["closest_throughput"] for e in episodes])
    window = max(1, min(50, len(episodes) // 5))
    x = np.arange(window, len(episodes) + 1)
    ax1.plot(x, _rolling(thr, window), label="REQIBA (training, online)")
    ax1.plot(x, _rolling(closest, window), label="closest BS, same episodes")
    ax1.set_xlabel("episode")
    ax1.set_ylabel(f"episode throughput (bit/s/Hz), mean of {window}")
    ax1.legend(loc="lower right")
    ax1.set_title("Training")
    labels = [str(r["scheme"]) for r in rows]
    ypos = np.arange(len(labels))
    ax2.barh(ypos, [r["throughput_ratio_of_means"] for r in rows], color="tab:blue")
    ax2.axvline(1.0, color="black", lw=0.8)
    ax2.set_yticks(ypos, labels)
    ax2.invert_yaxis()
    ax2.set_xlabel("throughput / closest BS (ratio of means)")
    ax2.set_title("Held-out episodes")
    ax3.barh(ypos, [r["handover_rate_per_min_mean"] for r in rows], color="tab:orange")
    ax3.set_yticks(ypos, [])
    ax3.invert_yaxis()
    ax3.set_xlabel("handovers per minute")
    ax3.set_title("Handover rate")
    fig.tight_layout()
    fig.savefig(path, format="png")
