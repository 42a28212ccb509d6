"""ReqibaMetricsCallback: TensorBoard values equal the env's episode statistics, at the episode ends."""

from __future__ import annotations

import csv
import glob
import math
import os
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
from tensorboard.plugins.custom_scalar import layout_pb2

import reqiba_sb3  # noqa: F401  (registers Reqiba-v0)
from reqiba_sb3.callbacks import (
    BOARD_TITLE,
    EPISODES_TAG,
    METRIC_KEYS,
    ReqibaMetricsCallback,
    algorithm_tags,
    layout_tags,
    missing_tags,
    reqiba_layout,
    rolling_tag,
    train_tag,
)
from reqiba_sb3.envs import EPISODE_INFO_KEY

T = 20  # decisions per episode: keeps the tests fast
ENV_KWARGS = {"episode_steps": T}


class EpisodeRecorder(gym.Wrapper):
    """Records, per finished episode, the env's summary, an independent recomputation and its own step count."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.records: list[dict[str, Any]] = []
        self.total_steps = 0
        self._rewards: list[float] = []
        self._infos: list[dict[str, Any]] = []

    def reset(self, **kwargs: Any) -> Any:
        self._rewards, self._infos = [], []
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.total_steps += 1
        self._rewards.append(float(reward))
        self._infos.append(info)
        if terminated or truncated:
            self.records.append(
                {"end_step": self.total_steps, "summary": dict(info[EPISODE_INFO_KEY]), "recomputed": self._recompute()}
            )
        return obs, reward, terminated, truncated, info

    def _recompute(self) -> dict[str, float]:
        """The summary from per-step infos and the scenario's geometry (not from the env's totals)."""
        env = self.env.unwrapped
        sc = env.scenario
        minutes = env.config.episode_duration_s / 60.0
        handovers = float(sum(i["handover"] for i in self._infos))
        closest = np.argmin(sc.horizontal_m, axis=1)  # closest BS by horizontal distance, every step
        prev = np.concatenate([[env.initial_bs], closest[:-1]])
        c_ho = closest != prev
        c_sinr = sc.directional_sinr()[np.arange(sc.n_steps), closest]
        c_rate = np.log2(1.0 + c_sinr)
        c_tp = float(np.sum(c_rate * np.where(c_ho, env.config.handover_penalty, 1.0)))
        tp = float(sum(self._rewards))
        return {
            "throughput": tp,
            "rate": float(sum(i["rate"] for i in self._infos)),
            "handovers": handovers,
            "handover_rate_per_min": handovers / minutes,
            "mean_sinr_db": float(np.mean([i["sinr_db"] for i in self._infos])),
            "normalised_throughput": tp / c_tp,
            "closest_throughput": c_tp,
            "closest_rate": float(np.sum(c_rate)),
            "closest_handovers": float(np.sum(c_ho)),
            "closest_handover_rate_per_min": float(np.sum(c_ho)) / minutes,
            "closest_mean_sinr_db": float(np.mean(10.0 * np.log10(c_sinr))),
        }


def make_recorded_env() -> gym.Env:
    return Monitor(EpisodeRecorder(gym.make("Reqiba-v0", **ENV_KWARGS)))


def read_run(root: str) -> EventAccumulator:
    (run,) = glob.glob(os.path.join(root, "*_1"))
    acc = EventAccumulator(run, size_guidance={"scalars": 0, "tensors": 0})
    acc.Reload()
    return acc


def as_f32(x: float) -> float:
    """TensorBoard stores scalars as float32."""
    return float(np.float32(x))


def check_run(acc: EventAccumulator, records: list[list[dict[str, Any]]], n_envs: int, window: int) -> None:
    """Every reqiba/ tag holds the env-reported values of every episode of every env, at the episode ends."""
    # Expected, in the order the callback sees them: by end step, then env index.
    expected = sorted(
        ((rec["end_step"] * n_envs, i, rec) for i, env_records in enumerate(records) for rec in env_records),
        key=lambda x: (x[0], x[1]),
    )
    assert len(expected) >= 2 * n_envs
    scalars = set(acc.Tags()["scalars"])
    for key in METRIC_KEYS:
        events = acc.Scalars(train_tag(key))
        assert [e.step for e in events] == [step for step, _, _ in expected], key
        got = np.array([e.value for e in events])
        np.testing.assert_array_equal(got, [as_f32(rec["summary"][key]) for _, _, rec in expected], err_msg=key)
        # The env's numbers are the true ones (recomputed from per-step infos and geometry).
        np.testing.assert_allclose(
            [rec["summary"][key] for _, _, rec in expected],
            [rec["recomputed"][key] for _, _, rec in expected],
            rtol=1e-9,
            atol=1e-9,
            err_msg=key,
        )
    # Rolling means and episode counts: one point per step on which episodes ended.
    end_steps = sorted({step for step, _, _ in expected})
    for key in METRIC_KEYS:
        events = acc.Scalars(rolling_tag(key))
        assert [e.step for e in events] == end_steps
        want = []
        for step in end_steps:
            so_far = [rec["summary"][key] for s, _, rec in expected if s <= step]
            want.append(as_f32(np.mean(so_far[-window:])))
        np.testing.assert_allclose([e.value for e in events], want, rtol=1e-6, err_msg=key)
    counts = [e.value for e in acc.Scalars(EPISODES_TAG)]
    assert counts == [sum(1 for s, _, _ in expected if s <= step) for step in end_steps]
    # Nothing else under reqiba/.
    want_tags = {train_tag(k) for k in METRIC_KEYS} | {rolling_tag(k) for k in METRIC_KEYS} | {EPISODES_TAG}
    assert {t for t in scalars if t.startswith("reqiba/")} == want_tags


def layout_from_run(acc: EventAccumulator) -> layout_pb2.Layout:
    (event,) = acc.Tensors("custom_scalars__config__")
    layout = layout_pb2.Layout()
    layout.ParseFromString(event.tensor_proto.string_val[0])
    return layout


def layout_proto_to_dict(layout: layout_pb2.Layout) -> dict[str, dict[str, list[Any]]]:
    return {c.title: {ch.title: ["Multiline", list(ch.multiline.tag)] for ch in c.chart} for c in layout.category}


@pytest.mark.parametrize("vec_cls", [DummyVecEnv, SubprocVecEnv])
def test_two_envs_every_episode_logged_once_with_env_values(
    tmp_path: Any, vec_cls: type, tiny_dqn: Callable[..., DQN]
) -> None:
    n_envs, window = 2, 3
    venv = vec_cls([make_recorded_env for _ in range(n_envs)])
    try:
        model = tiny_dqn(venv, str(tmp_path))
        callback = ReqibaMetricsCallback(rolling_window=window)
        model.learn(total_timesteps=n_envs * T * 4, callback=callback, log_interval=1)
        records = venv.get_attr("records")
    finally:
        venv.close()
    assert [len(r) for r in records] == [4, 4]
    assert callback.episodes == 8 and callback.skipped_episodes == 0
    check_run(read_run(str(tmp_path)), records, n_envs, window)
    last = [rec["summary"] for env_records in zip(*records, strict=True) for rec in env_records][-window:]
    assert callback.rolling_means["throughput"] == pytest.approx(np.mean([s["throughput"] for s in last]))


def test_dashboard_layout_in_run_names_existing_tags(tmp_path: Any, tiny_dqn: Callable[..., DQN]) -> None:
    venv = DummyVecEnv([make_recorded_env])
    model = tiny_dqn(venv, str(tmp_path))
    model.learn(total_timesteps=T * 4, callback=ReqibaMetricsCallback(rolling_window=5), log_interval=1)
    acc = read_run(str(tmp_path))
    layout = layout_proto_to_dict(layout_from_run(acc))
    assert layout == reqiba_layout(5, ("rollout/exploration_rate",), ("train/loss",), reference_run=True)
    board = layout[BOARD_TITLE]
    charts = {title.split(" ")[0] + ("/rolling" if "mean of last" in title else ""): c[1] for title, c in board.items()}
    # the closest BS is the run closest_bs under the same tags (its own colour), not a second tag of this run
    assert charts["throughput"] == ["reqiba/throughput$"]
    assert charts["handover"] == ["reqiba/handover_rate_per_min$"]
    both = reqiba_layout(5, reference_run=False)[BOARD_TITLE]["throughput per episode (bit/s/Hz): agent vs closest BS"]
    assert both[1] == ["reqiba/throughput$", "reqiba/closest_throughput$"]
    assert charts["normalised/rolling"] == ["reqiba/normalised_throughput$", "reqiba/rolling/normalised_throughput$"]
    assert charts["exploration"] == ["rollout/exploration_rate$"]
    assert charts["loss"] == ["train/loss$"]
    scalars = acc.Tags()["scalars"]
    assert missing_tags(layout, scalars) == []
    assert set(layout_tags(layout)) <= set(scalars)
    # The check can fail: a tag the run lacks is reported, and the anchors stop prefix matches.
    assert missing_tags({"X": {"c": ["Multiline", ["reqiba/nope$"]]}}, scalars) == ["reqiba/nope$"]
    assert missing_tags({"X": {"c": ["Multiline", ["reqiba/through$"]]}}, scalars) == ["reqiba/through$"]


def test_layout_follows_algorithm(tiny_dqn: Callable[..., DQN]) -> None:
    env = gym.make("Reqiba-v0", **ENV_KWARGS)
    ppo = PPO("MultiInputPolicy", env, n_steps=T, batch_size=T, device="cpu")
    dqn = tiny_dqn(env, None)
    assert algorithm_tags(dqn) == (("rollout/exploration_rate",), ("train/loss",))
    assert algorithm_tags(ppo) == ((), ("train/loss",))
    board = reqiba_layout(100, *algorithm_tags(ppo))[BOARD_TITLE]
    assert "exploration rate" not in board and board["loss"] == ["Multiline", ["train/loss$"]]
    assert "mean of last 100 episodes" in " ".join(board)
    with pytest.raises(ValueError, match="rolling_window=0"):
        ReqibaMetricsCallback(rolling_window=0)
    with pytest.raises(ValueError, match="metric key='reward'"):
        train_tag("reward")


def test_without_tensorboard_records_through_logger(tmp_path: Any, tiny_dqn: Callable[..., DQN]) -> None:
    """CSV-only logger: at each dump the last episode's values and the rolling means are in the row."""
    venv = DummyVecEnv([make_recorded_env])
    model = tiny_dqn(venv, None)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    callback = ReqibaMetricsCallback(rolling_window=2)
    model.learn(total_timesteps=T * 3, callback=callback, log_interval=1)
    (records,) = venv.get_attr("records")
    with open(tmp_path / "progress.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get(train_tag("throughput"))]
    assert len(rows) == len(records) == 3
    for n, (row, rec) in enumerate(zip(rows, records, strict=True)):
        assert int(row["time/total_timesteps"]) == rec["end_step"]
        for key in METRIC_KEYS:
            assert float(row[train_tag(key)]) == pytest.approx(rec["summary"][key], rel=1e-12)
            window = [r["summary"][key] for r in records[max(0, n - 1) : n + 1]]
            assert float(row[rolling_tag(key)]) == pytest.approx(np.mean(window), rel=1e-12)
        assert float(row[EPISODES_TAG]) == n + 1


def test_truncated_episode_is_skipped_and_bad_summary_rejected(tmp_path: Any, tiny_dqn: Callable[..., DQN]) -> None:
    env = gym.make("Reqiba-v0", **ENV_KWARGS)
    model = tiny_dqn(env, None)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    callback = ReqibaMetricsCallback()
    callback.init_callback(model)
    callback.on_training_start({}, {})
    callback.update_locals({"dones": np.array([True]), "infos": [{"TimeLimit.truncated": True}]})
    with pytest.warns(UserWarning, match="without info"):
        assert callback.on_step()
    assert callback.skipped_episodes == 1 and callback.episodes == 0
    assert all(math.isnan(v) for v in callback.rolling_means.values())
    bad = {k: 1.0 for k in METRIC_KEYS if k != "closest_rate"}
    callback.update_locals({"dones": np.array([True]), "infos": [{EPISODE_INFO_KEY: bad}]})
    with pytest.raises(ValueError, match="closest_rate"):
        callback.on_step()


def test_train_writes_the_closest_bs_as_its_own_run_hparams_and_eval_charts(tmp_path) -> None:
    """``train`` with an evaluation callback: the agent's run holds the HParams session and the board with the
    evaluation charts; the closest BS's figures are the run ``closest_bs`` under the agent's tag names (drawn
    in their own colour), equal to the agent run's ``closest_*`` tags."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from reqiba_sb3 import ReqibaConfig
    from reqiba_sb3.callbacks import ReqibaEvalCallback
    from reqiba_sb3.callbacks.dashboard import REFERENCE_RUN, layout_tags
    from reqiba_sb3.training import train

    config = ReqibaConfig(episode_steps=10)
    evaluation = ReqibaEvalCallback(eval_seeds=[5], eval_freq=20, env_kwargs=config.to_dict())
    train(
        config,
        preset_name="fast",
        episodes=4,
        tensorboard_log=tmp_path,
        tb_log_name="run",
        overrides={"learning_starts": 10, "batch_size": 8},
        callbacks=[evaluation],
    )
    agent = EventAccumulator(str(tmp_path / "run_1"), size_guidance={"tensors": 0, "scalars": 0})
    agent.Reload()
    reference = EventAccumulator(str(tmp_path / "run_1" / REFERENCE_RUN), size_guidance={"scalars": 0})
    reference.Reload()
    mine = {t: [e.value for e in agent.Scalars(t)] for t in agent.Tags()["scalars"]}
    theirs = {t: [e.value for e in reference.Scalars(t)] for t in reference.Tags()["scalars"]}
    assert theirs["reqiba/throughput"] == mine["reqiba/closest_throughput"] and len(theirs["reqiba/throughput"]) == 4
    assert theirs["reqiba/rolling/handover_rate_per_min"] == mine["reqiba/rolling/closest_handover_rate_per_min"]
    assert theirs["reqiba/throughput"] != mine["reqiba/throughput"]
    assert "eval/throughput" in mine  # the evaluation ran, its tags are on the board
    assert theirs["eval/throughput"] == mine["eval/closest_throughput"] and len(theirs["eval/throughput"]) == 2
    plugins = agent.PluginTagToContent("hparams")
    assert set(plugins) >= {"_hparams_/experiment", "_hparams_/session_start_info"}
    start = plugins["_hparams_/session_start_info"]
    assert b"fast" in start and b"candidate_rule" in start and b"gamma" in start
    assert b"eval/throughput" in plugins["_hparams_/experiment"]
    board = layout_proto_to_dict(layout_from_run(agent))[BOARD_TITLE]
    assert "evaluation: mean throughput over the seeds, agent vs closest BS" in board
    from reqiba_sb3.callbacks.metrics import ReqibaMetricsCallback

    tags = layout_tags(ReqibaMetricsCallback(eval_charts=True).layout)
    assert "reqiba/closest_throughput" not in tags and "reqiba/throughput" in tags
