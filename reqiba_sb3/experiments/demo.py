"""``reqiba demo``: the main job, end to end on the default scenario.

Trains REQIBA (frozen IPNN + dueling Double DQN, the ``fast`` preset by default) twice: over the
paper's candidates and over the predicted-SINR candidates (ours; docs/model.md §11); evaluates both on
the same held-out worlds against every baseline, the candidate-set bounds of both rules and the exact
optimum; prints the table, and writes the models, TensorBoard logs, the tables and a plot::

    reqiba demo [--preset fast|paper] [--episodes N] [--eval-episodes 100] [--out-dir results/demo]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from reqiba_sb3.checks import check_int
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.files import atomic_write, writable_dir
from reqiba_sb3.training.presets import PRESETS
from reqiba_sb3.variants import learned_label

if TYPE_CHECKING:  # both import torch: imported when the demo runs
    from reqiba_sb3.evaluation import EvaluationResult
    from reqiba_sb3.training import TrainResult

REQIBA_LABEL = learned_label("ipnn")
PREDICTED = "predicted_sinr"
REQIBA_PREDICTED_LABEL = learned_label("ipnn", PREDICTED)
#: Schemes scored again on the predicted-SINR config's episodes: its candidate-set bounds.
PREDICTED_BOUNDS = ("genie_greedy", "optimum_candidates")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=list(PRESETS), default="fast", help="training preset (default: fast)")
    parser.add_argument("--episodes", type=int, help="training episodes (default: the preset's)")
    parser.add_argument("--eval-episodes", type=int, default=100, help="held-out evaluation episodes (default: 100)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    parser.add_argument("--out-dir", default="results/demo", help="output folder (default: results/demo)")


def run(args: argparse.Namespace) -> int:
    check_int("--eval-episodes", args.eval_episodes, 1)
    check_int("--episodes", args.episodes, 1, allow_none=True, note="(or leave it out: the preset's)")
    out = Path(args.out_dir)
    writable_dir(out, "--out-dir")
    config = ReqibaConfig.paper()
    predicted = config.replace(candidate_rule=PREDICTED)
    start = time.perf_counter()
    results = train_both(config, predicted, args, out)
    print(f"[3/4] Evaluating both, every baseline and the optimum on {args.eval_episodes} held-out episodes")
    evaluation = evaluate_both(config, predicted, results, args.eval_episodes)
    paths = evaluation.write(out / "evaluation")
    print()
    print(evaluation.to_markdown())
    print()

    print("[4/4] Plotting")
    episodes = {
        REQIBA_LABEL: results["reqiba"].episodes,
        REQIBA_PREDICTED_LABEL: results["reqiba_predicted_sinr"].episodes,
    }
    plot_path = atomic_write(out / "demo.png", lambda tmp: _plot(episodes, evaluation.rows, tmp))
    print(f"Done in {time.perf_counter() - start:.0f} s. Outputs:")
    print(f"  models:       {results['reqiba'].model_path}, {results['reqiba_predicted_sinr'].model_path}")
    print(f"  tables:       {paths['summary_md']} (also {paths['summary_csv'].name}, {paths['episodes_csv'].name})")
    print(f"  plot:         {plot_path}")
    print(f"  TensorBoard:  tensorboard --logdir {out / 'tensorboard'}   (Custom Scalars tab: the REQIBA board)")
    return 0


def train_both(
    config: ReqibaConfig, predicted: ReqibaConfig, args: argparse.Namespace, out: Path
) -> dict[str, TrainResult]:
    """Steps 1-2: REQIBA over the paper's candidates (``config``) and over the predicted-SINR ones
    (``predicted``), each saved to ``<out>/<name>.zip`` with its TensorBoard logs.

    :return: ``"reqiba"`` and ``"reqiba_predicted_sinr"`` -> the training result.
    """
    from reqiba_sb3.training import train

    results = {}
    for step, (cfg, label, name) in enumerate(
        ((config, REQIBA_LABEL, "reqiba"), (predicted, REQIBA_PREDICTED_LABEL, "reqiba_predicted_sinr")), start=1
    ):
        print(
            f"[{step}/4] Training {label} on the default scenario (Table I), preset {args.preset!r}, seed {args.seed}"
        )
        t0 = time.perf_counter()
        results[name] = train(
            cfg,
            episodes=args.episodes,
            preset_name=args.preset,
            seed=args.seed,
            tensorboard_log=out / "tensorboard",
            tb_log_name=name,
            output=out / f"{name}.zip",
            progress_bar=True,
        )
        print(f"      {len(results[name].episodes)} episodes in {time.perf_counter() - t0:.0f} s -> {out / name}.zip")
    return results


def evaluate_both(
    config: ReqibaConfig, predicted: ReqibaConfig, results: Mapping[str, TrainResult], eval_episodes: int
) -> EvaluationResult:
    """Step 3: both saved models, every baseline and the optimum on the same held-out seeds
    (``DEFAULT_SEED`` onwards), in one table: REQIBA, the predicted-SINR rows, then the baselines.

    :param results: :func:`train_both`'s results.
    :param eval_episodes: held-out episodes.
    """
    from reqiba_sb3.baselines import BASELINES
    from reqiba_sb3.evaluation import (
        DEFAULT_SEED,
        EvaluationResult,
        ModelScheme,
        baseline_scheme,
        evaluate_schemes,
        make_schemes,
        scheme_label,
    )

    seeds = range(DEFAULT_SEED, DEFAULT_SEED + eval_episodes)
    baselines = [name for name in BASELINES if name != "optimum"] + ["optimum"]
    # The saved files, loaded without running code from them (what `reqiba evaluate --model` plays).
    models = {
        name: ModelScheme.from_file(r.model_path, label)
        for (name, r), label in zip(results.items(), (REQIBA_LABEL, REQIBA_PREDICTED_LABEL), strict=True)
    }
    paper_eval = evaluate_schemes(config, [models["reqiba"], *make_schemes(baselines)], seeds, progress=True)
    # The same worlds with the predicted-SINR candidates (only the candidates, hence the initial
    # association, differ): REQIBA over them and that rule's candidate-set bounds.
    bounds = {
        scheme_label(baseline_scheme(n, PREDICTED)): s
        for n, s in zip(PREDICTED_BOUNDS, make_schemes(PREDICTED_BOUNDS), strict=True)
    }
    predicted_eval = evaluate_schemes(
        predicted,
        {REQIBA_PREDICTED_LABEL: models["reqiba_predicted_sinr"], **bounds},
        seeds,
        progress=True,
    )
    return EvaluationResult(
        config,
        paper_eval.seeds,
        (*paper_eval.schemes[:1], *predicted_eval.schemes, *paper_eval.schemes[1:]),
        [*paper_eval.records, *predicted_eval.records],
        [*paper_eval.rows[:1], *predicted_eval.rows, *paper_eval.rows[1:]],
    )


def _rolling(values: np.ndarray, window: int) -> np.ndarray:
    kernel = np.ones(window) / window
    return np.convolve(values, kernel, mode="valid")


def _plot(episodes: Mapping[str, Sequence[dict[str, float]]], rows: Sequence[dict[str, Any]], path: str) -> None:
    """Training curves (left) and the held-out comparison of every scheme (right)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 5.5), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2, ax3 = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.3, 1, 0.7]})
    first = next(iter(episodes.values()))
    window = max(1, min(50, len(first) // 5))
    for label, eps in episodes.items():
        thr = np.array([e["throughput"] for e in eps])
        ax1.plot(np.arange(window, len(eps) + 1), _rolling(thr, window), label=label)
    closest = np.array([e["closest_throughput"] for e in first])
    ax1.plot(np.arange(window, len(first) + 1), _rolling(closest, window), label="closest BS, same episodes")
    ax1.set_xlabel("episode")
    ax1.set_ylabel(f"episode throughput (bit/s/Hz), mean of {window}")
    ax1.legend(loc="lower right", fontsize=8)
    ax1.set_title("Training (online, exploring)")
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
