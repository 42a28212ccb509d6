"""Benchmark of REQIBA training with the paper's hyperparameters (prints JSON).

Paper preset (batch 2048, one gradient step per env step), default scenario, one env, torch on
one thread. Measured side by side, in alternating rounds after the replay buffer is filled:

- ``ipnn_extractor``: ``DoubleDQN("ReqibaPolicy", env)`` as users run it: the frozen IPNN runs on
  the raw observation at every env step, and the replay buffer caches its output (i_zeta);
- ``precomputed``: the same network fed observations that already carry i_zeta (a wrapper computes
  it once per episode, outside the timed loop), stored in a plain ``DictReplayBuffer``.

The ratio is the median over rounds of the per-round ratio. Also reports the replay memory per
stored transition with the cache, and without it.

    python bench/train_speed.py [--steps 400] [--rounds 3]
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
from reqiba_sb3.policies.extractors import FROZEN_KEYS, PRECOMPUTED_KEY, ReqibaExtractor
from reqiba_sb3.training.presets import preset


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
        batch = {
            "height_m": th.full((base.config.episode_steps, 1), base.config.uav_height_m),
            "interferer_distance_m": th.as_tensor(base._int_dist),
            "interferer_los": th.as_tensor(base._int_los),
            "interferer_mask": th.as_tensor(base._int_mask),
        }
        self._episode_i = self.extractor.frozen_stage(batch).numpy()
        return self._convert(obs, 0), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        t = min(self.env.unwrapped.t, self.env.unwrapped.config.episode_steps - 1)
        return self._convert(obs, t), reward, terminated, truncated, info


def ms_per_step(model: DoubleDQN, steps: int) -> float:
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return 1e3 * (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400, help="timed env steps per round and setup")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    th.set_num_threads(1)
    _, kwargs = preset("paper")
    models = {
        "ipnn_extractor": DoubleDQN("ReqibaPolicy", gym.make("Reqiba-v0"), seed=0, **kwargs),
        "precomputed": DoubleDQN("ReqibaPolicy", PrecomputedInterference(gym.make("Reqiba-v0")), seed=0, **kwargs),
    }
    assert type(models["precomputed"].replay_buffer) is DictReplayBuffer
    for model in models.values():  # fill the buffer past learning_starts (one gradient step per step after)
        model.learn(kwargs["learning_starts"] + 100)
    times: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(args.rounds):
        for name, model in models.items():
            times[name].append(ms_per_step(model, args.steps))
    med = {name: float(np.median(v)) for name, v in times.items()}
    # each round times both setups back to back: the per-round ratio cancels most machine noise
    ratios = np.array(times["ipnn_extractor"]) / np.array(times["precomputed"])
    cached = models["ipnn_extractor"].replay_buffer
    space = gym.make("Reqiba-v0").observation_space
    raw_obs_bytes = sum(int(np.prod(s.shape)) * 4 for s in space.spaces.values())
    print(
        json.dumps(
            {
                "benchmark": "train_speed",
                "preset": "paper (batch 2048, train_freq 1, gradient_steps 1)",
                "torch_threads": 1,
                "timed_steps_per_round": args.steps,
                "rounds": args.rounds,
                "ms_per_env_step_ipnn_extractor": round(med["ipnn_extractor"], 2),
                "ms_per_env_step_precomputed_i_zeta": round(med["precomputed"], 2),
                "ratio_ipnn_over_precomputed_median_of_rounds": round(float(np.median(ratios)), 3),
                "runs_ms": {k: [round(x, 2) for x in v] for k, v in times.items()},
                "replay_bytes_per_transition_cached": round(cached.bytes_per_transition(), 1),
                "replay_bytes_per_transition_raw_obs": 2 * raw_obs_bytes + 8 + 12,
                "paper_reported_ms_per_step": 420,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
