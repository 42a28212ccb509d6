"""ReqibaEvalCallback: deterministic greedy evaluation on fixed seeds, eval/ tags, best model; zoo usage."""

from __future__ import annotations

import glob
import os
import pathlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.custom_scalar import layout_pb2

import reqiba_sb3  # noqa: F401  (registers Reqiba-v0)
from reqiba_sb3.callbacks import METRIC_KEYS, ReqibaEvalCallback, ReqibaMetricsCallback, eval_tag, missing_tags
from reqiba_sb3.common.files import atomic_write
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import EPISODE_INFO_KEY
from reqiba_sb3.model_files import load_model, read_model_info

T = 20
ENV_KWARGS = {"episode_steps": T}
SEEDS = [11, 12, 13]


def greedy_rollouts(model: Any, seeds: list[int]) -> dict[str, np.ndarray]:
    """Independent evaluation: a fresh env per seed, reset(seed=s), greedy actions until the end."""
    rows = []
    for seed in seeds:
        env = gym.make("Reqiba-v0", **ENV_KWARGS)
        obs, _ = env.reset(seed=seed)
        terminated = False
        while not terminated:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            assert not truncated
        rows.append([info[EPISODE_INFO_KEY][k] for k in METRIC_KEYS])
    table = np.array(rows)
    return {k: table[:, i] for i, k in enumerate(METRIC_KEYS)}


class Probe(BaseCallback):
    """After each evaluation: keep its results, evaluate again, and evaluate independently."""

    def __init__(self) -> None:
        super().__init__()
        self.log: list[dict[str, Any]] = []

    def _on_step(self) -> bool:
        parent = self.parent
        assert isinstance(parent, ReqibaEvalCallback)
        self.log.append(
            {
                "step": parent.num_timesteps,
                "first": parent.last_results,
                "again": parent.evaluate(),
                "independent": greedy_rollouts(parent.model, list(parent.eval_seeds)),
            }
        )
        return True


@pytest.mark.integration
def test_eval_deterministic_logged_and_best_model_kept(tmp_path: Any, tiny_dqn: Callable[..., DQN]) -> None:
    probe = Probe()
    best_dir, log_dir = tmp_path / "best", tmp_path / "evals"
    callback = ReqibaEvalCallback(
        eval_seeds=SEEDS,
        eval_freq=T,
        env_kwargs=ENV_KWARGS,
        best_model_save_path=str(best_dir),
        log_path=str(log_dir),
        callback_after_eval=probe,
        verbose=0,
    )
    train_env = DummyVecEnv([lambda: gym.make("Reqiba-v0", **ENV_KWARGS)])
    model = tiny_dqn(train_env, str(tmp_path / "tb"), train_freq=2, learning_rate=1e-2)
    model.learn(total_timesteps=6 * T, callback=[ReqibaMetricsCallback(eval_charts=True), callback])
    assert [p["step"] for p in probe.log] == [T * k for k in range(1, 7)]

    for p in probe.log:
        for key in METRIC_KEYS:
            # Same seeds, same model -> the same numbers twice, and those of an independent rollout.
            np.testing.assert_array_equal(p["first"][key], p["again"][key], err_msg=key)
            np.testing.assert_array_equal(p["first"][key], p["independent"][key], err_msg=key)
        np.testing.assert_array_equal(p["first"]["seeds"], SEEDS)
    # The policy changed during training, and the evaluation sees it.
    assert len({tuple(p["first"]["throughput"]) for p in probe.log}) > 1

    # eval/ tags: seed means at the evaluation steps.
    (run,) = glob.glob(str(tmp_path / "tb" / "*_1"))
    acc = EventAccumulator(run, size_guidance={"scalars": 0, "tensors": 0})
    acc.Reload()
    layout = layout_pb2.Layout()
    layout.ParseFromString(acc.Tensors("custom_scalars__config__")[0].tensor_proto.string_val[0])
    regexes = [tag for c in layout.category for chart in c.chart for tag in chart.multiline.tag]
    # the closest BS's evaluation figures: the run closest_bs under the agent's eval/ tags (its own colour)
    assert "eval/throughput$" in regexes and "eval/closest_throughput$" not in regexes
    reference = EventAccumulator(str(Path(run) / "closest_bs"), size_guidance={"scalars": 0})
    reference.Reload()
    assert [e.value for e in reference.Scalars("eval/throughput")] == [
        e.value for e in acc.Scalars("eval/closest_throughput")
    ]
    assert missing_tags({"X": {"c": ["Multiline", regexes]}}, acc.Tags()["scalars"]) == []
    for key in METRIC_KEYS:
        events = acc.Scalars(eval_tag(key))
        assert [e.step for e in events] == [p["step"] for p in probe.log]
        want = [float(np.float32(np.mean(p["first"][key]))) for p in probe.log]
        np.testing.assert_array_equal([e.value for e in events], want, err_msg=key)

    # Best model: the evaluation with the highest mean throughput, saved atomically.
    means = [float(np.mean(p["first"]["throughput"])) for p in probe.log]
    assert callback.best_metric_value == max(means)
    best = DQN.load(str(best_dir / "best_model.zip"), device="cpu")
    np.testing.assert_array_equal(
        greedy_rollouts(best, SEEDS)["throughput"], probe.log[int(np.argmax(means))]["first"]["throughput"]
    )
    # The best model carries its training scenario and loads without unpickling (same policy).
    assert read_model_info(best_dir / "best_model.zip").config == ReqibaConfig(**ENV_KWARGS)
    safe = load_model(best_dir / "best_model.zip")
    np.testing.assert_array_equal(
        greedy_rollouts(safe, SEEDS)["throughput"], probe.log[int(np.argmax(means))]["first"]["throughput"]
    )
    data = np.load(log_dir / "evaluations.npz")
    np.testing.assert_array_equal(data["timesteps"], [p["step"] for p in probe.log])
    np.testing.assert_array_equal(data["seeds"], SEEDS)
    for key in METRIC_KEYS:
        np.testing.assert_array_equal(data[key], np.stack([p["first"][key] for p in probe.log]))
    leftovers = [f for d in (best_dir, log_dir) for f in os.listdir(d) if "tmp" in f]
    assert leftovers == []


def test_other_seeds_give_other_numbers(tiny_dqn: Callable[..., DQN]) -> None:
    model = tiny_dqn(gym.make("Reqiba-v0", **ENV_KWARGS), None, train_freq=2, learning_rate=1e-2)
    a = ReqibaEvalCallback(eval_seeds=SEEDS, env_kwargs=ENV_KWARGS, verbose=0)
    b = ReqibaEvalCallback(eval_seeds=[21, 22, 23], env_kwargs=ENV_KWARGS, verbose=0)
    for cb in (a, b):
        cb.init_callback(model)
    ra, rb = a.evaluate(), b.evaluate()
    assert not np.array_equal(ra["closest_throughput"], rb["closest_throughput"])
    np.testing.assert_array_equal(ra["throughput"], greedy_rollouts(model, SEEDS)["throughput"])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"eval_seeds": []}, "eval_seeds=\\[\\]"),
        ({"eval_seeds": [1, 1]}, "repeats seeds"),
        ({"eval_seeds": [1, -2]}, "invalid seed\\(s\\) \\[-2\\]"),
        ({"eval_seeds": "123"}, "eval_seeds='123'"),
        ({"best_metric": "handovers"}, "best_metric='handovers'"),
        ({"eval_freq": 1.5}, "eval_freq=1.5"),
        ({"eval_env": DummyVecEnv([lambda: gym.make("Reqiba-v0")] * 2)}, "num_envs=2"),
        ({"eval_env": gym.make("Reqiba-v0"), "env_kwargs": ENV_KWARGS}, "env_kwargs="),
    ],
)
def test_bad_arguments_raise(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ReqibaEvalCallback(**kwargs)


def test_atomic_write_keeps_old_file_on_failure(tmp_path: Any) -> None:
    final = tmp_path / "best_model.zip"
    final.write_bytes(b"old")

    def fails(path: str) -> None:
        with open(path, "wb") as f:
            f.write(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(str(final), fails)
    assert final.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["best_model.zip"]
    atomic_write(str(final), lambda p: pathlib.Path(p).write_bytes(b"new"))
    assert final.read_bytes() == b"new" and os.listdir(tmp_path) == ["best_model.zip"]


def test_rl_zoo_callback_entries_build_both_callbacks() -> None:
    get_callback_list = pytest.importorskip("rl_zoo3.utils").get_callback_list

    hyperparams = yaml.safe_load(
        """
        callback:
          - reqiba_sb3.callbacks.ReqibaMetricsCallback
          - reqiba_sb3.callbacks.ReqibaMetricsCallback:
              rolling_window: 7
          - reqiba_sb3.callbacks.ReqibaEvalCallback:
              eval_seeds: [5, 6]
              eval_freq: 50
              env_kwargs: {episode_steps: 20, uav_height_m: 50}
              best_model_save_path: null
        """
    )
    plain, windowed, evaluation = get_callback_list(hyperparams)
    assert isinstance(plain, ReqibaMetricsCallback) and plain.rolling_window == 100
    assert isinstance(windowed, ReqibaMetricsCallback) and windowed.rolling_window == 7
    assert isinstance(evaluation, ReqibaEvalCallback)
    assert evaluation.eval_seeds == (5, 6) and evaluation.eval_freq == 50 and evaluation.n_eval_episodes == 2
    config = evaluation.eval_env.envs[0].unwrapped.config
    assert (config.episode_steps, config.uav_height_m) == (20, 50)
