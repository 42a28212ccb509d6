"""The look-ahead planner (docs/lookahead.md): the receding-horizon DP against brute force and against
the exact optimum's DP on each window, its horizon, and its measured gain over ipnn_sinr."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from reqiba_sb3.baselines import BASELINES, Episode, IpnnSinr, LookaheadPlanner, make_env, optimal_association
from reqiba_sb3.baselines.lookahead_planner import DEFAULT_HORIZON, receding_horizon
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.evaluation import episode_metrics, scheme_label


def best_window_value(window: np.ndarray, tau: float, serving: int, first: int | None = None) -> float:
    """Brute force: the best penalised total of a window (K, N) from ``serving`` (starting with ``first`` if given)."""
    steps, n = window.shape
    best = -np.inf
    for seq in itertools.product(range(n), repeat=steps):
        if first is not None and seq[0] != first:
            continue
        prev, value = serving, 0.0
        for k, j in enumerate(seq):
            value += window[k, j] * (1.0 if j == prev else tau)
            prev = j
        best = max(best, value)
    return best


CASES = [(6, 1, 3, 0.5), (6, 3, 3, 0.5), (5, 4, 4, 0.25), (7, 2, 2, 0.0), (4, 3, 3, 1.0)]


@pytest.mark.parametrize(("steps", "horizon", "n", "tau"), CASES)
def test_each_decision_starts_a_best_plan_brute_force(steps: int, horizon: int, n: int, tau: float) -> None:
    rng = np.random.default_rng(steps * 10 + horizon)
    rates = rng.uniform(0, 4, size=(steps, horizon, n)).round(1)  # rounding makes ties
    out = receding_horizon(rates, tau, initial=0)
    serving = 0
    for t in range(steps):
        best = best_window_value(rates[t], tau, serving)
        assert best_window_value(rates[t], tau, serving, first=int(out[t])) == pytest.approx(best, abs=1e-12)
        if best_window_value(rates[t], tau, serving, first=serving) >= best - 1e-12:
            assert out[t] == serving  # ties: stay
        serving = int(out[t])


def test_it_equals_re_planning_with_the_optimum_dp_on_every_window() -> None:
    rng = np.random.default_rng(5)
    rates = rng.uniform(0, 10, size=(30, 6, 12))
    tau = 0.5
    out = receding_horizon(rates, tau, initial=3)
    serving = 3
    for t in range(30):
        plan = optimal_association(rates[t], tau, serving)  # the exact DP of the optimum over the window
        assert out[t] == plan[0]
        serving = int(plan[0])


def test_horizon_one_is_the_penalty_aware_greedy() -> None:
    rng = np.random.default_rng(2)
    rates = rng.uniform(0, 10, size=(20, 1, 5))
    out = receding_horizon(rates, 0.5, initial=0)
    serving = 0
    for t in range(20):
        gain = 0.5 * rates[t, 0]
        gain[serving] = rates[t, 0, serving]
        expected = serving if gain[serving] >= gain.max() else int(np.argmax(gain))
        assert out[t] == expected
        serving = expected


def test_the_horizon_comes_from_the_scheme_then_the_scenario() -> None:
    assert BASELINES["lookahead_planner"] is LookaheadPlanner
    assert scheme_label("lookahead_planner") == "Look-ahead planner (all BSs)"
    plain = Episode.from_seed(ReqibaConfig(episode_steps=10), 0)
    ahead = Episode.from_seed(ReqibaConfig(episode_steps=10, lookahead_steps=4), 0)
    assert LookaheadPlanner().horizon_for(plain) == DEFAULT_HORIZON
    assert LookaheadPlanner().horizon_for(ahead) == 4
    assert LookaheadPlanner(horizon=3).horizon_for(ahead) == 3
    with pytest.raises(ValueError, match=r"horizon=0 is invalid: allowed None or an integer >= 1"):
        LookaheadPlanner(horizon=0)


def test_the_planner_beats_ipnn_sinr_with_fewer_handovers_on_fixed_episodes() -> None:
    """Table I at 100 m, 6 episodes: 99.7-99.9% of the optimum against ipnn_sinr's ~95-96% (docs/lookahead.md)."""
    cfg = ReqibaConfig(uav_height_m=100.0)
    env = make_env(cfg)
    totals = np.zeros((3, 2))
    for seed in range(70_000, 70_006):
        ep = Episode.from_seed(cfg, seed, env)
        for row, scheme in enumerate((LookaheadPlanner(), IpnnSinr())):
            m = episode_metrics(ep.scenario, scheme.associate(ep), ep.initial_bs, cfg.handover_penalty)
            totals[row] += (m.throughput, m.handovers)
        best = optimal_association(ep.rates, cfg.handover_penalty, ep.initial_bs)
        totals[2] += (episode_metrics(ep.scenario, best, ep.initial_bs, cfg.handover_penalty).throughput, 0)
    planner, greedy, optimum = totals
    assert planner[0] >= 0.99 * optimum[0], planner[0] / optimum[0]
    assert planner[0] > 1.02 * greedy[0], (planner[0], greedy[0])
    assert planner[1] < greedy[1]
    assert planner[0] <= optimum[0] + 1e-9
