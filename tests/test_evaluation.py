"""Evaluation: the metric function equals the env's own episode summary, hand-computed metrics,
statistics, determinism, confidence intervals, aggregation and the trained-model scheme."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import pytest

from reqiba_sb3 import DoubleDQN, ReqibaConfig
from reqiba_sb3.baselines import Closest, Episode, PolicyScheme, make_baseline, make_env, rollout_slots
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.envs import Scenario
from reqiba_sb3.evaluation import (
    EPISODE_COLUMNS,
    SUMMARY_COLUMNS,
    ModelScheme,
    aggregate_records,
    episode_metrics,
    evaluate_schemes,
    load_model,
    mean_ci,
    served_sinr,
    summarise,
)
from reqiba_sb3.model_files import save_model

SMALL = ReqibaConfig(area_m=3000.0, episode_steps=30, n_interferers=40)


class StrongestUnlessServing(PolicyScheme):
    """An observation-driven test policy whose choice depends on the current association."""

    name: ClassVar[str] = "sticky_strongest"

    def predict(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        serving = np.flatnonzero(observation["serving"] > 0.5)
        if serving.size and observation["signal_power_dbm"][serving[0]] > observation["signal_power_dbm"].max() - 3.0:
            return int(serving[0])  # stay unless another candidate is 3 dB stronger
        return int(np.argmax(observation["signal_power_dbm"]))


SUMMARY_KEYS = ("throughput", "rate", "handovers", "handover_rate_per_min", "mean_sinr_db", "steps")


def assert_same_as_env(metrics: dict[str, float], summary: dict[str, float]) -> None:
    for key in SUMMARY_KEYS:
        assert metrics[key] == pytest.approx(summary[key], rel=1e-12, abs=1e-12), key


@pytest.mark.parametrize("tau", (0.0, 0.5, 1.0))
def test_metrics_equal_the_env_summary_for_stepped_schemes(tau: float) -> None:
    cfg = SMALL.replace(handover_penalty=tau)
    env = make_env(cfg)
    handovers = 0.0
    for seed in range(3):
        ep = Episode.from_seed(cfg, seed, env)
        policy = StrongestUnlessServing().rollout(ep)
        handovers += policy.summary["handovers"]
        assert_same_as_env(episode_metrics(ep.scenario, policy.bs_ids, ep.initial_bs).to_dict(), policy.summary)
        strongest_slot = np.full(ep.n_steps, cfg.n_candidates // 2)  # omni_sinr under the paper's rule
        for slots in (strongest_slot, *(make_baseline(n).select_slots(ep) for n in ("random", "genie_greedy"))):
            rollout = rollout_slots(ep, slots)
            assert_same_as_env(episode_metrics(ep.scenario, rollout.bs_ids, ep.initial_bs).to_dict(), rollout.summary)
            assert float(np.sum(rollout.rewards)) == pytest.approx(rollout.summary["throughput"])
    assert handovers > 0  # the association-dependent policy did hand over


def test_closest_reference_equals_the_env_closest_totals() -> None:
    env = make_env(SMALL)
    for seed in range(3):
        ep = Episode.from_seed(SMALL, seed, env)
        summary = rollout_slots(ep, np.zeros(ep.n_steps, dtype=int)).summary
        m = episode_metrics(ep.scenario, Closest().associate(ep), ep.initial_bs)
        assert m.throughput == pytest.approx(summary["closest_throughput"], rel=1e-12)
        assert m.rate == pytest.approx(summary["closest_rate"], rel=1e-12)
        assert m.handovers == summary["closest_handovers"]


def test_served_sinr_equals_the_directional_sinr_matrix() -> None:
    ep = Episode.from_seed(SMALL, 4)
    sc = ep.scenario
    seq = np.random.default_rng(0).integers(sc.n_bs, size=sc.n_steps)
    expected = sc.directional_sinr()[np.arange(sc.n_steps), seq]
    assert np.allclose(served_sinr(sc, seq), expected, rtol=1e-12, atol=0.0)


def test_hand_computed_metrics() -> None:
    # UAV at the origin (dgamma = 70 m, all LoS); A at 60 m with an empty sector, B at 170 m with C
    # (400 m, straight behind B) in its sector. Two steps hovering; step_s = 2 s.
    cfg = ReqibaConfig(
        area_m=2000.0,
        building_density_per_km2=1.0,
        building_coverage=0.01,
        episode_steps=2,
        step_s=2.0,
        uav_speed_mps=0.0,
        n_candidates=2,
        n_interferers=2,
        handover_penalty=0.25,
        initial_association="closest",
    )
    bs = np.array([[60.0, 0.0], [0.0, 170.0], [0.0, 400.0]])
    sc = Scenario.from_arrays(cfg, bs, np.zeros((2, 2)), np.zeros((2, 2)))

    def power(r: float) -> float:
        s = math.sin(math.atan(70.0 / r))
        mu = math.sin(4 * math.pi * s) ** 2 / (8 * math.sin(math.pi / 2 * s) ** 2)
        return 40.0 * mu * 10 ** (-3.84) * (r * r + 70.0**2) ** (-2.1 / 2)

    eta = 16 * math.pi / math.radians(45.0) ** 2
    sinr_a = eta * power(60.0) / 8e-13
    sinr_b = eta * power(170.0) / (eta * power(400.0) + 8e-13)
    m = episode_metrics(sc, np.array([1, 0]), initial_bs=0)  # A -> B (handover) -> A (handover)
    assert m.throughput == pytest.approx(0.25 * math.log2(1 + sinr_b) + 0.25 * math.log2(1 + sinr_a), rel=1e-9)
    assert m.rate == pytest.approx(math.log2(1 + sinr_b) + math.log2(1 + sinr_a), rel=1e-9)
    assert m.handovers == 2
    assert m.handover_rate_per_min == pytest.approx(60.0 * 2 / (2 * 2.0))
    assert m.mean_sinr_db == pytest.approx(5 * math.log10(sinr_a) + 5 * math.log10(sinr_b), rel=1e-9)
    stay = episode_metrics(sc, np.array([0, 0]), initial_bs=0)
    assert stay.handovers == 0 and stay.throughput == pytest.approx(2 * math.log2(1 + sinr_a), rel=1e-9)
    free = episode_metrics(sc, np.array([1, 1]), initial_bs=None)  # no initial association: no penalty
    assert free.handovers == 0 and free.throughput == pytest.approx(2 * math.log2(1 + sinr_b), rel=1e-9)
    with pytest.raises(ValueError, match=r"bs_ids must have shape \(2,\)"):
        episode_metrics(sc, np.array([0]), 0)
    with pytest.raises(ValueError, match=r"ids \[3\] outside the allowed 0..2"):
        episode_metrics(sc, np.array([0, 3]), 0)
    with pytest.raises(ValueError, match="initial_bs=7 is invalid"):
        episode_metrics(sc, np.array([0, 0]), 7)
    with pytest.raises(ValueError, match="handover_penalty=2"):
        episode_metrics(sc, np.array([0, 0]), 0, handover_penalty=2)


def t_quantile_of(values: list[float], level: float = 0.95) -> float:
    """The Student-t quantile mean_ci used: its half-width over the standard error."""
    x = np.asarray(values)
    return mean_ci(x, level)[1] / (np.std(x, ddof=1) / math.sqrt(x.size))


def test_student_t_quantiles_and_mean_ci() -> None:
    table = {1: 12.7062047, 2: 4.3026527, 5: 2.5705818, 10: 2.2281389, 30: 2.0422725, 1000: 1.9623391}
    for df, q in table.items():  # published two-sided 95% t quantiles
        assert t_quantile_of([float(i % 7) for i in range(df + 1)]) == pytest.approx(q, rel=1e-6)
    assert t_quantile_of([1.0, 5.0, 2.0, 8.0], level=0.99) == pytest.approx(5.8409093, rel=1e-6)
    x = [1.0, 2.0, 3.0, 4.0]  # mean 2.5, sd sqrt(5/3)
    mean, half = mean_ci(x)
    assert mean == 2.5 and half == pytest.approx(3.1824463 * math.sqrt(5 / 3) / 2, rel=1e-6)
    assert math.isnan(mean_ci([3.0])[1]) and mean_ci([3.0, math.nan])[0] == 3.0
    with pytest.raises(ValueError, match="level=1.5"):
        mean_ci(x, level=1.5)


def test_aggregate_records_by_hand() -> None:
    base = dict(rate=1.0, handovers=1, mean_sinr_db=0.0, steps=10)
    records = [
        dict(base, scheme="a", seed=0, throughput=2.0, handover_rate_per_min=6.0, closest_throughput=1.0,
             optimum_throughput=4.0),
        dict(base, scheme="a", seed=1, throughput=4.0, handover_rate_per_min=12.0, closest_throughput=4.0,
             optimum_throughput=5.0),
        dict(base, scheme="b", seed=0, throughput=1.0, handover_rate_per_min=0.0, closest_throughput=1.0,
             optimum_throughput=math.nan),
    ]  # fmt: skip
    rows = aggregate_records(records)
    assert [r["scheme"] for r in rows] == ["a", "b"]
    a = rows[0]
    assert a["episodes"] == 2 and a["throughput_mean"] == 3.0 and a["handover_rate_per_min_mean"] == 9.0
    # ratios of means over the same episodes: 6 / 9 of the optimum, 6 / 5 of the closest BS
    assert a["fraction_of_optimum_ratio_of_means"] == pytest.approx(6 / 9)
    assert a["normalised_throughput_ratio_of_means"] == pytest.approx(6 / 5)
    # the extras: per-episode ratios 2/4, 4/5 and 2/1, 4/4
    assert a["fraction_of_optimum_mean_of_ratios"] == pytest.approx(0.65)
    assert a["normalised_throughput_mean_of_ratios"] == 1.5 and a["normalised_throughput_median_of_ratios"] == 1.5
    # bootstrap over the 2 episodes: means 2, 3, 3, 4 -> the 95% interval spans 2..4
    assert (a["throughput_mean_ci95_low"], a["throughput_mean_ci95_high"]) == (2.0, 4.0)
    assert a["fraction_of_optimum_ratio_of_means_ci95_low"] == pytest.approx(2 / 4)
    assert a["fraction_of_optimum_ratio_of_means_ci95_high"] == pytest.approx(4 / 5)
    b = rows[1]
    assert math.isnan(b["fraction_of_optimum_ratio_of_means"]) and math.isnan(b["fraction_of_optimum_mean_of_ratios"])
    assert b["throughput_mean_ci95_low"] == b["throughput_mean"] == b["throughput_mean_ci95_high"] == 1.0
    assert set(a) == set(SUMMARY_COLUMNS)


def test_evaluation_is_deterministic_and_consistent() -> None:
    schemes = ["closest", "random", "genie_greedy", "optimum"]
    first = evaluate_schemes(SMALL, schemes, range(10, 14))
    again = evaluate_schemes(SMALL, schemes, range(10, 14))
    assert first.records == again.records and first.rows == again.rows
    other = evaluate_schemes(SMALL, schemes, range(20, 24))
    assert first.values("random", "throughput").tolist() != other.values("random", "throughput").tolist()
    assert set(first.records[0]) == set(EPISODE_COLUMNS)
    assert np.all(first.values("closest", "normalised_throughput") == 1.0)
    assert np.all(first.values("optimum", "fraction_of_optimum") == 1.0)
    frac = first.values("genie_greedy", "fraction_of_optimum")
    assert np.all((frac > 0) & (frac <= 1.0))
    # the reference columns are the same episode's closest and optimum totals
    assert np.array_equal(first.values("random", "closest_throughput"), first.values("closest", "throughput"))
    assert np.array_equal(first.values("random", "optimum_throughput"), first.values("optimum", "throughput"))
    env = make_env(SMALL)
    for seed, closest in zip(range(10, 14), first.values("closest", "throughput"), strict=True):
        ep = Episode.from_seed(SMALL, seed, env)
        summary = rollout_slots(ep, np.zeros(ep.n_steps, dtype=int)).summary
        assert closest == pytest.approx(summary["closest_throughput"], rel=1e-12)


def test_confidence_intervals_shrink_with_more_episodes() -> None:
    few = evaluate_schemes(SMALL, ["omni_sinr", "random"], range(100, 104), optimum=False)
    many = evaluate_schemes(SMALL, ["omni_sinr", "random"], range(100, 136), optimum=False)
    for scheme in ("omni_sinr", "random"):
        for key in ("normalised_throughput_ratio_of_means", "throughput_mean", "handover_rate_per_min_mean"):
            small, large = (r.row(scheme)[f"{key}_ci95_high"] - r.row(scheme)[f"{key}_ci95_low"] for r in (many, few))
            assert small < 0.7 * large, (scheme, key)  # 9x the episodes: 1/3 in theory
            assert many.row(scheme)[f"{key}_ci95_low"] <= many.row(scheme)[key] <= many.row(scheme)[f"{key}_ci95_high"]
    assert math.isnan(few.row("random")["fraction_of_optimum_ratio_of_means"])  # optimum=False


def test_evaluate_schemes_bad_input() -> None:
    with pytest.raises(ValueError, match="unknown baseline 'best'"):
        evaluate_schemes(SMALL, ["best"], [0])
    with pytest.raises(ValueError, match="unique"):
        evaluate_schemes(SMALL, ["closest", "closest"], [0])
    with pytest.raises(ValueError, match="seeds must be distinct"):
        evaluate_schemes(SMALL, ["closest"], [1, 1])
    with pytest.raises(ValueError, match="seeds is empty"):
        evaluate_schemes(SMALL, ["closest"], [])
    relabelled = evaluate_schemes(SMALL, {"near": "closest", "rnd": make_baseline("random", seed=2)}, [0])
    assert relabelled.schemes == ("near", "rnd")


def test_policy_rollout_is_checked_against_the_env() -> None:
    result = evaluate_schemes(SMALL, [StrongestUnlessServing(), "closest"], range(3), optimum=False)
    env = make_env(SMALL)
    for seed, value in zip(range(3), result.values("sticky_strongest", "throughput"), strict=True):
        assert value == pytest.approx(
            StrongestUnlessServing().rollout(Episode.from_seed(SMALL, seed, env)).summary["throughput"]
        )


def test_trained_model_scheme(tmp_path, untrained_dqn: Callable[[gym.Env], DoubleDQN]) -> None:
    cfg = SMALL.replace(n_interferers=8)
    model = untrained_dqn(make_env(cfg))
    path = save_model(model, tmp_path / "tiny.zip")
    scheme = ModelScheme.from_file(path)
    assert scheme.label == "tiny"
    env = make_env(cfg)
    ep = Episode.from_seed(cfg, 3, env)
    rollout = scheme.rollout(ep)
    assert_same_as_env(episode_metrics(ep.scenario, rollout.bs_ids, ep.initial_bs).to_dict(), rollout.summary)
    obs, _ = ep.reset()  # the loaded model acts exactly like the saved one
    for t in range(ep.n_steps):
        action = int(model.predict(obs, deterministic=True)[0])
        assert action == rollout.slots[t]
        obs, *_ = env.step(action)
    result = evaluate_schemes(cfg, [scheme, "closest"], [3], optimum=False)
    assert result.values("tiny", "throughput")[0] == pytest.approx(rollout.summary["throughput"])
    with pytest.raises(ReqibaFileError, match="model file not found"):
        load_model(tmp_path / "missing.zip")
    with pytest.raises(ValueError, match="trained on observations"):
        scheme.rollout(Episode.from_seed(SMALL, 0))  # n_interferers differs
    with pytest.raises(ValueError, match="predict"):
        ModelScheme(object())


def test_summarise_takes_ratios_per_training_seed_then_their_mean() -> None:
    def rec(thr: float, closest: float, opt: float) -> dict[str, float]:
        return dict(throughput=thr, rate=thr, handovers=1, handover_rate_per_min=6.0, mean_sinr_db=0.0,
                    closest_throughput=closest, optimum_throughput=opt)  # fmt: skip

    # seed 0: 1 + 3 over closest 1 + 1 -> 2, over optima 2 + 6 -> 0.5; seed 1: 10 + 10 over 20 + 20 -> 0.5,
    # over optima 10 + 30 -> 0.5; pooling every episode would give 24 / 42 of the closest BS
    seed0 = [rec(1.0, 1.0, 2.0), rec(3.0, 1.0, 6.0)]
    seed1 = [rec(10.0, 20.0, 10.0), rec(10.0, 20.0, 30.0)]
    row = summarise([seed0, seed1], shared_episodes=False)
    assert row["episodes"] == 2
    assert row["normalised_throughput_ratio_of_means"] == pytest.approx((2.0 + 0.5) / 2)
    assert row["fraction_of_optimum_ratio_of_means"] == pytest.approx(0.5)
    assert row["throughput_mean"] == pytest.approx((2.0 + 10.0) / 2)
    # the extra, named as such: per-episode ratios 1, 3 and 0.5, 0.5 -> per seed 2 and 0.5 -> 1.25
    assert row["normalised_throughput_mean_of_ratios"] == pytest.approx(1.25)
    # seeds drawn, then episodes: seed 1 drawn twice gives 0.5; seed 0 twice with both draws of episode 2, 3
    assert row["normalised_throughput_ratio_of_means_ci95_low"] == pytest.approx(0.5)
    assert 2.0 <= row["normalised_throughput_ratio_of_means_ci95_high"] <= 3.0
    # a baseline's seeds kept (resample_groups=False): the interval never reaches a seed-1-only replicate
    kept = summarise([seed0, seed1], resample_groups=False)
    assert kept["normalised_throughput_ratio_of_means_ci95_low"] > 0.5
    with pytest.raises(ValueError, match="different episode counts"):
        summarise([seed0, seed1[:1]])
