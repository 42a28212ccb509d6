"""The online protocol's premise: a training run's episode sequence is reproducible from its seed alone.

A fresh env reset with the training seed and then reset again once per episode draws the same
scenarios (and initial associations) as the training env did, whatever actions the agent took,
because the env draws randomness at reset only.
"""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.baselines import Closest
from reqiba_sb3.envs import ReqibaEnv
from reqiba_sb3.evaluation import episode_metrics
from reqiba_sb3.experiments import training_episodes
from reqiba_sb3.training import train

CONFIG = ReqibaConfig(episode_steps=8, n_interferers=20, turn_probability=0.5)


class EpisodeRecorder(BaseCallback):
    """Records, for every training episode, its world (BS positions, trajectory), initial BS and chosen BSs."""

    def __init__(self) -> None:
        super().__init__()
        self.episodes: list[dict] = []
        self._bs: list[int] = []

    def _on_step(self) -> bool:
        env = self.training_env.envs[0].unwrapped
        if not self._bs:  # first step of an episode: the env still holds its world (auto-reset comes at the end)
            self.episodes.append(
                {
                    "bs_xy": env.scenario.bs_xy.copy(),
                    "trajectory": env.scenario.trajectory.copy(),
                    "initial_bs": env.initial_bs,
                }
            )
        self._bs.append(int(self.locals["infos"][0]["bs_id"]))
        if self.locals["dones"][0]:
            self.episodes[-1]["bs_ids"] = np.array(self._bs)
            self._bs = []
        return True


@pytest.mark.parametrize("interference", ["ipnn", "none"])
def test_training_episodes_replay_the_training_run(interference) -> None:
    recorder = EpisodeRecorder()
    result = train(
        CONFIG,
        episodes=6,
        preset_name="fast",
        interference=interference,
        seed=11,
        callbacks=[recorder],
        overrides={"batch_size": 8, "learning_starts": 10, "buffer_size": 200},
    )
    assert len(recorder.episodes) == len(result.episodes) == 6
    replayed = list(training_episodes(CONFIG, 11, range(6)))
    assert [e.seed for e in replayed] == list(range(6))
    for seen, summary, episode in zip(recorder.episodes, result.episodes, replayed, strict=True):
        np.testing.assert_array_equal(episode.scenario.bs_xy, seen["bs_xy"])
        np.testing.assert_array_equal(episode.scenario.trajectory, seen["trajectory"])
        assert episode.initial_bs == seen["initial_bs"]
        # the agent's own BS sequence, scored on the replayed world, gives the env's numbers exactly
        mine = episode_metrics(episode.scenario, seen["bs_ids"], episode.initial_bs)
        assert mine.throughput == pytest.approx(summary["throughput"], rel=1e-12)
        assert mine.handovers == summary["handovers"]
        closest = episode_metrics(episode.scenario, Closest().associate(episode), episode.initial_bs)
        assert closest.throughput == pytest.approx(summary["closest_throughput"], rel=1e-12)
    # a subset of indices gives the same episodes
    subset = list(training_episodes(CONFIG, 11, [4, 2]))
    assert [e.seed for e in subset] == [2, 4]
    np.testing.assert_array_equal(subset[1].scenario.bs_xy, replayed[4].scenario.bs_xy)


def test_steps_draw_no_env_randomness() -> None:
    """Two envs with the same seed, stepped with different actions, draw the same next scenarios."""
    a, b = ReqibaEnv(CONFIG), ReqibaEnv(CONFIG)
    rng = np.random.default_rng(0)
    a.reset(seed=5)
    b.reset(seed=5)
    first = a.scenario.bs_xy.copy()
    for _ in range(3):
        for _t in range(CONFIG.episode_steps):
            a.step(0)
            b.step(int(rng.integers(CONFIG.n_candidates)))
        a.reset()
        b.reset()
        np.testing.assert_array_equal(a.scenario.bs_xy, b.scenario.bs_xy)
        np.testing.assert_array_equal(a.scenario.grid.heights_m, b.scenario.grid.heights_m)
        np.testing.assert_array_equal(a.scenario.headings, b.scenario.headings)
        assert a.initial_bs == b.initial_bs
    # the worlds do change from episode to episode and from seed to seed (the checks above are not vacuous)
    c = ReqibaEnv(CONFIG)
    c.reset(seed=6)
    for other in (a.scenario.bs_xy, c.scenario.bs_xy):
        assert other.shape != first.shape or not np.array_equal(other, first)
