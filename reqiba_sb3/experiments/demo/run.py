"""``reqiba demo``: the main job, end to end on the default scenario, answering first.

1. A first comparison within about a minute: the small models shipped with the package
   (:mod:`reqiba_sb3.experiments.demo.models`, with their provenance), every baseline and the exact
   optimum on a few held-out episodes (``--first-episodes``, 20 by default); its tables go to
   ``<out-dir>/shipped/`` (``reqiba demo --no-train --first-episodes 100 --out-dir docs/results`` wrote the
   committed ``docs/results/shipped/``).
2. Then it trains every agent of :data:`~reqiba_sb3.experiments.demo.models.DEMO_AGENTS` (REQIBA: frozen
   IPNN + dueling Double DQN, the ``fast`` preset by default, over the paper's candidates and over the
   predicted-SINR candidates, ours: docs/model.md section 11), evaluates them on the same held-out worlds
   against every baseline, the candidate-set bounds of each candidate rule and the exact optimum, prints
   the table, and writes the models, TensorBoard logs, the tables and a plot::

    reqiba demo [--preset fast|paper] [--episodes N] [--eval-episodes 100] [--first-episodes 20]
                [--no-train] [--out-dir results/demo]

An agent added to ``DEMO_AGENTS`` gets a row in both tables (the first one once its shipped model exists).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from reqiba_sb3.baselines import available_baselines
from reqiba_sb3.common.files import atomic_write
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.evaluation import (
    CANDIDATE_BOUNDS,
    CI_NOTE,
    DEFAULT_SEED,
    EvaluationResult,
    ModelScheme,
    baseline_scheme,
    evaluate_schemes,
    make_schemes,
    scheme_label,
)
from reqiba_sb3.evaluation.runner import SchemeSpec
from reqiba_sb3.experiments.demo.models import (
    DEMO_AGENTS,
    REGENERATE_COMMAND,
    DemoAgent,
    provenance_line,
    read_provenance,
    shipped_model_path,
)

if TYPE_CHECKING:  # both import torch: imported when the demo runs
    from reqiba_sb3.evaluation import EvaluationResult, ModelScheme
    from reqiba_sb3.training import TrainResult

#: Held-out episodes of the first comparison (ours: few, so that the first table comes quickly).
FIRST_EPISODES = 20
#: Sub-folder of the output folder that holds the first comparison's tables.
SHIPPED_TABLES = "shipped"


@dataclass(frozen=True)
class DemoSettings:
    """What ``reqiba demo`` runs (checked by the command).

    :param preset: training preset of the agents that have none of their own.
    :param episodes: training episodes (None: the preset's).
    :param eval_episodes: held-out episodes of the final evaluation (>= 1).
    :param first_episodes: held-out episodes of the first comparison of the shipped models (0: none).
    :param no_train: stop after the first comparison.
    :param seed: the training seed.
    :param out_dir: the output folder (writable).
    """

    preset: str = "fast"
    episodes: int | None = None
    eval_episodes: int = 100
    first_episodes: int = FIRST_EPISODES
    no_train: bool = False
    seed: int = 0
    out_dir: Path = Path("results/demo")


def run_demo(settings: DemoSettings) -> int:
    """Run the demo (the module docstring says what it does); 0 when done."""
    out = Path(settings.out_dir)
    start = time.perf_counter()
    first = 1 if settings.first_episodes else 0
    n_steps = first if settings.no_train else first + len(DEMO_AGENTS) + 2
    if first:
        print(
            f"[1/{n_steps}] The models shipped with the package, every baseline and the optimum on "
            f"{settings.first_episodes} held-out episodes"
        )
        print_first_comparison(settings.first_episodes, start, out / SHIPPED_TABLES)
    if settings.no_train:
        return 0

    results = train_agents(DEMO_AGENTS, settings, out, first_step=first + 1, n_steps=n_steps)
    step = first + len(DEMO_AGENTS) + 1
    print(
        f"[{step}/{n_steps}] Evaluating the trained models, every baseline and the optimum on "
        f"{settings.eval_episodes} held-out episodes"
    )

    # The saved files, loaded without running code from them (what `reqiba evaluate --model` plays).
    trained = []
    for agent in DEMO_AGENTS:
        saved = results[agent.name].model_path
        assert saved is not None  # train_agents saves every model
        trained.append((agent, ModelScheme.from_file(saved, agent.title)))
    evaluation = evaluate_agents(trained, _seeds(settings.eval_episodes))
    paths = evaluation.write(out / "evaluation")
    print()
    print(evaluation.to_markdown())
    print(_protocol(evaluation, f"models trained here: preset {settings.preset!r}, seed {settings.seed}"))
    print()

    print(f"[{n_steps}/{n_steps}] Plotting")
    episodes = {agent.title: results[agent.name].episodes for agent in DEMO_AGENTS}
    plot_path = atomic_write(out / "demo.png", lambda tmp: _plot(episodes, evaluation.rows, tmp))
    print(f"Done in {time.perf_counter() - start:.0f} s. Outputs:")
    print(f"  models:       {', '.join(str(r.model_path) for r in results.values())}")
    print(f"  tables:       {paths['summary_md']} (also {paths['summary_csv'].name}, {paths['episodes_csv'].name})")
    print(f"  plot:         {plot_path}")
    print(f"  TensorBoard:  tensorboard --logdir {out / 'tensorboard'}   (Custom Scalars tab: the REQIBA board)")
    return 0


def print_first_comparison(episodes: int, start: float, out_dir: Path | None = None) -> EvaluationResult:
    """Step 1: the shipped models (those that exist), every baseline and the optimum on ``episodes``
    held-out episodes; prints each model's provenance, the table and its protocol, and writes the tables.

    :param episodes: held-out episodes (seeds ``DEFAULT_SEED`` onwards).
    :param start: ``time.perf_counter()`` at the start of the demo (the elapsed time is printed).
    :param out_dir: where the tables go (``reqiba evaluate``'s files, with their provenance); None: nowhere.
    """

    shipped = []
    for agent in DEMO_AGENTS:
        if not shipped_model_path(agent).is_file():
            print(f"      {agent.title}: no shipped model yet ({REGENERATE_COMMAND} --agents {agent.name})")
            continue
        record = read_provenance(agent)
        print(f"      {agent.title}: {provenance_line(record)}")
        shipped.append((agent, ModelScheme.from_file(shipped_model_path(agent), agent.title)))
    evaluation = evaluate_agents(shipped, _seeds(episodes))
    print()
    print(evaluation.to_markdown())
    print(_protocol(evaluation, "shipped models"))
    if out_dir is not None:
        paths = evaluation.write(out_dir)
        print(f"Tables: {paths['summary_md']} (also {paths['summary_csv'].name}, {paths['episodes_csv'].name})")
    print(f"First comparison after {time.perf_counter() - start:.0f} s.")
    print()
    return evaluation


def train_agents(
    agents: Sequence[DemoAgent], settings: DemoSettings, out: Path, *, first_step: int, n_steps: int
) -> dict[str, TrainResult]:
    """Train each agent on its scenario, saved to ``<out>/<name>.zip`` with its TensorBoard logs.

    :return: agent name -> the training result.
    """
    results = {}
    for step, agent in enumerate(agents, start=first_step):
        where = "the default scenario (Table I)" + (f" with {_fields(agent.env)}" if agent.env else "")
        preset = agent.preset or settings.preset
        print(f"[{step}/{n_steps}] Training {agent.title} on {where}, preset {preset!r}, seed {settings.seed}")
        t0 = time.perf_counter()
        results[agent.name] = agent.train(
            settings.preset,
            settings.seed,
            settings.episodes,
            output=out / f"{agent.name}.zip",
            tensorboard_log=out / "tensorboard",
            progress_bar=True,
        )
        seconds = time.perf_counter() - t0
        print(f"      {len(results[agent.name].episodes)} episodes in {seconds:.0f} s -> {out / agent.name}.zip")
    return results


def evaluate_agents(models: Sequence[tuple[DemoAgent, ModelScheme]], seeds: Sequence[int]) -> EvaluationResult:
    """The models, every baseline and the optimum on the same held-out seeds, in one table.

    Every baseline plays the paper's default scenario. A model of another scenario (another candidate
    rule: the same worlds, only the candidates and hence the initial association differ) plays that
    scenario's episodes, beside the candidate-set bounds of its rule (e.g. "Optimum (predicted-SINR
    candidates)"). Rows: the models on the default scenario, each other scenario's models and bounds,
    then the baselines.

    :param models: (agent, its model scheme) pairs.
    :param seeds: the held-out reset seeds.
    """

    base = ReqibaConfig.paper()
    groups: dict[ReqibaConfig, list[ModelScheme]] = {}
    for agent, scheme in models:
        groups.setdefault(agent.config, []).append(scheme)
    own = groups.pop(base, [])
    main = evaluate_schemes(base, [*own, *make_schemes(available_baselines())], seeds, progress=True)
    parts = []
    for config, schemes in groups.items():
        bounds: dict[str, SchemeSpec] = {
            scheme_label(baseline_scheme(n, config.candidate_rule)): s
            for n, s in zip(CANDIDATE_BOUNDS, make_schemes(CANDIDATE_BOUNDS), strict=True)
        }
        named: dict[str, SchemeSpec] = {**{s.label: s for s in schemes}, **bounds}
        parts.append(evaluate_schemes(config, named, seeds, progress=True))
    k = len(own)
    return EvaluationResult(
        base,
        main.seeds,
        (*main.schemes[:k], *(s for p in parts for s in p.schemes), *main.schemes[k:]),
        [*main.records, *(r for p in parts for r in p.records)],
        [*main.rows[:k], *(r for p in parts for r in p.rows), *main.rows[k:]],
        main.optimum,
    )


def _seeds(episodes: int) -> range:

    return range(DEFAULT_SEED, DEFAULT_SEED + episodes)


def _protocol(evaluation: EvaluationResult, models: str) -> str:
    seeds = evaluation.seeds
    return (
        f"held-out: {len(seeds)} episodes (reset seeds {seeds[0]}..{seeds[-1]}, never trained on); {models}; "
        f"ratios of means over the same episodes; {CI_NOTE}"
    )


def _fields(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in values.items())


def _rolling(values: np.ndarray, window: int) -> np.ndarray:
    kernel = np.ones(window) / window
    return np.convolve(values, kernel, mode="valid")


def _plot(episodes: Mapping[str, Sequence[dict[str, float]]], rows: Sequence[dict[str, Any]], path: str) -> None:
    """Training curves (left) and the held-out comparison of every scheme (right)."""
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
    ax2.barh(ypos, [r["normalised_throughput_ratio_of_means"] for r in rows], color="tab:blue")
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
    fig.savefig(path, format="png")
