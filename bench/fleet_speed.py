"""Benchmark of the fleet env: fleet steps per second for N = 1, 3, 6 beside Reqiba-v0's steps per second.

A fleet step decides every UAV once; the target is that one fleet step costs at most N single-UAV
steps. Single process, random actions, resets included (the world and every UAV's episode arrays are built at
reset), paper candidate rule and ``predicted_sinr``; median of ``--runs`` runs of ``--episodes`` episodes, wall
and process-CPU time, plus the machine's load (``os.getloadavg``). Prints JSON.

    python bench/fleet_speed.py [--episodes 10] [--runs 3] [--sizes 1 3 6]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from typing import Any

import numpy as np

from reqiba_sb3.envs import ReqibaEnv
from reqiba_sb3.fleet import parallel_env


def _time(run: Any, episodes: int) -> tuple[float, float, int]:
    cpu = time.process_time()
    start = time.perf_counter()
    steps = run(episodes)
    return time.perf_counter() - start, time.process_time() - cpu, steps


def single_run(fields: dict[str, Any], seed: int) -> Any:
    env = ReqibaEnv(**fields)
    rng = np.random.default_rng(seed)

    def run(episodes: int) -> int:
        steps = 0
        for ep in range(episodes):
            env.reset(seed=seed * 10_000 + ep)
            done = False
            while not done:
                _, _, done, _, _ = env.step(int(rng.integers(env.action_space.n)))
                steps += 1
        return steps

    return run


def fleet_run(n: int, fields: dict[str, Any], seed: int) -> Any:
    env = parallel_env(n, **fields)
    rng = np.random.default_rng(seed)
    zeta = env.config.n_candidates

    def run(episodes: int) -> int:
        steps = 0
        for ep in range(episodes):
            env.reset(seed=seed * 10_000 + ep)
            while env.agents:
                env.step({a: int(rng.integers(zeta)) for a in env.agents})
                steps += 1
        return steps

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 3, 6])
    args = parser.parse_args()
    out: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "load_before": os.getloadavg()},
        "episodes": args.episodes,
        "runs": args.runs,
        "rules": {},
    }
    for rule in ("paper", "predicted_sinr"):
        fields = {"candidate_rule": rule}
        row: dict[str, Any] = {}
        timings = [_time(single_run(fields, r), args.episodes) for r in range(args.runs)]
        single = float(np.median([s / w for w, _, s in timings]))
        single_cpu = float(np.median([s / c for _, c, s in timings]))
        row["single_uav_steps_per_s"] = round(single, 1)
        row["single_uav_steps_per_cpu_s"] = round(single_cpu, 1)
        for n in args.sizes:
            timings = [_time(fleet_run(n, fields, r), args.episodes) for r in range(args.runs)]
            fleet = float(np.median([s / w for w, _, s in timings]))
            fleet_cpu = float(np.median([s / c for _, c, s in timings]))
            row[f"fleet_{n}"] = {
                "fleet_steps_per_s": round(fleet, 1),
                "fleet_steps_per_cpu_s": round(fleet_cpu, 1),
                # <= 1 meets the target: a fleet step costs at most N single-UAV steps (CPU time)
                "cost_in_n_single_steps": round(single_cpu / (n * fleet_cpu), 3),
            }
        out["rules"][rule] = row
    out["machine"]["load_after"] = os.getloadavg()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
