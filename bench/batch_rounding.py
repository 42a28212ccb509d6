"""How much a decision's observed values change when the same world is computed in another batch (prints JSON).

A drawn world and the same world cut right after step t (its first t + 1 steps, same BSs, buildings, path and
headings) give every observed quantity of steps 0..t from the same inputs; only the batches they are computed
in differ (the float32 IPNN and the sector sums round by batch). Printed: the largest relative difference of
the omni SINR, the predicted SINR and the k = 0 look-ahead rate, and whether the candidates of every step
0..t are the same, under the predicted-SINR rule (the look-ahead rule's candidates depend on the episode's
end by design: rates past it are 0).

    python bench/batch_rounding.py [--worlds 3] [--cuts 9 37 60]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs.scenario import Scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--worlds", type=int, default=3)
    parser.add_argument("--cuts", type=int, nargs="+", default=[9, 37, 60], help="last step t kept (t >= 8)")
    args = parser.parse_args()
    cfg = ReqibaConfig(candidate_rule="predicted_sinr", lookahead_steps=8, turn_probability=0.5)
    worst = {"omni_sinr": 0.0, "predicted_sinr": 0.0, "lookahead_rate_k0": 0.0}
    same_candidates = True
    for seed in range(args.worlds):
        sc = Scenario.generate(cfg, np.random.default_rng(seed))
        full = {
            "omni_sinr": sc.omni_sinr,
            "predicted_sinr": sc.predicted_sinr,
            "lookahead_rate_k0": sc.lookahead_rates()[:, 0],
        }
        for t in args.cuts:
            cut = Scenario(
                cfg.replace(episode_steps=t + 1), sc.bs_xy, sc.grid, sc.trajectory[: t + 1], sc.headings[: t + 1]
            )
            part = {
                "omni_sinr": cut.omni_sinr,
                "predicted_sinr": cut.predicted_sinr,
                "lookahead_rate_k0": cut.lookahead_rates()[:, 0],
            }
            for key, value in full.items():
                a, b = value[: t + 1], part[key]
                rel = np.abs(a - b) / np.maximum(np.abs(a), np.finfo(np.float64).tiny)
                worst[key] = max(worst[key], float(rel.max()))
            same_candidates &= bool(np.array_equal(sc.candidate_ids[: t + 1], cut.candidate_ids))
    out = {
        "worlds": args.worlds,
        "cuts": args.cuts,
        "max_relative_difference": worst,
        "same_candidates": same_candidates,
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
