"""Benchmark of the look-ahead (docs/lookahead.md): what it adds to a reset, and the planner's time per
decision (prints JSON).

Default config (Table I) with the look-ahead preset's scenario (``lookahead_steps=8``,
``candidate_rule="lookahead"``) and straight or turning flights; median over ``--episodes`` episodes of:
the reset of the plain predicted-SINR env, the look-ahead rates of the episode (every BS, every
decision), and ``lookahead_planner`` at K = 10 per decision (its own look-ahead rates included, as
``reqiba evaluate`` runs it on a plain episode). Also the load of the machine, which may be shared.

    python bench/lookahead_speed.py [--episodes 10]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable

import numpy as np

from reqiba_sb3.baselines import Episode, LookaheadPlanner, make_env
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import Scenario
from reqiba_sb3.envs.lookahead import lookahead_points, predicted_rates


def timed(fn: Callable[..., object], *args: object) -> float:
    """Wall seconds of one call."""
    start = time.perf_counter()
    fn(*args)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    out: dict[str, object] = {"benchmark": "lookahead_speed", "episodes": args.episodes}
    for q in (0.0, 0.5):
        cfg = ReqibaConfig(turn_probability=q)
        rng = np.random.default_rng(0)
        worlds = [Scenario.generate(cfg, rng) for _ in range(args.episodes + 1)]
        base = [timed(lambda w: w.predicted_sinr, w) for w in worlds]  # the predicted-SINR reset's heavy part
        rates = [timed(predicted_rates, w, 8) for w in worlds]
        points = [lookahead_points(w, 8).points.shape[0] for w in worlds]
        env = make_env(cfg)
        planner = LookaheadPlanner(horizon=10)
        per_decision = []
        for seed in range(args.episodes + 1):
            ep = Episode.from_seed(cfg, seed, env)
            per_decision.append(timed(planner.associate, ep) / cfg.episode_steps)
        out[f"turn_probability_{q:g}"] = {
            "predicted_sinr_of_a_reset_ms_median": round(1e3 * float(np.median(base[1:])), 1),
            "lookahead_rates_k8_ms_median": round(1e3 * float(np.median(rates[1:])), 1),
            "lookahead_points_k8_median": int(np.median(points)),
            "planner_k10_ms_per_decision_median": round(1e3 * float(np.median(per_decision[1:])), 3),
        }
    out.update(load_average_1min=round(os.getloadavg()[0], 2), python=platform.python_version())
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
