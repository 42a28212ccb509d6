"""Several training seeds per sweep point: the pooled rows' ``training_seeds`` and bootstrap CIs over
seeds and episodes (hand-computed records), and ``<sweep>_per_seed.csv`` of a tiny 2-seed sweep."""

from __future__ import annotations

import csv
import json
import math

import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.experiments import SweepSettings, run_sweeps
from reqiba_sb3.experiments.sweep.aggregation import (
    PER_SEED_COLUMNS,
    SWEEP_COLUMNS,
    aggregate_value,
    aggregate_value_per_seed,
)


def rec(scheme, seed, episode, thr, closest, protocol="online", handover_rate=6.0):
    return {
        "scheme": scheme,
        "protocol": protocol,
        "candidate_rule": "paper",
        "train_seed": seed,
        "episode": episode,
        "throughput": thr,
        "rate": thr,
        "handovers": handover_rate / 6.0,
        "handover_rate_per_min": handover_rate,
        "mean_sinr_db": 0.0,
        "steps": 10.0,
        "closest_throughput": closest,
        "optimum_throughput": 50.0,
    }


# Two seeds, one online episode each (each seed's own training episode) and the same held-out episode.
RECORDS = [
    rec("ddqn_ipnn", 0, 7, 10.0, 10.0, handover_rate=3.0),
    rec("ddqn_ipnn", 1, 7, 30.0, 10.0, handover_rate=9.0),
    rec("closest", 0, 7, 10.0, 10.0),
    rec("closest", 1, 7, 10.0, 10.0),
    rec("optimum", 0, 7, 50.0, 10.0),
    rec("optimum", 1, 7, 50.0, 10.0),
    rec("ddqn_ipnn", 0, 900, 12.0, 8.0, "heldout"),
    rec("ddqn_ipnn", 1, 900, 20.0, 8.0, "heldout"),
    rec("closest", None, 900, 8.0, 8.0, "heldout"),
    rec("optimum", None, 900, 40.0, 8.0, "heldout"),
]


def test_pooled_rows_count_seeds_and_their_ci_spans_the_seeds() -> None:
    rows = {(r["protocol"], r["scheme"]): r for r in aggregate_value(RECORDS)}
    learned = rows[("online", "ddqn_ipnn")]
    assert learned["training_seeds"] == 2 and learned["episodes"] == 1  # per seed
    assert learned["throughput_mean"] == 20.0 and learned["normalised_throughput_ratio_of_means"] == 2.0
    # one episode per seed: drawing 2 of the 2 seeds gives 10, 20 or 30 (1/4, 1/2, 1/4): the CI is the seeds
    assert (learned["throughput_mean_ci95_low"], learned["throughput_mean_ci95_high"]) == (10.0, 30.0)
    assert (
        learned["normalised_throughput_ratio_of_means_ci95_low"],
        learned["normalised_throughput_ratio_of_means_ci95_high"],
    ) == (1, 3)
    assert (
        learned["normalised_throughput_mean_of_ratios_ci95_low"],
        learned["normalised_throughput_mean_of_ratios_ci95_high"],
    ) == (1, 3)
    assert (learned["handover_rate_per_min_mean_ci95_low"], learned["handover_rate_per_min_mean_ci95_high"]) == (3, 9)
    held = rows[("heldout", "ddqn_ipnn")]
    assert held["training_seeds"] == 2 and (held["throughput_mean_ci95_low"], held["throughput_mean_ci95_high"]) == (
        12.0,
        20.0,
    )
    assert (
        held["normalised_throughput_ratio_of_means_ci95_low"],
        held["normalised_throughput_ratio_of_means_ci95_high"],
    ) == (1.5, 2.5)
    # baselines: deterministic given the episodes, resampled within each seed's episodes only
    for key in (("online", "closest"), ("online", "optimum"), ("heldout", "optimum")):
        row = rows[key]
        assert row["training_seeds"] is None
        assert row["throughput_mean_ci95_low"] == row["throughput_mean"] == row["throughput_mean_ci95_high"]
    assert set(SWEEP_COLUMNS) >= set(learned)


def test_ratios_of_means_are_per_seed_then_averaged_over_the_seeds() -> None:
    records = [
        rec("ddqn_ipnn", 0, 7, 10.0, 5.0),
        rec("closest", 0, 7, 5.0, 5.0),
        rec("ddqn_ipnn", 1, 7, 30.0, 20.0),
        rec("closest", 1, 7, 20.0, 20.0),
    ]
    row = next(r for r in aggregate_value(records) if r["scheme"] == "ddqn_ipnn")
    # seed 0: 10 / 5 = 2, seed 1: 30 / 20 = 1.5 -> 1.75 (pooling would give 40 / 25 = 1.6)
    assert row["normalised_throughput_ratio_of_means"] == pytest.approx(1.75)
    assert row["fraction_of_optimum_ratio_of_means"] == pytest.approx((10 / 50 + 30 / 50) / 2)


def test_per_seed_rows_summarise_each_seed() -> None:
    rows = aggregate_value_per_seed(RECORDS)
    got = [(r["protocol"], r["scheme"], r["training_seed"], r["throughput_mean"]) for r in rows]
    assert got == [
        ("online", "ddqn_ipnn", 0, 10.0),
        ("online", "ddqn_ipnn", 1, 30.0),
        ("online", "closest", 0, 10.0),
        ("online", "closest", 1, 10.0),
        ("online", "optimum", 0, 50.0),
        ("online", "optimum", 1, 50.0),
        ("heldout", "ddqn_ipnn", 0, 12.0),
        ("heldout", "ddqn_ipnn", 1, 20.0),
        ("heldout", "closest", None, 8.0),
        ("heldout", "optimum", None, 40.0),
    ]
    assert (
        rows[1]["normalised_throughput_ratio_of_means"] == 3.0 and rows[1]["fraction_of_optimum_ratio_of_means"] == 0.6
    )
    assert set(rows[0]) == set(PER_SEED_COLUMNS) - {"sweep", "parameter", "value"}


def test_unequal_episode_counts_per_seed_are_a_bug() -> None:
    extra = [*RECORDS, rec("ddqn_ipnn", 1, 8, 30.0, 10.0), rec("closest", 1, 8, 10.0, 10.0)]
    with pytest.raises(RuntimeError, match="different episode counts"):
        aggregate_value(extra)


def read_csv(path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.integration
def test_two_seed_sweep_writes_one_row_per_seed(tmp_path) -> None:
    settings = SweepSettings(
        base=ReqibaConfig(episode_steps=8, n_interferers=10),
        preset="fast",
        episodes=5,
        last_k=3,
        eval_episodes=2,
        seeds=(0, 1),
        interference=("ipnn",),
        schemes=("closest", "optimum"),
        overrides={"batch_size": 8, "learning_starts": 16, "buffer_size": 200},
        tensorboard=False,
        save_models=False,
    )
    report = run_sweeps(
        ["height"], values={"height": [60]}, settings=settings, out_dir=tmp_path, workers=1, log=lambda _: None
    )
    assert report.results[0].paths["per_seed_csv"] == tmp_path / "height_per_seed.csv"
    per_seed = read_csv(tmp_path / "height_per_seed.csv")
    assert list(per_seed[0]) == [*PER_SEED_COLUMNS, "package_version", "commit", "settings_hash"]
    keys = [(r["protocol"], r["scheme"], r["training_seed"]) for r in per_seed]
    assert keys == [
        ("online", "ddqn_ipnn", "0"),
        ("online", "ddqn_ipnn", "1"),
        ("online", "closest", "0"),
        ("online", "closest", "1"),
        ("online", "optimum", "0"),
        ("online", "optimum", "1"),
        ("heldout", "ddqn_ipnn", "0"),
        ("heldout", "ddqn_ipnn", "1"),
        ("heldout", "closest", ""),
        ("heldout", "optimum", ""),
    ]
    for r in per_seed:
        assert int(r["episodes"]) == (3 if r["protocol"] == "online" else 2)
    # a seed's row is the mean of that seed's own episodes, read back from its point file
    for seed in (0, 1):
        (point,) = (tmp_path / "points").rglob(f"train_ipnn_seed{seed}_*.json")
        records = json.loads(point.read_text())["records"]
        online = [r["throughput"] for r in records if r["protocol"] == "online"][-3:]
        by_key = {(r["protocol"], r["scheme"], r["training_seed"]): r for r in per_seed}
        row = by_key[("online", "ddqn_ipnn", str(seed))]
        assert float(row["throughput_mean"]) == pytest.approx(sum(online) / 3, rel=1e-12)
    pooled = {(r["protocol"], r["scheme"]): r for r in read_csv(tmp_path / "height.csv")}
    for protocol in ("online", "heldout"):
        row = pooled[(protocol, "ddqn_ipnn")]
        seeds = [
            float(r["throughput_mean"]) for r in per_seed if (r["protocol"], r["scheme"]) == (protocol, "ddqn_ipnn")
        ]
        assert row["training_seeds"] == "2" and float(row["throughput_mean"]) == pytest.approx(sum(seeds) / 2)
        low, high = float(row["throughput_mean_ci95_low"]), float(row["throughput_mean_ci95_high"])
        assert low <= float(row["throughput_mean"]) <= high and math.isfinite(high - low)
        assert pooled[(protocol, "closest")]["training_seeds"] == ""


def test_plots_shade_the_learned_schemes_ci() -> None:
    from matplotlib.collections import PolyCollection

    from reqiba_sb3.experiments.sweep.definitions import SWEEPS
    from reqiba_sb3.experiments.sweep.plots import _figure

    rows = [{**r, "value": v} for v in (20.0, 50.0) for r in aggregate_value(RECORDS) if r["protocol"] == "online"]
    column = "normalised_throughput_ratio_of_means"
    fig = _figure(SWEEPS["height"], rows, ["ddqn_ipnn", "closest"], column, column, "y", "t", True)
    (band,) = [c for c in fig.axes[0].collections if isinstance(c, PolyCollection)]  # the learned scheme only
    ys = band.get_paths()[0].vertices[:, 1]
    assert (ys.min(), ys.max()) == (1.0, 3.0)  # its CI bounds at both values


def test_variant_seeds_plan_fewer_seeds_for_some_variants() -> None:
    from reqiba_sb3.experiments import plan_points

    settings = SweepSettings(
        preset="fast",
        seeds=(0, 1, 2),
        interference=("ipnn", "none", ("ipnn", "predicted_sinr")),
        variant_seeds={"none": (0,), ("ipnn", "predicted_sinr"): [3, 4]},
        schemes=("closest",),
    )
    assert settings.seeds_of(("ipnn", "paper")) == (0, 1, 2) and settings.seeds_of(("none", "paper")) == (0,)
    assert settings.online_seeds("paper") == (0, 1, 2) and settings.online_seeds("predicted_sinr") == (3, 4)
    specs = plan_points(ReqibaConfig(), settings)
    got = [(s.kind, s.config["candidate_rule"], s.params.get("interference"), s.params.get("seed")) for s in specs]
    assert got == [
        ("train", "paper", "ipnn", 0),
        ("train", "paper", "ipnn", 1),
        ("train", "paper", "ipnn", 2),
        ("train", "paper", "none", 0),
        ("train", "predicted_sinr", "ipnn", 3),
        ("train", "predicted_sinr", "ipnn", 4),
        ("baselines_online", "paper", None, 0),
        ("baselines_online", "paper", None, 1),
        ("baselines_online", "paper", None, 2),
        ("baselines_heldout", "paper", None, None),
        ("baselines_online", "predicted_sinr", None, 3),
        ("baselines_online", "predicted_sinr", None, 4),
        ("baselines_heldout", "predicted_sinr", None, None),
    ]
    assert settings.budget_text().endswith("3 seeds (ddqn_none: 1; ddqn_ipnn_predicted_sinr: 2)")
    for bad, match in (
        ({"raw": (0,)}, r"names 'raw', which is not a learned variant"),
        ({"none": ()}, r"expected at least one seed"),
        ({"none": (1, 1)}, r"all distinct"),
        ({"none": "0"}, r"expected a list of seeds"),
        ({"none": (0,), ("none", "paper"): (1,)}, r"twice"),
    ):
        with pytest.raises(ValueError, match=match):
            SweepSettings(interference=("ipnn", "none"), variant_seeds=bad)


def test_variant_seeds_on_the_command_line(capsys) -> None:
    from reqiba_sb3.cli.main import main

    args = ["sweep", "height", "--values", "20", "--preset", "fast", "--plan", "--out-dir", "/nonexistent"]
    assert main([*args, "--seeds", "0", "1", "--interference", "ipnn", "none", "--variant-seeds", "none=1"]) == 0
    planned = capsys.readouterr().out
    assert "train_ipnn_seed1_" in planned and "train_none_seed1_" in planned and "train_none_seed0_" not in planned
    assert main([*args, "--variant-seeds", "none=a"]) == 2
    assert "--variant-seeds 'none=a' is invalid: expected MODE[:RULE]=SEED,SEED,..." in capsys.readouterr().err
