"""Whether two source trees' ``Reqiba-v0`` produce bit-identical episodes (prints one line per case).

For each candidate rule and scenario, each tree (its own ``reqiba_sb3``, in a subprocess: ``tree_runs.py``) plays
``--episodes`` episodes (reset seeds 0, 1, ...; actions from a fixed generator: 70% uniform, 30%
slot 0) and hashes, each part on its own (:data:`PARTS`), every observation, reward, info and
episode summary, and the episode world's line of sight, omni powers, interference sums and
candidate SINRs (and under the other rules the predicted interference; with ``lookahead_steps`` > 0
the look-ahead rates of every BS). The cases, under the
paper's and the predicted-SINR rule: the default scenario, a dense one (20 BS/km^2, where the
predicted sums are cut to the xi closest) and a low, turning UAV with a 90 degree beam; and the
look-ahead (docs/lookahead.md): the ``"lookahead"`` rule with ``lookahead_steps=8`` (the preset's
scenario), and ``lookahead_steps=8`` under ``predicted_sinr`` on turning flights (``turn_probability=0.5``);
with ``--lookahead-all`` also the ``"lookahead"`` rule at K = 1 and 16, on turning flights, with Nakagami
fading, on a dense map and at 20 m with a 90 degree beam (:data:`MORE_LOOKAHEAD_CASES`).

``--only lookahead`` runs the look-ahead cases only; ``--as-reqiba-command`` plays in processes set up as
``reqiba`` commands set theirs up (:func:`reqiba_sb3.common.process.set_up_process`: BLAS on one thread),
else in plain processes; ``--setups plain reqiba`` sets each tree's on its own (e.g. one tree in both:
``--trees T T --setups plain reqiba``); ``--first-episode`` shifts the reset seeds.

    python bench/env_identity.py --trees /path/base /path/new [--episodes 8] [--only lookahead]
        [--lookahead-all] [--as-reqiba-command | --setups plain|reqiba plain|reqiba] [--first-episode 0]
"""

from __future__ import annotations

import argparse
import json

from tree_runs import run_in_tree

PLAY = r"""
import hashlib, json, sys
import gymnasium as gym, numpy as np
import reqiba_sb3  # noqa: F401  (registers Reqiba-v0)
from reqiba_sb3.envs import EPISODE_INFO_KEY
rule, episodes, extra = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
first, set_up = int(sys.argv[4]), sys.argv[5] == "1"
if set_up:
    try:
        from reqiba_sb3.common.process import set_up_process
    except ImportError:  # a tree from before the package's common/
        from reqiba_sb3.process_setup import set_up_process
    set_up_process()
env = gym.make("Reqiba-v0", candidate_rule=rule, **extra)
rng = np.random.default_rng(123)
digests = {part: hashlib.sha256() for part in PARTS}
def add(part, x):
    digest = digests[part]
    if isinstance(x, dict):
        for key in sorted(x):
            digest.update(key.encode())
            add(part, x[key])
    elif isinstance(x, np.ndarray):
        digest.update(str(x.dtype).encode())
        digest.update(np.ascontiguousarray(x).tobytes())
    else:
        digest.update(repr(x).encode())
def add_info(info):
    add("info", {k: v for k, v in info.items() if k != EPISODE_INFO_KEY})
    if EPISODE_INFO_KEY in info:
        add("summary", info[EPISODE_INFO_KEY])
for episode in range(first, first + episodes):
    obs, info = env.reset(seed=episode)
    add("observations", obs); add_info(info)
    world = env.unwrapped.scenario
    for array in (world.los, world.omni_power_w, world.interference_w, world.candidate_sinr):
        add("world", array)
    if rule != "paper":
        add("world", world.predicted_interference_w)
    if extra.get("lookahead_steps", 0) > 0:
        add("world", world.lookahead_rates())
    done = False
    while not done:
        action = int(rng.integers(env.action_space.n)) if rng.random() < 0.7 else 0
        obs, reward, terminated, truncated, info = env.step(action)
        add("observations", obs); add("rewards", reward); add_info(info)
        done = terminated or truncated
print(json.dumps({part: d.hexdigest() for part, d in digests.items()}))
"""
#: What is hashed separately: a difference names the parts that differ.
PARTS = ("observations", "rewards", "info", "summary", "world")

CASES = {
    "default": "{}",
    "dense": '{"bs_density_per_km2": 20.0}',
    "low_turning_wide": '{"uav_height_m": 30.0, "turn_probability": 0.3, "beamwidth_deg": 90.0}',
}
#: (rule, name, scenario fields) of the look-ahead cases.
LOOKAHEAD_CASES = (
    ("lookahead", "lookahead_k8", '{"lookahead_steps": 8}'),
    ("predicted_sinr", "lookahead_k8_turning", '{"lookahead_steps": 8, "turn_probability": 0.5}'),
)
#: More cases of the ``"lookahead"`` rule (``--lookahead-all``): horizons, turns, fading, dense maps, low UAVs.
MORE_LOOKAHEAD_CASES = (
    ("lookahead", "lookahead_k1", '{"lookahead_steps": 1}'),
    ("lookahead", "lookahead_k16", '{"lookahead_steps": 16}'),
    ("lookahead", "lookahead_k8_turning", '{"lookahead_steps": 8, "turn_probability": 0.5}'),
    ("lookahead", "lookahead_k8_nakagami", '{"lookahead_steps": 8, "fading": "nakagami"}'),
    (
        "lookahead",
        "lookahead_k8_nakagami_turning",
        '{"lookahead_steps": 8, "fading": "nakagami", "turn_probability": 0.3}',
    ),
    ("lookahead", "lookahead_k8_dense", '{"lookahead_steps": 8, "bs_density_per_km2": 20.0}'),
    ("lookahead", "lookahead_k8_low_wide", '{"lookahead_steps": 8, "uav_height_m": 20.0, "beamwidth_deg": 90.0}'),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", nargs=2, required=True)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--only", choices=["lookahead"], default=None)
    parser.add_argument("--lookahead-all", action="store_true")
    parser.add_argument("--as-reqiba-command", action="store_true")
    parser.add_argument("--setups", nargs=2, choices=["plain", "reqiba"], default=None)
    parser.add_argument("--first-episode", type=int, default=0)
    args = parser.parse_args()
    setups = args.setups or ["reqiba" if args.as_reqiba_command else "plain"] * 2
    cases = [(rule, name, extra) for rule in ("paper", "predicted_sinr") for name, extra in CASES.items()]
    if args.only == "lookahead":
        cases = []
    more = list(MORE_LOOKAHEAD_CASES) if args.lookahead_all else []
    for rule, name, extra in [*cases, *LOOKAHEAD_CASES, *more]:
        digests, errors = [], []
        for tree, setup in zip(args.trees, setups, strict=True):
            snippet = f"PARTS = {PARTS!r}\n{PLAY}"
            play = [rule, str(args.episodes), extra, str(args.first_episode), "1" if setup == "reqiba" else "0"]
            done = run_in_tree(tree, snippet, play, check=False)
            if done.returncode:  # e.g. a tree without the case's fields
                errors.append(f"{tree}: {(done.stderr.strip().splitlines() or ['?'])[-1]}")
                continue
            digests.append(json.loads(done.stdout.strip().splitlines()[-1]))
        if errors:
            verdict = f"NOT RUN ({'; '.join(errors)})"
        else:
            differ = [part for part in PARTS if digests[0][part] != digests[1][part]]
            verdict = f"DIFFERENT: {', '.join(differ)}" if differ else "identical"
        seeds = f"seeds {args.first_episode}-{args.first_episode + args.episodes - 1}"
        mode = " / ".join(setups)
        print(f"{rule} {name} ({args.episodes} episodes, {seeds}, {mode}): {verdict}", flush=True)


if __name__ == "__main__":
    main()
