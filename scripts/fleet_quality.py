"""Quality of the fleet schemes: held-out episodes, 3 UAVs in formation (spread 50 m).

Protocol (every number names it): scenario Table I with ``candidate_rule="predicted_sinr"`` (the paper's
candidate slots cap every policy at ~70% of the all-BS optimum at 100 m, docs/model.md; under them an
independent all-BS planner even exceeds the slot-restricted fleet optimum), at ``--heights`` (m); 3 UAVs,
``formation_spread_m=50``, formation turns, ``sharing="equal"``. Held-out (test) episodes: the worlds of reset
seeds 2_000_000 .. 2_000_000 + episodes - 1 (:meth:`FleetWorld.from_seed`). Learned modes: training seeds
0, 1, 2 (``--train-seeds``), the ``fast`` preset's hyperparameters with ``--train-episodes`` (centralised) and
``--shared-train-episodes`` (shared) fleet episodes
(online worlds drawn by the training env from the model's seed), greedy actions at evaluation. Non-learned
schemes are deterministic (one value, reported as such). Fractions: ratio of means over the episodes per
training seed, then the mean over seeds and a two-level bootstrap 95% CI (reqiba_sb3.fleet.evaluation).

Resumable: every (height, scheme, training seed) result is a JSON file in ``--out``/runs; a finished one is
skipped. The summary goes to ``--out``/quality.json and quality.csv.

    nice -n 10 python scripts/fleet_quality.py --out docs/results/fleet [--episodes 30]
        [--train-episodes 60] [--shared-train-episodes 30]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from reqiba_sb3.baselines import make_baseline
from reqiba_sb3.common.files import write_text_atomic
from reqiba_sb3.common.process import limit_torch_threads
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.fleet import FleetConfig, FleetWorld
from reqiba_sb3.fleet.evaluation import fraction_summary
from reqiba_sb3.fleet.schemes import FleetGreedy, FleetLookaheadPlanner, FleetOptimum, Independent, score

TEST_SEED0 = 2_000_000
FLEET = FleetConfig(n_uavs=3, formation_spread_m=50.0, turns="formation", sharing="equal")


def fixed_schemes() -> dict[str, Any]:
    return {
        "fleet_lookahead_planner": FleetLookaheadPlanner(),
        "fleet_greedy": FleetGreedy(),
        "independent lookahead_planner": Independent(make_baseline("lookahead_planner")),
        "independent optimum": Independent(make_baseline("optimum")),
        "independent ipnn_sinr": Independent(make_baseline("ipnn_sinr")),
    }


def learned_scheme(mode: str, config: ReqibaConfig, seed: int, episodes: int) -> tuple[Any, float]:
    """Train one learned mode; return its scheme and the training time (s)."""
    start = time.perf_counter()
    if mode == "fleet_centralised_reqiba":
        from reqiba_sb3.fleet.centralised_policy import make_centralised_model
        from reqiba_sb3.fleet.sequential import CentralisedPolicyScheme

        model = make_centralised_model(config, FLEET, seed=seed)
        model.learn(episodes * config.episode_steps * FLEET.n_uavs)
        return CentralisedPolicyScheme(model), time.perf_counter() - start
    from reqiba_sb3.fleet.shared_policy import SharedPolicyScheme, make_shared_model

    model = make_shared_model(config, FLEET, seed=seed)
    model.learn(episodes * config.episode_steps * FLEET.n_uavs)
    return SharedPolicyScheme(model), time.perf_counter() - start


def run(args: argparse.Namespace) -> None:
    out = Path(args.out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    seeds = list(range(TEST_SEED0, TEST_SEED0 + args.episodes))
    for height in args.heights:
        config = ReqibaConfig(uav_height_m=height, candidate_rule="predicted_sinr")
        worlds = [FleetWorld.from_seed(config, FLEET, s) for s in seeds]
        path = out / "runs" / f"h{height:g}_optimum.json"
        if not path.exists():
            values = [FleetOptimum().value(w) for w in worlds]
            write_text_atomic(path, json.dumps({"values": [v for v, _ in values], "exact": [e for _, e in values]}))
        jobs: list[tuple[str, int | None]] = [(name, None) for name in fixed_schemes()]
        jobs += [(mode, s) for mode in args.modes for s in args.train_seeds]
        for name, train_seed in jobs:
            tag = name.replace(" ", "_") + ("" if train_seed is None else f"_seed{train_seed}")
            path = out / "runs" / f"h{height:g}_{tag}.json"
            if path.exists():
                continue
            seconds = 0.0
            if train_seed is None:
                scheme = fixed_schemes()[name]
            else:
                budget = args.train_episodes if name == "fleet_centralised_reqiba" else args.shared_train_episodes
                scheme, seconds = learned_scheme(name, config, train_seed, budget)
            totals = [score(w, scheme.associate(w)).to_dict() for w in worlds]
            record = {"scheme": name, "train_seed": train_seed, "train_seconds": seconds, "episodes": totals}
            if train_seed is not None:
                record["train_episodes"] = budget
            write_text_atomic(path, json.dumps(record))
            print(f"h={height:g} {tag} done", flush=True)
    summarise(out, args, seeds)


def summarise(out: Path, args: argparse.Namespace, seeds: list[int]) -> None:
    rows = []
    summary: dict[str, Any] = {
        "protocol": {
            "episodes": f"held-out: reset seeds {seeds[0]}..{seeds[-1]}",
            "scenario": "Table I, candidate_rule=predicted_sinr",
            "fleet": FLEET.to_dict(),
            "learned": {
                "preset": "fast",
                "train_episodes": {
                    "fleet_centralised_reqiba": args.train_episodes,
                    "fleet_shared_reqiba": args.shared_train_episodes,
                },
                "train_seeds": args.train_seeds,
                "protocol": "online worlds from the model's seed; greedy actions at evaluation",
            },
            "metric": "ratio of means over episodes per training seed; mean over seeds; two-level bootstrap CI",
        },
        "heights": {},
    }
    for height in args.heights:
        opt = json.loads((out / "runs" / f"h{height:g}_optimum.json").read_text())
        per_scheme: dict[str, list[list[tuple[float, float]]]] = {}
        for path in sorted((out / "runs").glob(f"h{height:g}_*.json")):
            if path.name == f"h{height:g}_optimum.json":  # the bound itself (not "independent optimum")
                continue
            rec = json.loads(path.read_text())
            pairs = [(e["fleet_throughput"], o) for e, o in zip(rec["episodes"], opt["values"], strict=True)]
            per_scheme.setdefault(rec["scheme"], []).append(pairs)
        ind = per_scheme.get("independent lookahead_planner")
        block = {"optimum_exact_on_all_episodes": all(opt["exact"]), "schemes": {}}
        for name, groups in per_scheme.items():
            frac = fraction_summary(groups)
            vs_ind = None
            if ind is not None:
                ref = [[(s, r) for (s, _), (r, _) in zip(g, ind[0], strict=True)] for g in groups]
                vs_ind = fraction_summary(ref)
            block["schemes"][name] = {"fraction_of_fleet_optimum": frac, "vs_independent_lookahead_planner": vs_ind}
            rows.append(
                {
                    "height_m": height,
                    "scheme": name,
                    "training_seeds": len(groups),
                    "fraction_of_fleet_optimum": round(frac["mean"], 4),
                    "ci95_low": round(frac["ci95"][0], 4),
                    "ci95_high": round(frac["ci95"][1], 4),
                    "x_independent_lookahead_planner": None if vs_ind is None else round(vs_ind["mean"], 3),
                }
            )
        summary["heights"][f"{height:g}"] = block
    write_text_atomic(out / "quality.json", json.dumps(summary, indent=2))
    lines = [",".join(rows[0].keys())] + [",".join("" if v is None else str(v) for v in r.values()) for r in rows]
    write_text_atomic(out / "quality.csv", "\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--train-episodes", type=int, default=60, help="fleet episodes, centralised mode")
    parser.add_argument("--shared-train-episodes", type=int, default=30, help="fleet episodes, shared mode")
    parser.add_argument("--train-seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--heights", type=float, nargs="+", default=[20.0, 100.0])
    parser.add_argument(
        "--modes",
        nargs="+",
        default=["fleet_centralised_reqiba", "fleet_shared_reqiba"],
        choices=["fleet_centralised_reqiba", "fleet_shared_reqiba"],
    )
    args = parser.parse_args()
    with limit_torch_threads(1):
        run(args)


if __name__ == "__main__":
    main()
