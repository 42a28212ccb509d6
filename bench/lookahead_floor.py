"""Where the look-ahead env's CPU time goes, stage by stage, and the floor that sets on its steps/s (prints JSON).

Default config with the look-ahead preset's scenario (``candidate_rule="lookahead"``, ``lookahead_steps=8``),
straight flights, in a process set up as ``reqiba`` commands set theirs up (one BLAS thread). For each of
``--episodes`` worlds (after two warm-up worlds) each cached quantity of the reset is computed on its own, in
the order a reset computes it, and its process CPU time taken; then the env's steps are timed over
``--episodes`` episodes of random actions. Reported (means over the episodes, ms of CPU per episode):

- the stages every rule has (the world, its geometry and exact line of sight, the omni powers, the
  observations), those the predicted-SINR rule adds (the IPNN on every (step, BS) link, the sector windows,
  the predicted interference), and those the look-ahead adds (its points, their geometry, line of sight,
  IPNN and sector sums, the plan values of the candidates);
- the 100 steps of an episode;
- steps per CPU second of the whole episode, and the same without the look-ahead's own stages: what the
  env would run at if the rates at the extrapolated points cost nothing (the floor of any speed-up that
  keeps the rest as it is), and without the predicted-SINR stages too (the paper rule's work).

    python bench/lookahead_floor.py [--episodes 40]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable
from typing import Any, cast

import gymnasium as gym
import numpy as np

import reqiba_sb3  # noqa: F401  (registers Reqiba-v0)
from reqiba_sb3.common.process import set_up_process
from reqiba_sb3.envs import lookahead as la
from reqiba_sb3.envs.observations import EpisodeObservations
from reqiba_sb3.envs.scenario import Scenario
from reqiba_sb3.training.presets import preset_scenario

#: (stage, which rule needs it: "all", "predicted" (predicted-SINR and look-ahead) or "lookahead").
STAGES = (
    ("world", "all"),
    ("geometry", "all"),
    ("line_of_sight", "all"),
    ("omni_power", "all"),
    ("ipnn_of_the_steps", "predicted"),
    ("sector_windows", "predicted"),
    ("predicted_interference", "predicted"),
    ("points", "lookahead"),
    ("points_geometry", "lookahead"),
    ("points_line_of_sight", "lookahead"),
    ("points_ipnn_and_sums", "lookahead"),
    ("plan_values_and_candidates", "lookahead"),
    ("observations", "all"),
)


def cpu(fn: Callable[[], object]) -> float:
    """CPU seconds of one call."""
    start = time.process_time()
    fn()
    return time.process_time() - start


def reset_stages(env: gym.Env, seed: int) -> dict[str, float]:
    """CPU seconds of each stage of the reset of world ``seed`` (the env's own world, built anew)."""
    env.reset(seed=seed)
    world: Scenario = cast(Any, env.unwrapped).scenario
    cfg = world.config
    out: dict[str, float] = {}
    holder: dict[str, object] = {}

    def build() -> None:
        holder["w"] = Scenario(cfg, world.bs_xy, world.grid, world.trajectory, world.headings, world.fading)

    out["world"] = cpu(build)
    sc: Scenario = holder["w"]  # type: ignore[assignment]
    out["geometry"] = cpu(lambda: (sc.horizontal_m, sc.bearing_rad, sc.elevation_rad))
    out["line_of_sight"] = cpu(lambda: sc.los)
    out["omni_power"] = cpu(lambda: sc.omni_power_w)
    out["ipnn_of_the_steps"] = cpu(lambda: sc.predicted_power_w)
    out["sector_windows"] = cpu(lambda: sc._sector_windows)
    out["predicted_interference"] = cpu(lambda: sc.predicted_sinr)
    out["points"] = cpu(lambda: holder.update(p=la.lookahead_points(sc, cfg.lookahead_steps)))
    pts: la.LookaheadPoints = holder["p"]  # type: ignore[assignment]
    ahead = sc.at_points(pts.points)
    out["points_geometry"] = cpu(lambda: (ahead.horizontal_m, ahead.bearing_rad))
    read = np.zeros(pts.points.shape[0], dtype=bool)  # the points a decision reads get a line of sight
    read[pts.index[pts.index >= 0]] = True
    out["points_line_of_sight"] = cpu(lambda: sc.at_points(pts.points[read]).los)
    # point_rates again (its geometry and line of sight included), less the two stages just timed
    whole = cpu(lambda: sc.lookahead_rates())
    out["points_ipnn_and_sums"] = max(whole - out["points_geometry"] - out["points_line_of_sight"], 0.0)
    out["plan_values_and_candidates"] = cpu(lambda: sc.candidate_ids)
    out["observations"] = cpu(lambda: EpisodeObservations.build(sc))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    args = parser.parse_args()
    set_up_process()
    env = gym.make("Reqiba-v0", **preset_scenario("lookahead"))
    for seed in (10_000, 10_001):  # warm-up (imports, caches)
        reset_stages(env, seed)
    stages = [reset_stages(env, seed) for seed in range(args.episodes)]
    mean_ms = {name: 1e3 * float(np.mean([s[name] for s in stages])) for name, _ in STAGES}
    rng = np.random.default_rng(0)
    steps, step_cpu = 0, 0.0
    for seed in range(args.episodes):
        env.reset(seed=seed)
        done = False
        start = time.process_time()
        while not done:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(cast(Any, env.action_space).n)))
            steps += 1
            done = terminated or truncated
        step_cpu += time.process_time() - start
    steps_per_episode = steps / args.episodes
    steps_ms = 1e3 * step_cpu / args.episodes

    def per_cpu_second(kinds: tuple[str, ...]) -> float:
        episode_ms = steps_ms + sum(mean_ms[name] for name, kind in STAGES if kind in kinds)
        return round(1e3 * steps_per_episode / episode_ms, 1)

    print(
        json.dumps(
            {
                "benchmark": "lookahead_floor",
                "config": "default, candidate_rule='lookahead', lookahead_steps=8, straight flights",
                "episodes": args.episodes,
                "reset_stage_cpu_ms_mean": {name: round(ms, 3) for name, ms in mean_ms.items()},
                "stage_kind": dict(STAGES),
                "steps_cpu_ms_per_episode": round(steps_ms, 3),
                "steps_per_cpu_second": {
                    "lookahead_env": per_cpu_second(("all", "predicted", "lookahead")),
                    "without_the_lookahead_stages": per_cpu_second(("all", "predicted")),
                    "without_the_predicted_and_lookahead_stages": per_cpu_second(("all",)),
                },
                "load_average_1min": round(os.getloadavg()[0], 2),
                "python": platform.python_version(),
                "machine": platform.machine(),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
