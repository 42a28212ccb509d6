"""Benchmarks of training speed per env step (prints JSON).

Two modes, both with the default scenario, one env, torch on one thread:

``breakdown`` (default): where an env step's time goes in ``reqiba train`` (the model of
:func:`reqiba_sb3.training.make_model`, i.e. ``DoubleDQN`` + ``ReqibaPolicy`` on the VecEnv it builds),
for each preset and candidate rule. After the replay buffer is filled past ``learning_starts``,
``--rounds`` rounds of ``--steps`` env steps each are timed (alternating presets and rules, which
cancels most of a shared machine's drift), and every env step's wall time is split into:

- ``training``: gradient steps (``model.train``);
- ``ipnn_stage``: the frozen IPNN stage run on arriving observations (``interference_dbm`` of the
  policy's extractor, outside ``training``);
- ``action_selection``: ``model._sample_action`` (epsilon-greedy, the Q-network on one observation);
- ``env_step``: the VecEnv step (wrappers, the env's step, copies), without the resets;
- ``reset``: the env resets at episode ends (the episode's world and observations);
- ``bookkeeping``: everything else (SB3's rollout loop, callbacks, replay buffer writes, ...).

Each category's time is its own (exclusive): a stage call inside a reset counts as ``ipnn_stage``.
Reported: the median over rounds of ms per env step, per category and in total, and the process
CPU time per env step (less sensitive than wall time to other processes on a shared machine).

It uses only what every version of the package has (``make_model``, the policy's extractor, the
VecEnv), so it times older trees too: ``PYTHONPATH=/path/to/old/tree python bench/train_speed.py``.

``setups``: REQIBA and its ablations side by side (the ``paper`` and ``fast`` presets): ``ipnn``
(REQIBA as users run it), ``precomputed`` (the same network fed observations that already carry
i_zeta, computed outside the timed loop, in a plain ``DictReplayBuffer``: REQIBA without any IPNN),
``none`` and ``raw`` (the paper's ablations); with the median per-round ratios and the replay memory
per stored transition.

    python bench/train_speed.py [breakdown] [--presets fast paper] [--rules paper predicted_sinr]
        [--steps 400] [--rounds 5]
    python bench/train_speed.py setups [--presets paper fast] [--steps 300] [--rounds 5] [--env KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.buffers import DictReplayBuffer

import reqiba_sb3
from reqiba_sb3 import DoubleDQN
from reqiba_sb3.algorithms import replay_bytes_per_transition
from reqiba_sb3.callbacks import ReqibaMetricsCallback
from reqiba_sb3.cli.args import parse_assignments
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.policies import FROZEN_KEYS, PRECOMPUTED_KEY, ReqibaExtractor
from reqiba_sb3.training.presets import preset
from reqiba_sb3.training.train import make_model

CATEGORIES = ("training", "ipnn_stage", "action_selection", "env_step", "reset", "bookkeeping")
SETUPS = ("ipnn", "precomputed", "none", "raw")
#: (numerator, denominator) setups of the reported ratios
RATIOS = (("ipnn", "precomputed"), ("raw", "ipnn"), ("none", "ipnn"))


# ------------------------------------------------------------------------------ breakdown
class ExclusiveTimers:
    """Wall time spent in wrapped callables, each call's time minus that of wrapped calls inside it."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = dict.fromkeys(CATEGORIES[:-1], 0.0)
        self._inner: list[float] = []

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            self._inner.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                inner = self._inner.pop()
                self.seconds[name] += elapsed - inner
                if self._inner:
                    self._inner[-1] += elapsed

        return timed

    def reset(self) -> None:
        self.seconds = dict.fromkeys(self.seconds, 0.0)


def instrumented_model(preset_name: str, rule: str) -> tuple[DoubleDQN, ExclusiveTimers]:
    """The model ``reqiba train`` builds (seed 0), trained past ``learning_starts``, with timers installed."""
    model = make_model(ReqibaConfig(candidate_rule=rule), preset_name=preset_name, seed=0)
    model.learn(model.learning_starts + 200, callback=ReqibaMetricsCallback())
    timers = ExclusiveTimers()
    model.train = timers.wrap("training", model.train)  # type: ignore[method-assign]
    model._sample_action = timers.wrap("action_selection", model._sample_action)  # type: ignore[method-assign]
    model.env.step = timers.wrap("env_step", model.env.step)  # type: ignore[method-assign]
    for env in model.env.envs:  # type: ignore[attr-defined]
        env.unwrapped.reset = timers.wrap("reset", env.unwrapped.reset)
    extractor = model.policy.q_net.features_extractor
    extractor.interference_dbm = timers.wrap("ipnn_stage", extractor.interference_dbm)
    return model, timers


def time_round(model: DoubleDQN, timers: ExclusiveTimers, steps: int) -> dict[str, float]:
    """ms per env step of each category (and ``total``, ``cpu``) over ``steps`` more training steps."""
    timers.reset()
    cpu = time.process_time()
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False, callback=ReqibaMetricsCallback())
    total = time.perf_counter() - start
    cpu = time.process_time() - cpu
    out = {name: 1e3 * seconds / steps for name, seconds in timers.seconds.items()}
    out["bookkeeping"] = 1e3 * (total - sum(timers.seconds.values())) / steps
    out["total"] = 1e3 * total / steps
    out["cpu"] = 1e3 * cpu / steps
    return out


def breakdown(presets: list[str], rules: list[str], steps: int, rounds: int) -> list[dict[str, Any]]:
    setups = [(p, r) for p in presets for r in rules]
    models = {setup: instrumented_model(*setup) for setup in setups}
    runs: dict[tuple[str, str], list[dict[str, float]]] = {setup: [] for setup in setups}
    for _ in range(rounds):
        for setup, (model, timers) in models.items():
            runs[setup].append(time_round(model, timers, steps))
    results = []
    for (preset_name, rule), rows in runs.items():
        median = {key: round(float(np.median([row[key] for row in rows])), 4) for key in rows[0]}
        results.append(
            {
                "preset": preset_name,
                "candidate_rule": rule,
                "ms_per_env_step": {key: median[key] for key in (*CATEGORIES, "total")},
                "cpu_ms_per_env_step": median["cpu"],
                "share": {key: round(median[key] / median["total"], 3) for key in CATEGORIES},
                "total_ms_runs": [round(row["total"], 3) for row in rows],
            }
        )
    return results


# ------------------------------------------------------------------------------ setups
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


def bench_setups(name: str, setups: list[str], steps: int, rounds: int, env_kwargs: dict[str, Any]) -> dict[str, Any]:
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


# ------------------------------------------------------------------------------ main
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", nargs="?", choices=["breakdown", "setups"], default="breakdown")
    parser.add_argument("--presets", nargs="+", default=["fast", "paper"], help="presets to time")
    parser.add_argument("--rules", nargs="+", default=["paper", "predicted_sinr"], help="candidate rules (breakdown)")
    parser.add_argument("--setups", nargs="+", default=list(SETUPS), choices=SETUPS, help="setups to time (setups)")
    parser.add_argument("--steps", type=int, default=400, help="timed env steps per round and setup")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--env", nargs="*", metavar="KEY=VALUE", help="scenario fields (setups; default: Table I)")
    args = parser.parse_args()
    th.set_num_threads(1)
    load_before = os.getloadavg()
    if args.mode == "breakdown":
        results: list[dict[str, Any]] = breakdown(args.presets, args.rules, args.steps, args.rounds)
        extra: dict[str, Any] = {}
    else:
        env_kwargs = parse_assignments(args.env, "--env")
        results = [bench_setups(name, args.setups, args.steps, args.rounds, env_kwargs) for name in args.presets]
        extra = {"env": env_kwargs, "paper_reported_ms_per_step": 420}
    print(
        json.dumps(
            {
                "benchmark": f"train_speed {args.mode}",
                "package": os.path.dirname(os.path.dirname(os.path.abspath(reqiba_sb3.__file__))),
                "torch_threads": 1,
                "timed_steps_per_round": args.steps,
                "rounds": args.rounds,
                "load_average_before": [round(x, 2) for x in load_before],
                "load_average_after": [round(x, 2) for x in os.getloadavg()],
                **extra,
                "results": results,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
