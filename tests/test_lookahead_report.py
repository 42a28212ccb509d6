"""The look-ahead table by the summary rule, on records made by hand (no training)."""

from __future__ import annotations

import math

import pytest

from reqiba_sb3.experiments.lookahead_report import TABLE_COLUMNS, table_rows


def _record(seed: int, agent: list[float], greedy: list[float], optimum: list[float]) -> dict:
    def scores(thr: list[float], ho: float) -> dict:
        return {
            "throughput": thr,
            "fraction": [t / o for t, o in zip(thr, optimum, strict=True)],
            "handovers_per_min": [ho] * 2,
        }

    return {
        "case": "h100_q0", "uav_height_m": 100.0, "turn_probability": 0.0, "train_seed": seed,
        "held_out": {"agent": scores(agent, 6.0), "ipnn_sinr": scores(greedy, 10.0),
                     "lookahead_planner": scores(optimum, 5.0)},
        "held_out_optimum_throughput": optimum,
        "online_throughput": agent, "online_optimum_throughput": optimum, "online_handovers_per_min": [7.0, 7.0],
        "online_fraction": [t / o for t, o in zip(agent, optimum, strict=True)],
    }  # fmt: skip


def test_ratio_of_means_per_seed_then_the_mean_over_seeds() -> None:
    optimum, greedy = [100.0, 300.0], [90.0, 270.0]  # ipnn_sinr: 0.9 of the optimum on both episodes
    # seed 0: 99 + 297 over 400 -> 99%; seed 1: 50 + 300 over 400 -> 87.5% (its mean of ratios: 75%)
    records = [_record(0, [99.0, 297.0], greedy, optimum), _record(1, [50.0, 300.0], greedy, optimum)]
    (row,) = table_rows(records)
    assert list(row) == list(TABLE_COLUMNS)
    assert row["agent_pct"] == pytest.approx(100 * (0.99 + 0.875) / 2, abs=0.005)
    assert row["agent_min_seed_pct"] == pytest.approx(87.5)
    assert row["agent_pct_mean_of_ratios"] == pytest.approx(100 * (0.99 + 0.75) / 2, abs=0.005)
    assert row["ipnn_sinr_pct"] == pytest.approx(90.0) and row["planner_pct"] == pytest.approx(100.0)
    # agent / ipnn_sinr, ratio of means per seed: 396 / 360 and 350 / 360, then their mean, minus 1
    assert row["agent_over_ipnn_sinr_pct"] == pytest.approx(100 * ((396 + 350) / 720 - 1), abs=0.005)
    assert row["agent_pct_ci95_low"] <= row["agent_pct"] <= row["agent_pct_ci95_high"]
    assert row["agent_pct_ci95_low"] < 88.0 and row["agent_pct_ci95_high"] > 98.0  # the seeds differ: wide
    assert row["agent_ho_per_min"] == 6.0 and row["agent_online_ho_per_min"] == 7.0
    assert row["train_seeds"] == "0 1"
    assert row["agent_online_pct"] == row["agent_pct"]  # the same episodes here
    assert row["agent_online_pct_mean_of_ratios"] == row["agent_pct_mean_of_ratios"]
    # records completed on their held-out episodes only: the online ratio of means stays empty, the extra not
    for r in records:
        del r["online_throughput"]
    (held_out_only,) = table_rows(records)
    assert math.isnan(held_out_only["agent_online_pct"]) and held_out_only["agent_pct"] == row["agent_pct"]
    assert held_out_only["agent_online_pct_mean_of_ratios"] == row["agent_online_pct_mean_of_ratios"]
