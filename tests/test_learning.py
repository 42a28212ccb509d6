"""Learning: on fixed seeds, the trained greedy policy measurably beats baselines on held-out episodes.

The CI-sized test trains 25 episodes (2500 env steps, ~1000 gradient steps on batches of 64; ~6 s
on an idle core, 25-37 s on the loaded 2-core machine) and requires the greedy policy's held-out
throughput to beat closest-BS association by 20% (:data:`CLOSEST_MARGIN`, ratio of means over the
same 10 held-out episodes). Closest BS itself scores 1.0, and the trivial policies stay far below:
always the strongest slot (highest omni power) 0.71, random 0.27 (the myopic genie, which knows
the true SINR, scores 1.53). The trained policy, with training seeds 0, 1 and 2: 1.50, 1.38 and
1.54, so the margin holds for every seed, not just the one the test uses.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.envs import EPISODE_INFO_KEY
from reqiba_sb3.training import train

HELD_OUT = range(50_000, 50_010)


def greedy_summaries(model, config: ReqibaConfig, seeds) -> list[dict[str, float]]:
    env = gym.make("Reqiba-v0", **config.to_dict())
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        out.append(info[EPISODE_INFO_KEY])
    return out


def random_summaries(config: ReqibaConfig, seeds) -> list[dict[str, float]]:
    env = gym.make("Reqiba-v0", **config.to_dict())
    rng = np.random.default_rng(0)
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(int(rng.integers(config.n_candidates)))
            done = terminated or truncated
        out.append(info[EPISODE_INFO_KEY])
    return out


#: Ratio of means (trained / closest BS, same held-out episodes) the CI-sized training must reach.
CLOSEST_MARGIN = 1.2


@pytest.mark.integration
def test_short_training_beats_closest_bs_and_random_on_held_out_seeds() -> None:
    config = ReqibaConfig()
    result = train(
        config,
        episodes=25,
        preset_name="fast",
        seed=0,
        overrides={"learning_starts": 500, "batch_size": 64, "train_freq": 2, "exploration_decay": 0.85},
    )
    trained = greedy_summaries(result.model, config, HELD_OUT)
    random = random_summaries(config, HELD_OUT)
    t = np.array([s["throughput"] for s in trained])
    r = np.array([s["throughput"] for s in random])
    closest = np.array([s["closest_throughput"] for s in trained])
    assert t.sum() / closest.sum() >= CLOSEST_MARGIN, t.sum() / closest.sum()  # closest BS scores 1.0
    assert r.sum() / closest.sum() < CLOSEST_MARGIN  # a trivial policy fails this test
    assert t.mean() > 2.0 * r.mean(), (t.mean(), r.mean())
    assert np.mean(t > r) >= 0.9  # episode by episode, not just on average
    ho_trained = np.mean([s["handover_rate_per_min"] for s in trained])
    ho_random = np.mean([s["handover_rate_per_min"] for s in random])
    assert ho_trained < 0.5 * ho_random


def best_slot_summaries(config: ReqibaConfig, seeds) -> list[dict[str, float]]:
    """Always slot 0: under the predicted-SINR rule, the BS with the highest predicted SINR (``ipnn_sinr``)."""
    env = gym.make("Reqiba-v0", **config.to_dict())
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(0)
            done = terminated or truncated
        out.append(info[EPISODE_INFO_KEY])
    return out


@pytest.mark.integration
def test_short_training_over_predicted_candidates_beats_closest_twice_over() -> None:
    """REQIBA over the predicted-SINR candidates, same CI-sized training: held-out throughput at least 2x
    closest BS (the paper's rule caps REQIBA near 1.7x, closest scores 1.0, random 0.33), at least the
    greedy best-predicted slot's (2.40) with no more handovers than it (10.7/min). Training seeds 0, 1, 2
    gave 2.407, 2.413, 2.415 with 10.7, 6.7, 6.7 handovers/min."""
    config = ReqibaConfig(candidate_rule="predicted_sinr")
    result = train(
        config,
        episodes=25,
        preset_name="fast",
        seed=0,
        overrides={"learning_starts": 500, "batch_size": 64, "train_freq": 2, "exploration_decay": 0.85},
    )
    trained = greedy_summaries(result.model, config, HELD_OUT)
    greedy = best_slot_summaries(config, HELD_OUT)
    random = random_summaries(config, HELD_OUT)
    closest = sum(s["closest_throughput"] for s in trained)
    t, g, r = (sum(s["throughput"] for s in x) for x in (trained, greedy, random))
    assert t / closest >= 2.0, t / closest
    assert r / closest < 1.0  # a trivial policy over the same candidates fails
    assert t >= 0.99 * g, (t, g)
    ho = [np.mean([s["handover_rate_per_min"] for s in x]) for x in (trained, greedy)]
    assert ho[0] <= ho[1], ho


@pytest.mark.slow
def test_trained_reqiba_beats_closest_bs_by_30_percent_at_100_m() -> None:
    config = ReqibaConfig(uav_height_m=100.0)
    result = train(config, preset_name="fast", seed=0)
    trained = greedy_summaries(result.model, config, range(60_000, 60_100))
    ratios = np.array([s["normalised_throughput"] for s in trained])
    t = np.array([s["throughput"] for s in trained])
    c = np.array([s["closest_throughput"] for s in trained])
    # the normalised throughput (mean of per-episode ratios, docs/model.md §8) and the robust ratio of means
    assert ratios.mean() >= 1.3, ratios.mean()
    assert t.mean() / c.mean() >= 1.3, t.mean() / c.mean()
