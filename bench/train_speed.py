"""Benchmark of training speed per env step, REQIBA and its ablations side by side (prints JSON).

Default scenario, one env, torch on one thread, the ``paper`` preset (batch 2048, one gradient
step per env step) and the ``fast`` preset (batch 256, a gradient step every 4 env steps). Each
setup's replay buffer is first filled past ``learning_starts``; then, in alternating rounds, each
setup trains for ``--steps`` env steps and the time per env step is recorded:

- ``ipnn``: ``DoubleDQN("ReqibaPolicy", env)`` as users run it (REQIBA): the frozen IPNN runs on
  the raw observation once per env step, and the replay buffer keeps its output (i_zeta);
- ``precomputed``: the same network fed observations that already carry i_zeta (a wrapper computes
  it once per episode, outside the timed loop), stored in a plain ``DictReplayBuffer``: the cost of
  REQIBA without any IPNN at all;
- ``none``: the "DDQN (No Int.)" ablation (``interference="none"``);
- ``raw``: the "DDQN (With Int.)" ablation (``interference="raw"``: F, L and the mask fed to the
  Q-network, no IPNN).

Ratios are medians over rounds of the per-round ratio (each round times every setup back to
back, which cancels most of a shared machine's noise). Also reports the replay memory per stored
transition of each setup.

    python bench/train_speed.py [--presets paper fast] [--steps 300] [--rounds 5] [--env KEY=VALUE ...]

``--env`` times another scenario (e.g. ``--env bs_density_per_km2=1``: the paper's Fig. 7 says the
run time does not depend on the BS density).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.buffers import DictReplayBuffer

import reqiba_sb3  # noqa: F401  (registers Reqiba-v0)
from reqiba_sb3 import DoubleDQN
from reqiba_sb3.algorithms import replay_bytes_per_transition
from reqiba_sb3.cli_args import parse_assignments
from reqiba_sb3.policies import FROZEN_KEYS, PRECOMPUTED_KEY, ReqibaExtractor
from reqiba_sb3.training.presets import preset

SETUPS = ("ipnn", "precomputed", "none", "raw")
#: (numerator, denominator) setups of the reported ratios
RATIOS = (("ipnn", "precomputed"), ("raw", "ipnn"), ("none", "ipnn"))


def episode_interferers(env: gym.Env) -> dict[str, np.ndarray]:
    """The current episode's interferer matrices, (T, zeta, xi) per key, as the env holds them."""
    episode = getattr(env, "_episode", None)  # EpisodeObservations: the env's one observation builder
    if episode is not None:
        return {k: episode.arrays[k] for k in FROZEN_KEYS}
    return {  # older env layout
        "interferer_distance_m": env._int_dist,
        "interferer_los": env._int_los,
        "interferer_mask": env._int_mask,
    }


class PrecomputedInterference(gym.Wrapper):
    """Replaces the interferer matrices by i_zeta (dBm), computed for the whole episode at reset."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.extractor = ReqibaExtractor(env.observation_space)
        kept = {k: v for k, v in env.observation_space.spaces.items() if k not in FROZEN_KEYS}
        zeta = env.observation_space["serving"].shape
        kept[PRECOMPUTED_KEY] = gym.spaces.Box(-np.inf, np.inf, shape=zeta, dtype=np.float32)
        self.observation_space = gym.spaces.Dict(kept)
        self._episode_i: np.ndarray | None = None

    def _convert(self, obs: dict[str, np.ndarray], t: int) -> dict[str, np.ndarray]:
        out = {k: v for k, v in obs.items() if k not in FROZEN_KEYS}
        out[PRECOMPUTED_KEY] = self._episode_i[t]
        return out

    def reset(self, **kwargs: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        base = self.env.unwrapped
        batch = {k: th.as_tensor(v) for k, v in episode_interferers(base).items()}
        batch["height_m"] = th.full((base.config.episode_steps, 1), base.config.uav_height_m)
        self._episode_i = self.extractor.interference_dbm(batch).numpy()
        return self._convert(obs, 0), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        t = min(self.env.unwrapped.t, self.env.unwrapped.config.episode_steps - 1)
        return self._convert(obs, t), reward, terminated, truncated, info


def make(setup: str, kwargs: dict[str, Any], env_kwargs: dict[str, Any]) -> DoubleDQN:
    env = gym.make("Reqiba-v0", **env_kwargs)
    if setup == "precomputed":
        env = PrecomputedInterference(env)
    interference = setup if setup in ("none", "raw") else "ipnn"
    policy_kwargs = {"features_extractor_kwargs": {"interference": interference}}
    if setup == "precomputed":  # the plain SB3 buffer, as REQIBA's is but for the frozen stage
        kwargs = {**kwargs, "replay_buffer_class": DictReplayBuffer}
    return DoubleDQN("ReqibaPolicy", env, seed=0, policy_kwargs=policy_kwargs, **kwargs)


def ms_per_step(model: DoubleDQN, steps: int) -> float:
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return 1e3 * (time.perf_counter() - start) / steps


def bench_preset(name: str, setups: list[str], steps: int, rounds: int, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    _, kwargs = preset(name)
    models = {setup: make(setup, kwargs, env_kwargs) for setup in setups}
    for model in models.values():  # fill the buffer past learning_starts, then some training
        model.learn(kwargs["learning_starts"] + 100)
    times: dict[str, list[float]] = {setup: [] for setup in models}
    for _ in range(rounds):
        for setup, model in models.items():
            times[setup].append(ms_per_step(model, steps))
    result: dict[str, Any] = {
        "preset": name,
        "batch_size": kwargs["batch_size"],
        "train_freq": kwargs["train_freq"],
        "ms_per_env_step": {s: round(float(np.median(v)), 2) for s, v in times.items()},
    }
    for num, den in RATIOS:
        if num in times and den in times:
            ratio = np.array(times[num]) / np.array(times[den])
            result[f"ratio_{num}_over_{den}"] = round(float(np.median(ratio)), 3)
    result["runs_ms"] = {s: [round(x, 2) for x in v] for s, v in times.items()}
    result["replay_bytes_per_transition"] = {
        s: round(replay_bytes_per_transition(m.replay_buffer), 1) for s, m in models.items()
    }
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presets", nargs="+", default=["paper", "fast"], help="presets to time (paper fast)")
    parser.add_argument("--setups", nargs="+", default=list(SETUPS), choices=SETUPS, help="setups to time")
    parser.add_argument("--steps", type=int, default=300, help="timed env steps per round and setup")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--env", nargs="*", metavar="KEY=VALUE", help="scenario fields (default: Table I)")
    args = parser.parse_args()
    env_kwargs = parse_assignments(args.env, "--env")
    th.set_num_threads(1)
    results = [bench_preset(name, args.setups, args.steps, args.rounds, env_kwargs) for name in args.presets]
    print(
        json.dumps(
            {
                "benchmark": "train_speed",
                "torch_threads": 1,
                "timed_steps_per_round": args.steps,
                "rounds": args.rounds,
                "env": env_kwargs,
                "presets": results,
                "paper_reported_ms_per_step": 420,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
