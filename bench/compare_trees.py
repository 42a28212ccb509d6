"""Two source trees of reqiba-sb3 side by side on the same machine, in alternating rounds (prints JSON).

For each round and each tree (``--trees A B``, e.g. a pristine checkout of the base commit and this
one), in turn:

- ``train``: ``reqiba train --preset P --episodes E --candidate-rule R --seed S`` as a subprocess
  (model and TensorBoard files in a temporary directory), for each preset and rule: the wall time
  of the whole command (imports, model, training, save) and its CPU time (user + system, from
  ``getrusage`` of the child);
- ``env``: ``bench/env_speed.py --as-reqiba-command`` (of this tree) run against the tree's package:
  env steps per second, resets included, for each rule of ``--env-rules``, in a process set up as that
  tree's ``reqiba`` commands set theirs up (a tree without that set-up runs as it is); with
  ``--env-setup plain``, in a plain process (a script of your own that makes the env), and with
  ``--lookahead-steps K`` the look-ahead rule at horizon K (default: its preset's, 8).

Each tree runs with ``PYTHONPATH=<tree>``. The order of the trees alternates between rounds, so that
drift of a shared machine's load hits both alike. Reported: every run (with the 1-minute load
average before it), per tree the median over rounds, and the median over rounds of the per-round
ratio first tree / second tree (for times; second / first for steps per second), i.e. the speed-up
of the second tree.

    python bench/compare_trees.py --trees /path/base /path/new [--rounds 2] [--what train env]
        [--presets fast] [--episodes fast=500 paper=60] [--rules paper predicted_sinr] [--seed 0]
        [--env-rules paper predicted_sinr lookahead] [--env-setup reqiba|plain] [--lookahead-steps 8]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent


def child_cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run(tree: str, argv: list[str], cwd: str) -> tuple[float, float, str]:
    """(wall seconds, CPU seconds, stdout) of ``python argv`` with the tree's package first on the path."""
    env = {**os.environ, "PYTHONPATH": tree}
    cpu = child_cpu_seconds()
    start = time.perf_counter()
    done = subprocess.run([sys.executable, *argv], cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode:
        raise RuntimeError(f"{argv} under {tree} failed:\n{done.stderr[-2000:]}")
    return wall, child_cpu_seconds() - cpu, done.stdout


def train_run(tree: str, preset: str, episodes: int, rule: str, seed: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        argv = ["-m", "reqiba_sb3.cli.main", "train", "--preset", preset, "--episodes", str(episodes)]
        argv += ["--candidate-rule", rule, "--seed", str(seed), "--no-progress-bar"]
        argv += ["--output", str(Path(tmp) / "model.zip"), "--tensorboard-log", str(Path(tmp) / "tb")]
        load = os.getloadavg()[0]
        wall, cpu, _ = run(tree, argv, tmp)
    return {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2), "load_1min_before": round(load, 2)}


def env_run(
    tree: str, episodes: int, runs: int, rules: list[str], setup: str, lookahead_steps: int | None
) -> dict[str, Any]:
    load = os.getloadavg()[0]
    argv = [str(HERE / "env_speed.py"), "--episodes", str(episodes), "--runs", str(runs), "--no-render"]
    argv += ["--rules", *rules] + (["--as-reqiba-command"] if setup == "reqiba" else [])
    if lookahead_steps is not None:
        argv += ["--lookahead-steps", str(lookahead_steps)]
    _, _, out = run(tree, argv, str(HERE))
    result = json.loads(out)
    rules = {rule: r["steps_per_second_median"] for rule, r in result["candidate_rule"].items()}
    cpu = {rule: r["steps_per_cpu_second_median"] for rule, r in result["candidate_rule"].items()}
    return {"steps_per_second": rules, "steps_per_cpu_second": cpu, "load_1min_before": round(load, 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", nargs=2, required=True, metavar=("FIRST", "SECOND"))
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--what", nargs="+", choices=["train", "env"], default=["train", "env"])
    parser.add_argument("--presets", nargs="+", default=["fast"])
    parser.add_argument("--episodes", nargs="+", default=["fast=500", "paper=60"], metavar="PRESET=N")
    parser.add_argument("--rules", nargs="+", default=["paper", "predicted_sinr"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env-episodes", type=int, default=20)
    parser.add_argument("--env-runs", type=int, default=5)
    parser.add_argument("--env-rules", nargs="+", default=["paper", "predicted_sinr", "lookahead"])
    parser.add_argument("--env-setup", choices=["reqiba", "plain"], default="reqiba")
    parser.add_argument("--lookahead-steps", type=int, default=None)
    args = parser.parse_args()
    episodes = {k: int(v) for k, v in (item.split("=") for item in args.episodes)}
    trees = [str(Path(t).resolve()) for t in args.trees]
    runs: list[dict[str, Any]] = []
    for round_index in range(args.rounds):
        order = trees if round_index % 2 == 0 else trees[::-1]
        if "train" in args.what:
            for preset in args.presets:
                for rule in args.rules:
                    for tree in order:
                        row = train_run(tree, preset, episodes[preset], rule, args.seed)
                        runs.append({"round": round_index, "tree": tree, "what": f"train {preset} {rule}", **row})
                        print(json.dumps(runs[-1]), file=sys.stderr, flush=True)
        if "env" in args.what:
            for tree in order:
                row = env_run(
                    tree, args.env_episodes, args.env_runs, args.env_rules, args.env_setup, args.lookahead_steps
                )
                runs.append({"round": round_index, "tree": tree, "what": "env", **row})
                print(json.dumps(runs[-1]), file=sys.stderr, flush=True)
    summary: dict[str, Any] = {}
    for what in sorted({r["what"] for r in runs}):
        rows = [r for r in runs if r["what"] == what]
        by_tree = {t: [r for r in rows if r["tree"] == t] for t in trees}
        if what == "env":
            for rule in args.env_rules:
                for key in ("steps_per_second", "steps_per_cpu_second"):
                    values = {t: [r[key][rule] for r in by_tree[t]] for t in trees}
                    ratios = np.array(values[trees[1]]) / np.array(values[trees[0]])
                    summary[f"env {key} {rule}"] = {
                        **{t: float(np.median(v)) for t, v in values.items()},
                        "speedup_median": round(float(np.median(ratios)), 3),
                    }
        else:
            for key in ("wall_s", "cpu_s"):
                values = {t: [r[key] for r in by_tree[t]] for t in trees}
                ratios = np.array(values[trees[0]]) / np.array(values[trees[1]])
                summary[f"{what} {key}"] = {
                    **{t: float(np.median(v)) for t, v in values.items()},
                    "speedup_median": round(float(np.median(ratios)), 3),
                }
    print(
        json.dumps(
            {
                "benchmark": "compare_trees",
                "trees": trees,
                "rounds": args.rounds,
                "episodes": episodes,
                "seed": args.seed,
                "env_setup": args.env_setup,
                "summary": summary,
                "runs": runs,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
