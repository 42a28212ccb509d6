"""Same learning with the frozen stage run once per episode: held-out quality, paired (prints JSON).

The per-episode stage (``DoubleDQN(frozen_stage_per_episode=True)``, the default) gives the i_zeta of
each observation to float32 rounding of the per-step stage (``False``, bit-identical to the code
before the speed-ups), so the two trainings of a seed part ways after the first differing value.
This script trains both with the CI-sized setting of ``tests/test_learning.py`` (fast preset, 25
episodes, ``learning_starts=500``, ``batch_size=64``, ``train_freq=2``, ``exploration_decay=0.85``)
on the training seeds of that file's docstrings (0, 1, 2), for both candidate rules, and plays each
greedy policy on the same held-out episodes (seeds 50 000 .. 50 000 + ``--episodes`` - 1; the test
uses the first 10). Reported per rule and seed: mean held-out throughput of each, the paired
difference (per-episode minus per-step) with its 95% Student-t half-width, and whether the two
models are identical; and the difference pooled over the seeds' episodes.

    python bench/learning_equivalence.py [--episodes 100] [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import warnings

import gymnasium as gym
import numpy as np
import torch as th

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.envs import EPISODE_INFO_KEY
from reqiba_sb3.evaluation.statistics import mean_ci
from reqiba_sb3.training import train

CI_OVERRIDES = {"learning_starts": 500, "batch_size": 64, "train_freq": 2, "exploration_decay": 0.85}
HELD_OUT_START = 50_000


def held_out_throughput(model: object, config: ReqibaConfig, episodes: int) -> np.ndarray:
    env = gym.make("Reqiba-v0", **config.to_dict())
    out = []
    for seed in range(HELD_OUT_START, HELD_OUT_START + episodes):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)  # type: ignore[attr-defined]
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        out.append(info[EPISODE_INFO_KEY]["throughput"])
    return np.array(out)


def digest(model: object) -> str:
    h = hashlib.sha256()
    for key, value in sorted(model.policy.state_dict().items()):  # type: ignore[attr-defined]
        h.update(key.encode())
        h.update(value.numpy().tobytes())
    return h.hexdigest()[:16]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100, help="held-out episodes")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds")
    parser.add_argument("--rules", nargs="+", default=["paper", "predicted_sinr"])
    args = parser.parse_args()
    th.set_num_threads(1)
    warnings.simplefilter("ignore")
    results = []
    for rule in args.rules:
        config = ReqibaConfig(candidate_rule=rule)
        pooled = []
        for seed in args.seeds:
            scores, digests = {}, {}
            for per_episode in (True, False):
                overrides = {**CI_OVERRIDES, "frozen_stage_per_episode": per_episode}
                model = train(config, episodes=25, preset_name="fast", seed=seed, overrides=overrides).model
                scores[per_episode] = held_out_throughput(model, config, args.episodes)
                digests[per_episode] = digest(model)
            difference = scores[True] - scores[False]
            pooled.append(difference)
            mean, half = mean_ci(difference)
            results.append(
                {
                    "candidate_rule": rule,
                    "training_seed": seed,
                    "throughput_per_episode_stage": round(float(scores[True].mean()), 3),
                    "throughput_per_step_stage": round(float(scores[False].mean()), 3),
                    "paired_difference_mean": round(mean, 3),
                    "paired_difference_ci95": round(half, 3),
                    "identical_models": digests[True] == digests[False],
                }
            )
        mean, half = mean_ci(np.concatenate(pooled))
        results.append(
            {
                "candidate_rule": rule,
                "training_seed": "pooled",
                "paired_difference_mean": round(mean, 3),
                "paired_difference_ci95": round(half, 3),
            }
        )
    print(
        json.dumps(
            {
                "benchmark": "learning_equivalence",
                "protocol": "held-out: greedy policy on fresh episodes",
                "held_out_seeds": [HELD_OUT_START, HELD_OUT_START + args.episodes - 1],
                "training": {"preset": "fast", "episodes": 25, "overrides": CI_OVERRIDES},
                "load_average": [round(x, 2) for x in os.getloadavg()],
                "results": results,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
