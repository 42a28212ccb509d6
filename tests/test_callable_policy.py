"""Your own policy in the evaluation: a function ``policy(observation, info) -> slot`` and an SB3 model
handed to ``evaluate_schemes`` directly are played and scored like the baselines they reproduce."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from reqiba_sb3 import DoubleDQN, ReqibaConfig
from reqiba_sb3.baselines import CallablePolicy, make_env
from reqiba_sb3.evaluation import ModelScheme, evaluate_schemes

SMALL = ReqibaConfig(area_m=3000.0, episode_steps=30, n_interferers=40)
SEEDS = range(5, 9)


def always_first(observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
    return 0  # slot 0 is the closest BS under the paper's candidate rule


def best_true_sinr(observation: dict[str, np.ndarray], info: dict[str, Any]) -> np.intp:
    return np.argmax(info["candidate_sinr"])  # a NumPy integer: what argmax returns


def test_functions_reproduce_the_baselines_they_implement() -> None:
    result = evaluate_schemes(
        SMALL, {"mine": always_first, "genie": best_true_sinr, "closest": "closest", "gg": "genie_greedy"}, SEEDS
    )
    for column in ("throughput", "handovers", "mean_sinr_db", "fraction_of_optimum"):
        assert np.array_equal(result.values("mine", column), result.values("closest", column)), column
        assert np.array_equal(result.values("genie", column), result.values("gg", column)), column
    # not a tautology: the two policies differ from each other on these episodes
    assert not np.array_equal(result.values("mine", "throughput"), result.values("genie", "throughput"))


def test_a_function_without_label_is_named_after_itself_and_sees_every_decision() -> None:
    calls: list[tuple[int, int]] = []
    starts: list[int] = []

    def counting(observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        calls.append((len(starts), int(observation["final_step"][0])))
        return 5  # the strongest candidate

    scheme = CallablePolicy(counting, on_episode_start=lambda episode: starts.append(episode.seed))
    result = evaluate_schemes(SMALL, [scheme, always_first, "omni_sinr"], SEEDS, optimum=False)
    assert result.schemes == ("counting", "always_first", "omni_sinr")
    assert starts == list(SEEDS)
    assert len(calls) == len(SEEDS) * SMALL.episode_steps
    finals = [c for c in calls if c[1] == 1]
    assert [episode for episode, _ in finals] == [1, 2, 3, 4]  # one final decision per episode, the last one
    # slot 5 = the strongest BS by omni power = omni_sinr under the paper's rule
    assert np.array_equal(result.values("counting", "throughput"), result.values("omni_sinr", "throughput"))


@pytest.mark.parametrize("bad", [10, -1, 2.0, True, "3", None, np.array([1, 2])])
def test_a_returned_value_that_is_not_a_slot_is_refused_by_name(bad: object) -> None:
    def broken(observation: dict[str, np.ndarray], info: dict[str, Any]) -> object:
        return bad

    with pytest.raises(ValueError, match=r"policy 'broken' returned .*: expected an int slot in 0\.\.9"):
        evaluate_schemes(SMALL, [broken], [0], optimum=False)


def test_what_is_not_a_scheme_is_refused() -> None:
    with pytest.raises(ValueError, match="is not callable"):
        CallablePolicy(3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"scheme 42 is not a registered name.*allowed names \['angle'"):
        evaluate_schemes(SMALL, [42], [0])
    with pytest.raises(ValueError, match="unique"):
        evaluate_schemes(SMALL, [always_first, always_first], [0])


def test_an_sb3_model_is_played_as_a_model_scheme(untrained_dqn: Callable[[gym.Env], DoubleDQN]) -> None:
    cfg = SMALL.replace(n_interferers=8)
    model = untrained_dqn(make_env(cfg))
    direct = evaluate_schemes(cfg, {"net": model}, SEEDS, optimum=False)
    wrapped = evaluate_schemes(cfg, [ModelScheme(model, "net")], SEEDS, optimum=False)
    by_hand = evaluate_schemes(cfg, {"net": lambda o, i: model.predict(o, deterministic=True)[0]}, SEEDS, optimum=False)
    for other in (wrapped, by_hand):
        for column in ("throughput", "handovers", "mean_sinr_db"):
            assert np.array_equal(direct.values("net", column), other.values("net", column)), column
    # a model whose envs say its scenario refuses the episodes of another one, naming the field
    with pytest.raises(ValueError, match="uav_height_m"):
        evaluate_schemes(cfg.replace(uav_height_m=50.0), {"net": model}, [0], optimum=False)
