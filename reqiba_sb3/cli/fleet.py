"""The fleet flags of ``reqiba train``, ``reqiba evaluate`` and ``reqiba sweep fleet_size`` (docs/fleet.md).

::

    reqiba train --fleet 3 --fleet-mode centralised --episodes 120 --preset fast --candidate-rule predicted_sinr
    reqiba evaluate --fleet 3 --episodes 30 --candidate-rule predicted_sinr
    reqiba sweep fleet_size --eval-episodes 10 --candidate-rule predicted_sinr

``--fleet N`` switches the command to the fleet (:mod:`reqiba_sb3.fleet`); the scenario flags stay those of
``Reqiba-v0``. Training writes the SB3 model file and ``<output>.fleet.json`` (scenario, fleet fields, mode,
delay, seed and the held-out evaluation); ``reqiba evaluate --fleet`` scores the non-learned fleet schemes and
single-UAV models applied independently (``--model``): the safe model loader knows the single-UAV extractor
only, so a learned fleet model is evaluated by ``reqiba train --fleet`` itself, on held-out seeds, when it ends.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from reqiba_sb3.common.checks import check_int
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.common.extras import EXTRAS, require
from reqiba_sb3.common.files import write_text_atomic
from reqiba_sb3.config import ReqibaConfig

#: The fleet's decision modes: the centralised controller and the shared policy ("experience sharing").
FLEET_MODES = ("centralised", "shared")
#: First held-out reset seed of the fleet evaluations (the project's test seeds start at 2 000 000).
FLEET_EVAL_SEED = 2_000_000


def add_fleet_arguments(parser: argparse.ArgumentParser, learned: bool) -> None:
    """The fleet group of flags.

    :param parser: the subcommand's parser.
    :param learned: add the learned modes' flags (``reqiba train``).
    """
    group = parser.add_argument_group("fleet", "a fleet of UAVs on a joint mission (reqiba_sb3.fleet)")
    group.add_argument("--fleet", type=int, default=None, metavar="N", help="number of UAVs (switches to the fleet)")
    group.add_argument("--formation-spread-m", type=float, default=None, help="followers' start disc radius (50 m)")
    group.add_argument("--fleet-turns", choices=["formation", "per_uav"], default=None, help="who turns (formation)")
    group.add_argument("--sharing", choices=["equal", "none"], default=None, help="BS time sharing (equal)")
    if learned:
        group.add_argument("--fleet-mode", choices=FLEET_MODES, default="centralised", help="decision mode")
        group.add_argument("--decision-delay-steps", type=int, default=0, help="centralised latency (steps, 0)")
        group.add_argument("--eval-episodes", type=int, default=10, help="held-out fleet episodes after training")


def require_fleet_extra() -> None:
    """Before anything imports :mod:`reqiba_sb3.fleet`: its extra's modules, else a one-line error naming it.

    :raises ReqibaExtraError: PettingZoo or SuperSuit cannot be imported.
    """
    for module in EXTRAS["fleet"]:
        require(module, "fleet", "--fleet")


def fleet_config(args: argparse.Namespace) -> Any:
    """The :class:`~reqiba_sb3.fleet.FleetConfig` of the flags.

    :raises ReqibaExtraError: the ``fleet`` extra (PettingZoo, SuperSuit) is not installed: one line naming it.
    """
    require_fleet_extra()
    # Imported where used: reqiba_sb3.fleet needs the optional fleet extra (pettingzoo, supersuit) and
    # torch, which the commands without --fleet (and their --help) must not.
    from reqiba_sb3.fleet import FleetConfig

    given = {
        "n_uavs": args.fleet,
        "formation_spread_m": args.formation_spread_m,
        "turns": args.fleet_turns,
        "sharing": args.sharing,
    }
    return FleetConfig(**{k: v for k, v in given.items() if v is not None})


def _evaluate(config: ReqibaConfig, fleet: Any, schemes: dict[str, Any], episodes: int, seed: int) -> list[dict]:
    from reqiba_sb3.fleet import FleetWorld
    from reqiba_sb3.fleet.schemes import FleetOptimum, score

    worlds = [FleetWorld.from_seed(config, fleet, s) for s in range(seed, seed + episodes)]
    bound = [FleetOptimum().value(w) for w in worlds]
    reference = sum(v for v, _ in bound)
    rows = []
    for label, scheme in schemes.items():
        totals = [score(w, scheme.associate(w)) for w in worlds]
        n = len(totals)
        rows.append(
            {
                "scheme": label,
                "fleet_throughput": sum(m.fleet_throughput for m in totals) / n,
                "per_uav": [sum(m.per_uav[i] for m in totals) / n for i in range(fleet.n_uavs)],
                "jain": sum(m.jain for m in totals) / n,
                "handovers_per_min": sum(m.handover_rate_per_min for m in totals) / n,
                "fraction_of_fleet_optimum": sum(m.fleet_throughput for m in totals) / reference,
                "bound": "fleet_optimum" if all(e for _, e in bound) else "fleet_group_bound",
            }
        )
    return rows


def _print_table(rows: list[dict], episodes: int, seed: int) -> None:
    print(f"{'scheme':34s} {'fleet sum':>10s} {'fraction':>9s} {'Jain':>6s} {'HO/min':>7s}")
    for r in rows:
        print(
            f"{r['scheme']:34s} {r['fleet_throughput']:10.1f} {r['fraction_of_fleet_optimum']:9.4f} "
            f"{r['jain']:6.3f} {r['handovers_per_min']:7.2f}"
        )
    print(f"{episodes} held-out episodes (reset seeds {seed}..{seed + episodes - 1}); fraction of {rows[0]['bound']}")


def run_train(args: argparse.Namespace, settings: dict[str, Any]) -> int:
    """``reqiba train --fleet N``: train one learned fleet mode, save it, evaluate it on held-out seeds."""
    require_fleet_extra()
    from stable_baselines3.common.callbacks import BaseCallback

    from reqiba_sb3.common.process import limit_torch_threads
    from reqiba_sb3.fleet.centralised_policy import make_centralised_model
    from reqiba_sb3.fleet.parallel import FLEET_EPISODE_KEY
    from reqiba_sb3.fleet.sequential import CentralisedPolicyScheme
    from reqiba_sb3.fleet.shared_policy import SharedPolicyScheme, make_shared_model
    from reqiba_sb3.training.presets import preset

    fleet = fleet_config(args)
    config: ReqibaConfig = settings["config"]
    fleet.check_fits(config)
    eval_episodes = check_int("--eval-episodes", args.eval_episodes, 0)
    episodes = settings["episodes"] or preset(settings["preset_name"])[0]
    common = {
        "preset_name": settings["preset_name"],
        "seed": settings["seed"],
        "overrides": settings["overrides"],
        "tensorboard_log": settings["tensorboard_log"],
    }
    if args.fleet_mode == "centralised":
        model = make_centralised_model(config, fleet, decision_delay_steps=args.decision_delay_steps, **common)
    else:
        if args.decision_delay_steps:
            raise ReqibaValueError("--decision-delay-steps applies to --fleet-mode centralised only")
        model = make_shared_model(config, fleet, **common)

    class FleetMetricsCallback(BaseCallback):
        """Fleet totals (fleet sum, Jain's fairness, handovers/min) to TensorBoard under ``fleet/``."""

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                totals = info.get(FLEET_EPISODE_KEY)
                if totals is not None:
                    self.logger.record_mean("fleet/fleet_throughput", totals["fleet_throughput"])
                    self.logger.record_mean("fleet/jain", totals["jain"])
                    self.logger.record_mean("fleet/handover_rate_per_min", totals["handover_rate_per_min"])
            return True

    steps = episodes * config.episode_steps * fleet.n_uavs
    print(f"Training fleet REQIBA ({args.fleet_mode}, {fleet.n_uavs} UAVs, {episodes} fleet episodes, {steps} steps)")
    start = time.perf_counter()
    with limit_torch_threads(1):
        model.learn(steps, callback=FleetMetricsCallback(), tb_log_name=f"fleet_{args.fleet_mode}")
        seconds = time.perf_counter() - start
        output = Path(settings["output"])
        output.parent.mkdir(parents=True, exist_ok=True)
        model.save(output)
        rows: list[dict] = []
        if eval_episodes:
            if args.fleet_mode == "centralised":
                scheme: CentralisedPolicyScheme | SharedPolicyScheme = CentralisedPolicyScheme(
                    model, args.decision_delay_steps
                )
            else:
                scheme = SharedPolicyScheme(model)
            rows = _evaluate(
                config, fleet, {f"fleet REQIBA ({args.fleet_mode})": scheme}, eval_episodes, FLEET_EVAL_SEED
            )
            _print_table(rows, eval_episodes, FLEET_EVAL_SEED)
    record = {
        "scenario": config.to_dict(),
        "fleet": fleet.to_dict(),
        "mode": args.fleet_mode,
        "decision_delay_steps": args.decision_delay_steps,
        "seed": settings["seed"],
        "preset": settings["preset_name"],
        "episodes": episodes,
        "train_seconds": seconds,
        "held_out": {"seeds": [FLEET_EVAL_SEED, FLEET_EVAL_SEED + eval_episodes - 1], "rows": rows},
    }
    meta = output.with_suffix(".fleet.json")
    write_text_atomic(meta, json.dumps(record, indent=2))
    print(f"model: {output.with_suffix('.zip')} ({seconds:.0f} s); settings and evaluation: {meta}")
    return 0


def run_evaluate(args: argparse.Namespace, config: ReqibaConfig) -> int:
    """``reqiba evaluate --fleet N``: the fleet schemes (and single-UAV models applied independently)."""
    require_fleet_extra()
    from reqiba_sb3.evaluation.models import ModelScheme
    from reqiba_sb3.evaluation.schemes import make_schemes
    from reqiba_sb3.fleet.schemes import FleetGreedy, FleetLookaheadPlanner, Independent

    fleet = fleet_config(args)
    fleet.check_fits(config)
    check_int("--episodes", args.episodes, 1)
    check_int("--seed", args.seed, 0)
    schemes: dict[str, Any] = {"fleet_lookahead_planner": FleetLookaheadPlanner(), "fleet_greedy": FleetGreedy()}
    names = ["lookahead_planner", "ipnn_sinr"] if args.schemes is None else [n for n in args.schemes if n != "none"]
    for single in make_schemes(names, prior_weights=args.prior_weights, random_seed=args.random_seed):
        schemes[f"independent {single.label}"] = Independent(single)
    for spec in args.model:
        label, sep, path = spec.partition("=")
        model = ModelScheme.from_file(path if sep else spec, (label if sep else "") or None)
        schemes[f"independent {model.label}"] = Independent(model)
    start = time.perf_counter()
    rows = _evaluate(config, fleet, schemes, args.episodes, args.seed)
    _print_table(rows, args.episodes, args.seed)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    path = write_text_atomic(args.out_dir / "fleet_summary.json", json.dumps(rows, indent=2))
    print(f"{time.perf_counter() - start:.1f} s; summary: {path}")
    return 0


def run_sweep(args: argparse.Namespace, config: ReqibaConfig) -> int:
    """``reqiba sweep fleet_size``: the fleet sweep over size and spread (:mod:`reqiba_sb3.fleet.sweep`)."""
    require_fleet_extra()
    from reqiba_sb3.fleet.sweep import DEFAULT_SIZES, DEFAULT_SPREADS, run_fleet_sweep

    episodes = check_int("--eval-episodes", args.eval_episodes, 1)
    sizes = DEFAULT_SIZES if args.values is None else tuple(check_int("--values", int(v), 1) for v in args.values)
    spreads = DEFAULT_SPREADS if args.formation_spread_m is None else (args.formation_spread_m,)
    out = Path(args.out_dir)
    if config.candidate_rule == "paper":
        print(
            "note: under candidate_rule='paper' fleet_optimum is over the paper's slots, which an all-BS scheme "
            "(independent lookahead_planner) may exceed; docs/fleet.md uses --candidate-rule predicted_sinr"
        )
    rows = run_fleet_sweep(config, sizes, spreads, episodes, args.eval_seed, out)
    for r in rows:
        print(
            f"N={r['n_uavs']} spread={r['formation_spread_m']:g} m {r['scheme']:30s} "
            f"{r['fraction_of_fleet_optimum']:.4f} of {r['bound']}"
        )
    print(f"written: {out / 'fleet_size.csv'}, {out / 'fleet_size.png'}")
    return 0
