"""Benchmark of Reqiba-v0: env steps per second and reset time (prints JSON).

Single process, default config, random actions, resets included; median of ``--runs`` runs of
``--episodes`` episodes each, through ``gymnasium.make`` (with its default wrappers), for each
candidate rule (the paper's, ``predicted_sinr`` and ``lookahead``, the latter with
``lookahead_steps=8``, the look-ahead preset's scenario; docs/lookahead.md): steps per second of wall
time and of process CPU time (less sensitive to other processes on a shared machine), and the mean
reset time. Also times one ``rgb_array`` frame and the load of the machine (``os.getloadavg``).

``--as-reqiba-command`` first sets the process up as ``reqiba`` commands do
(:func:`reqiba_sb3.common.process.set_up_process`), when the tree's package has that set-up; the output
says whether it was applied. Without it the process is a plain one, as a script of your own that calls
``gymnasium.make("Reqiba-v0")``. ``--rules`` measures some rules only, ``--lookahead-steps`` sets the
look-ahead rule's horizon (default: the preset's), ``--no-render`` skips the frame timing.

    python bench/env_speed.py [--episodes 20] [--runs 5] [--as-reqiba-command]
        [--rules paper predicted_sinr lookahead] [--lookahead-steps 8] [--no-render]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import gymnasium as gym
import numpy as np

import reqiba_sb3  # registers Reqiba-v0
from reqiba_sb3.config import CANDIDATE_RULES

try:
    from reqiba_sb3.training.presets import preset_scenario
except ImportError:  # a tree from before the look-ahead (bench/compare_trees.py runs older trees): its rules only
    RULE_FIELDS: dict[str, dict[str, object]] = {}
else:
    #: Extra scenario fields per candidate rule: the look-ahead rule needs a horizon (the preset's, K = 8).
    RULE_FIELDS = {"lookahead": preset_scenario("lookahead")}


def run_once(env: gym.Env, episodes: int, seed: int) -> tuple[float, float, float]:
    """Return (steps per wall second, steps per CPU second, mean reset seconds) for ``episodes`` full episodes."""
    rng = np.random.default_rng(seed)
    steps = 0
    reset_time = 0.0
    cpu = time.process_time()
    start = time.perf_counter()
    for ep in range(episodes):
        t0 = time.perf_counter()
        env.reset(seed=seed * 10_000 + ep)
        reset_time += time.perf_counter() - t0
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
            steps += 1
            done = terminated or truncated
    elapsed = time.perf_counter() - start
    cpu = time.process_time() - cpu
    return steps / elapsed, steps / cpu, reset_time / episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--as-reqiba-command", action="store_true")
    parser.add_argument("--rules", nargs="+", choices=CANDIDATE_RULES, default=list(CANDIDATE_RULES))
    parser.add_argument("--lookahead-steps", type=int, default=None, help="the look-ahead rule's K (preset's: 8)")
    parser.add_argument("--no-render", action="store_true", help="skip the rgb_array frame timing")
    args = parser.parse_args()
    rule_fields = {rule: dict(fields) for rule, fields in RULE_FIELDS.items()}
    if args.lookahead_steps is not None:
        rule_fields.setdefault("lookahead", {"candidate_rule": "lookahead"})["lookahead_steps"] = args.lookahead_steps
    setup = "none"
    if args.as_reqiba_command:
        try:
            from reqiba_sb3.common.process import set_up_process
        except ImportError:
            try:  # a tree from before the package's common/ (bench/compare_trees.py runs older trees)
                from reqiba_sb3.process_setup import set_up_process
            except ImportError:
                set_up_process = None
        if set_up_process is None:
            setup = "not in this tree (its reqiba commands have none)"
        else:
            setup = ", ".join(f"{name}: {done}" for name, done in set_up_process().items())

    rules = {}
    for rule in args.rules:
        env = gym.make("Reqiba-v0", **{"candidate_rule": rule, **rule_fields.get(rule, {})})
        run_once(env, 2, seed=999)  # warm-up (imports, caches)
        results = [run_once(env, args.episodes, seed=run) for run in range(args.runs)]
        sps = [r[0] for r in results]
        rules[rule] = {
            **rule_fields.get(rule, {}),
            "steps_per_second_median": round(float(np.median(sps)), 1),
            "steps_per_second_runs": [round(float(x), 1) for x in sps],
            "steps_per_cpu_second_median": round(float(np.median([r[1] for r in results])), 1),
            "reset_ms_median": round(1e3 * float(np.median([r[2] for r in results])), 2),
        }

    frames = []
    if not args.no_render:
        render_env = gym.make("Reqiba-v0", render_mode="rgb_array")
        render_env.reset(seed=0)
        render_env.step(0)
        render_env.render()  # first frame draws the static layer
        for k in range(20):
            render_env.step(k % 10)
            t0 = time.perf_counter()
            render_env.render()
            frames.append(time.perf_counter() - t0)

    print(
        json.dumps(
            {
                "benchmark": "env_speed",
                "config": "default (ReqibaConfig.paper())",
                "episodes_per_run": args.episodes,
                "runs": args.runs,
                "process_setup": setup,
                "candidate_rule": rules,
                "render_rgb_array_ms_median": round(1e3 * float(np.median(frames)), 2) if frames else None,
                "load_average_1min": round(os.getloadavg()[0], 2),
                "package": os.path.dirname(os.path.dirname(os.path.abspath(reqiba_sb3.__file__))),
                "python": platform.python_version(),
                "machine": platform.machine(),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
