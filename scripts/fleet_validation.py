"""Validation of the learned fleet modes' settings (never the test seeds): one line of JSON per trained model.

Protocol: 3 UAVs, ``formation_spread_m=50``, formation turns, ``sharing="equal"``, Table I with
``candidate_rule="predicted_sinr"`` at ``--height``; training seeds ``--seeds`` (validation: 100, ...); validation
episodes the worlds of reset seeds 1_000_000 .. 1_000_000 + ``--val`` - 1. Each model is scored as the ratio of its
fleet throughput to ``fleet_optimum``'s (sums over the episodes) and to the independent ``lookahead_planner``'s.
``--lookahead K`` adds the single-UAV look-ahead observation (K predicted rates per slot and the plan values,
docs/lookahead.md) to the learned mode's observation; the worlds (true rates, slots) are the same.

    nice -n 10 python scripts/fleet_validation.py --mode centralised --height 20 --episodes 60 \
        --overrides '{"exploration_decay": 0.95}' --tag decay095 --log docs/results/fleet/validation.jsonl
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time
from typing import Any

from reqiba_sb3.baselines import make_baseline
from reqiba_sb3.common.process import limit_torch_threads
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.fleet import FleetConfig, FleetWorld
from reqiba_sb3.fleet.schemes import FleetOptimum, Independent, score

VALIDATION_SEED0 = 1_000_000
FLEET = FleetConfig(n_uavs=3, formation_spread_m=50.0, turns="formation", sharing="equal")


def _cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def train(mode: str, config: ReqibaConfig, seed: int, episodes: int, overrides: dict[str, Any]) -> Any:
    """A trained scheme of ``mode`` ("centralised" or "shared")."""
    steps = episodes * config.episode_steps * FLEET.n_uavs
    if mode == "centralised":
        from reqiba_sb3.fleet.centralised_policy import make_centralised_model
        from reqiba_sb3.fleet.sequential import CentralisedPolicyScheme

        model = make_centralised_model(config, FLEET, seed=seed, overrides=overrides)
        model.learn(steps)
        return CentralisedPolicyScheme(model)
    from reqiba_sb3.fleet.shared_policy import SharedPolicyScheme, make_shared_model

    model = make_shared_model(config, FLEET, seed=seed, overrides=overrides)
    model.learn(steps)
    return SharedPolicyScheme(model)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mode", choices=["centralised", "shared"], required=True)
    parser.add_argument("--height", type=float, required=True)
    parser.add_argument("--episodes", type=int, required=True, help="training fleet episodes")
    parser.add_argument("--seeds", type=int, nargs="+", default=[100])
    parser.add_argument("--overrides", default="{}", help="DoubleDQN keyword arguments over the fast preset (JSON)")
    parser.add_argument("--lookahead", type=int, default=0)
    parser.add_argument("--val", type=int, default=20, help="validation episodes")
    parser.add_argument("--tag", default="")
    parser.add_argument("--log", required=True, help="JSON-lines file the results are appended to")
    args = parser.parse_args()
    overrides = json.loads(args.overrides)
    with limit_torch_threads(1):
        config = ReqibaConfig(uav_height_m=args.height, candidate_rule="predicted_sinr", lookahead_steps=args.lookahead)
        seeds = range(VALIDATION_SEED0, VALIDATION_SEED0 + args.val)
        worlds = [FleetWorld.from_seed(config, FLEET, s) for s in seeds]
        optimum = sum(FleetOptimum().value(w)[0] for w in worlds)
        planner = Independent(make_baseline("lookahead_planner"))
        independent = sum(score(w, planner.associate(w)).fleet_throughput for w in worlds)
        for seed in args.seeds:
            cpu, wall = _cpu_seconds(), time.perf_counter()
            scheme = train(args.mode, config, seed, args.episodes, overrides)
            total = sum(score(w, scheme.associate(w)).fleet_throughput for w in worlds)
            line = {
                "tag": args.tag,
                "mode": args.mode,
                "height_m": args.height,
                "train_episodes": args.episodes,
                "train_seed": seed,
                "overrides": overrides,
                "lookahead_steps": args.lookahead,
                "validation_episodes": f"{seeds[0]}..{seeds[-1]}",
                "fraction_of_fleet_optimum": round(total / optimum, 4),
                "x_independent_lookahead_planner": round(total / independent, 3),
                "cpu_s": round(_cpu_seconds() - cpu),
                "wall_s": round(time.perf_counter() - wall),
                "loadavg_1min": round(os.getloadavg()[0], 1),
            }
            print(json.dumps(line), flush=True)
            with open(args.log, "a", encoding="utf-8") as log:
                log.write(json.dumps(line) + "\n")


if __name__ == "__main__":
    main()
