"""The look-ahead's design choices measured on the VALIDATION episodes (reset seeds 1_000_000..1_000_029, Table I;
docs/lookahead.md): fraction of the exact optimum (all BSs) of

- ``cand_<rule>``: the exact optimum over the candidate sets of each rule (K = 8 for the look-ahead rule);
- ``planner_K<k>``: the look-ahead planner over every BS, horizons 5, 8, 10;
- ``planner_cand_K8``: the planner restricted to each decision's look-ahead candidates;
- ``planner_exact_signal_K8``: the planner if the signal at the points ahead were the channel formula's
  (what a UAV knowing the propagation model would compute) instead of the IPNN's;
- ``ipnn_sinr``: the greedy predicted-SINR pick.

    PYTHONPATH=. python docs/results/lookahead/validation/design_choices.py --heights 20 100 200 > out.md
"""

from __future__ import annotations

import argparse

import numpy as np

from reqiba_sb3.baselines import Episode, make_env, optimal_association, sequence_value
from reqiba_sb3.baselines.lookahead_planner import receding_horizon
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import Scenario, channel
from reqiba_sb3.envs.lookahead import lookahead_points, plan_values

SEEDS = range(1_000_000, 1_000_030)


def exact_signal_rates(sc: Scenario, steps: int) -> np.ndarray:
    """Look-ahead rates with the channel formula's signal at the points ahead (a variant, not the env's)."""
    pts = lookahead_points(sc, steps)
    world = Scenario(sc.config, sc.bs_xy, sc.grid, pts.points)
    at = channel.rate(channel.directional_sinr(world.omni_power_w, world.predicted_interference_w, sc.config))
    rates = np.zeros((sc.n_steps, steps, sc.n_bs))
    rates[:, 0] = channel.rate(sc.predicted_sinr)
    where = pts.index >= 0
    rates[where] = at[pts.index[where]]
    return rates


def fractions(height_m: float, turn_probability: float) -> dict[str, float]:
    cfg = ReqibaConfig(uav_height_m=height_m, turn_probability=turn_probability, lookahead_steps=8)
    env = make_env(cfg)
    out: dict[str, list[float]] = {}
    tau = cfg.handover_penalty
    for seed in SEEDS:
        ep = Episode.from_seed(cfg, seed, env)
        sc, initial, rates = ep.scenario, ep.initial_bs, ep.rates

        def value(ids: np.ndarray, rates: np.ndarray = rates, initial: int = initial) -> float:
            return sequence_value(rates, ids, tau, initial)

        best = value(optimal_association(rates, tau, initial))
        rows = np.arange(sc.n_steps)[:, None]
        for rule in ("predicted_sinr", "lookahead"):
            ids = Scenario(
                cfg.replace(candidate_rule=rule), sc.bs_xy, sc.grid, sc.trajectory, sc.headings
            ).candidate_ids
            allowed = np.zeros_like(rates, dtype=bool)
            allowed[rows, ids] = True
            out.setdefault(f"cand_{rule}", []).append(value(optimal_association(rates, tau, initial, allowed)) / best)
        for k in (5, 8, 10):
            plan = receding_horizon(sc.lookahead_rates(k), tau, initial)
            out.setdefault(f"planner_K{k}", []).append(value(plan) / best)
        look = Scenario(cfg.replace(candidate_rule="lookahead"), sc.bs_xy, sc.grid, sc.trajectory, sc.headings)
        plan = candidate_planner(sc.lookahead_rates(8), look.candidate_ids, tau, initial)
        out.setdefault("planner_cand_K8", []).append(value(plan) / best)
        exact = receding_horizon(exact_signal_rates(sc, 8), tau, initial)
        out.setdefault("planner_exact_signal_K8", []).append(value(exact) / best)
        out.setdefault("ipnn_sinr", []).append(value(np.argmax(sc.predicted_sinr, axis=1)) / best)
    return {k: 100.0 * float(np.mean(v)) for k, v in out.items()}


def candidate_planner(rates: np.ndarray, candidates: np.ndarray, tau: float, initial: int) -> np.ndarray:
    """The planner over each decision's candidates and the serving BS (which the env keeps), every window."""
    serving, out = int(initial), []
    for t in range(rates.shape[0]):
        allowed = np.zeros(rates.shape[2], dtype=bool)
        allowed[candidates[t]] = True
        allowed[serving] = True
        values = plan_values(np.where(allowed, rates[t], -1e9)[None], tau)  # other BSs are never worth it
        value = values.for_serving(np.array([serving]))[0]
        serving = serving if value[serving] >= value.max() else int(np.argmax(value))
        out.append(serving)
    return np.asarray(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--heights", type=float, nargs="+", default=[20.0, 100.0, 200.0])
    parser.add_argument("--turn-probability", type=float, default=0.0)
    args = parser.parse_args()
    rows = [(h, fractions(h, args.turn_probability)) for h in args.heights]
    keys = list(rows[0][1])
    print(f"turn_probability={args.turn_probability:g}, validation reset seeds {SEEDS.start}..{SEEDS.stop - 1}\n")
    print("| height (m) | " + " | ".join(keys) + " |")
    print("|---:|" + "---:|" * len(keys))
    for h, f in rows:
        print(f"| {h:g} | " + " | ".join(f"{f[k]:.2f}" for k in keys) + " |")


if __name__ == "__main__":
    main()
