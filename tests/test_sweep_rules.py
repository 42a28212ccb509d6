"""Learned variants as (interference, candidate_rule) pairs: settings, planning, and an aggregation that
compares a variant trained under the predicted-SINR rule only with baselines played on its own config's
episodes (hand-computed records and a tiny real sweep)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.baselines import CandidateOptimum, Episode
from reqiba_sb3.cli.main import main
from reqiba_sb3.evaluation import episode_metrics, scheme_ids, scheme_label
from reqiba_sb3.experiments import PointStore, SweepSettings, aggregate_value, default_learned, plan_points, run_sweeps

TINY = ReqibaConfig(episode_steps=6, n_interferers=10)
HYPER = {"batch_size": 8, "learning_starts": 10, "buffer_size": 100}
PRED = "predicted_sinr"


def test_default_learned_variants_and_interference_settings() -> None:
    assert SweepSettings().learned == (("ipnn", "paper"), ("none", "paper"), ("raw", "paper"), ("ipnn", PRED))
    assert default_learned(PRED) == (("ipnn", PRED), ("none", PRED), ("raw", PRED))
    assert SweepSettings(base=TINY.replace(candidate_rule=PRED)).learned == default_learned(PRED)
    mixed = SweepSettings(interference=("raw", ("none", PRED), ["ipnn", "paper"]))
    assert mixed.interference == (("raw", "paper"), ("none", PRED), ("ipnn", "paper"))
    assert SweepSettings(interference=()).learned == ()
    for bad, match in (
        (("ipnn", ("ipnn", "best")), r"\('ipnn', 'best'\) is not a mode"),
        (("ipnn", ("ipnn", "paper")), r"repeated variant"),
        (("cnn",), r"'cnn' is not a mode of \['ipnn', 'none', 'raw'\]"),
        ((("ipnn", PRED, "x"),), r"is not a mode"),
        ("ipnn", r"expected a list of modes"),
    ):
        with pytest.raises(ValueError, match=match):
            SweepSettings(interference=bad)


def test_points_of_each_rule_run_on_their_own_config() -> None:
    settings = SweepSettings(
        base=TINY,
        preset="fast",
        episodes=4,
        last_k=2,
        eval_episodes=2,
        seeds=(0, 1),
        interference=("ipnn", ("ipnn", PRED)),
        schemes=("closest", "optimum"),
        overrides=HYPER,
    )
    specs = plan_points(TINY.replace(uav_height_m=50.0), settings)
    train = [s for s in specs if s.kind == "train"]
    assert [(s.params["interference"], s.config["candidate_rule"], s.params["seed"]) for s in train] == [
        ("ipnn", "paper", 0),
        ("ipnn", "paper", 1),
        ("ipnn", PRED, 0),
        ("ipnn", PRED, 1),
    ]
    baselines = [s for s in specs if s.kind != "train"]
    assert [(s.kind, s.config["candidate_rule"]) for s in baselines] == [
        ("baselines_online", "paper"),
        ("baselines_online", "paper"),
        ("baselines_heldout", "paper"),
        ("baselines_online", PRED),
        ("baselines_online", PRED),
        ("baselines_heldout", PRED),
    ]
    for paper, pred in zip(baselines[:3], baselines[3:], strict=True):
        assert paper.params == pred.params and paper.digest != pred.digest  # same schemes, other config
        assert pred.group == f"candidate_rule={PRED},episode_steps=6,n_interferers=10,uav_height_m=50"
        assert {**pred.config, "candidate_rule": "paper"} == paper.config


def rec(scheme, thr, closest, optimum=math.nan, rule="paper", episode=7, protocol="online"):
    return {
        "scheme": scheme,
        "protocol": protocol,
        "candidate_rule": rule,
        "train_seed": 0,
        "episode": episode,
        "throughput": thr,
        "rate": thr,
        "handovers": 1.0,
        "handover_rate_per_min": 6.0,
        "mean_sinr_db": 1.0,
        "steps": 6.0,
        "closest_throughput": closest,
        "optimum_throughput": optimum,
    }


# One training episode (seed 0, episode 7) played under both rules: the same world, but another initial
# association under the predicted-SINR rule, so closest BS and the optimum score differently there.
RECORDS = [
    rec("ddqn_ipnn", 20.0, 10.0),
    rec("closest", 10.0, 10.0, 40.0),
    rec("genie_greedy", 20.0, 10.0, 40.0),
    rec("optimum", 40.0, 10.0, 40.0),
    rec("ddqn_ipnn_predicted_sinr", 24.0, 8.0, rule=PRED),
    rec("closest", 8.0, 8.0, 32.0, PRED),
    rec("genie_greedy", 30.0, 8.0, 32.0, PRED),
    rec("optimum_candidates", 30.0, 8.0, 32.0, PRED),
    rec("optimum", 32.0, 8.0, 32.0, PRED),
]


def test_aggregation_compares_each_rule_with_its_own_episodes() -> None:
    rows = {r["scheme"]: r for r in aggregate_value(RECORDS)}
    assert list(rows) == [
        "ddqn_ipnn",
        "ddqn_ipnn_predicted_sinr",
        "closest",
        "genie_greedy",
        "genie_greedy_predicted_sinr",
        "optimum_candidates_predicted_sinr",
        "optimum",
    ]
    assert list(rows) == [s for s in scheme_ids() if s in rows]  # the one table order
    paper, pred = rows["ddqn_ipnn"], rows["ddqn_ipnn_predicted_sinr"]
    assert paper["normalised_throughput_mean_of_ratios"] == 2.0 and paper["fraction_of_optimum_mean_of_ratios"] == 0.5
    assert (
        pred["normalised_throughput_mean_of_ratios"] == 3.0
        and pred["fraction_of_optimum_mean_of_ratios"] == 24.0 / 32.0
    )
    assert pred["candidate_rule"] == PRED and pred["label"] == "REQIBA (predicted-SINR candidates)"
    bound = rows["optimum_candidates_predicted_sinr"]
    assert (
        bound["label"] == "Optimum (predicted-SINR candidates)"
        and bound["normalised_throughput_mean_of_ratios"] == 3.75
    )
    assert rows["genie_greedy_predicted_sinr"]["label"] == "Genie greedy (predicted-SINR candidates)"
    # the scenario's baselines are the paper rule's; the other rule's only serve as references
    assert rows["closest"]["throughput_mean"] == 10.0 and rows["optimum"]["throughput_mean"] == 40.0
    by_genie = {r["scheme"]: r for r in aggregate_value(RECORDS, reference="genie_greedy")}
    assert by_genie["ddqn_ipnn_predicted_sinr"]["normalised_throughput_mean_of_ratios"] == 24.0 / 30.0
    assert by_genie["ddqn_ipnn"]["normalised_throughput_mean_of_ratios"] == 1.0
    # a scenario whose own rule is the predicted one: its closest and optimum rows are that rule's
    own = {r["scheme"]: r for r in aggregate_value(RECORDS, candidate_rule=PRED)}
    assert own["closest"]["throughput_mean"] == 8.0 and own["optimum"]["throughput_mean"] == 32.0
    assert "genie_greedy" in own and own["genie_greedy"]["candidate_rule"] == "paper"  # a bound keeps its rule
    # episodes of one config are still checked against each other
    with pytest.raises(RuntimeError, match=r"episode \('predicted_sinr', 'online', 0, 7\).*not the same"):
        aggregate_value([*RECORDS, rec("random", 5.0, 9.0, 32.0, PRED)])


def test_labels_of_every_scheme_id() -> None:
    labels = {s: scheme_label(s) for s in scheme_ids()}
    assert labels["ddqn_ipnn"] == "REQIBA (IPNN+DDQN)" and labels["ddqn_raw"] == "DDQN (With Int.)"
    assert labels["ddqn_none_predicted_sinr"] == "DDQN (No Int., predicted-SINR candidates)"
    assert labels["optimum_candidates"] == "Optimum (candidates)" and labels["closest"] == "Closest BS"
    assert len(set(labels.values())) == len(labels)  # every id has its own label
    assert scheme_label("my_model") == "my_model"


@pytest.fixture(scope="module")
def two_rule_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("rules")
    settings = SweepSettings(
        base=TINY,
        preset="fast",
        episodes=4,
        last_k=2,
        eval_episodes=2,
        interference=("none", ("none", PRED)),
        schemes=("closest", "genie_greedy", "optimum_candidates", "optimum"),
        overrides=HYPER,
        tensorboard=False,
        save_models=False,
    )
    report = run_sweeps(
        ["height"], values={"height": [50]}, settings=settings, out_dir=out, workers=1, plot=False, log=lambda _: None
    )
    return out, settings, report


def test_tiny_sweep_with_both_rules(two_rule_sweep) -> None:
    out, settings, report = two_rule_sweep
    assert len(report.ran) == 2 + 2 * 2  # two trainings, online + held-out baselines per rule
    with open(out / "height.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    expected = [
        "ddqn_none",
        "ddqn_none_predicted_sinr",
        "closest",
        "genie_greedy",
        "genie_greedy_predicted_sinr",
        "optimum_candidates",
        "optimum_candidates_predicted_sinr",
        "optimum",
    ]
    assert [(r["protocol"], r["scheme"]) for r in rows] == [(p, s) for p in ("online", "heldout") for s in expected]
    assert {r["scheme"] for r in rows if r["candidate_rule"] == PRED} == {s for s in expected if s.endswith(PRED)}
    assert all(float(r["fraction_of_optimum_mean_of_ratios"]) <= 1.0 + 1e-12 for r in rows)
    md = (out / "height.md").read_text()
    assert "DDQN (No Int., predicted-SINR candidates)" in md and "Optimum (predicted-SINR candidates)" in md
    # the predicted-rule variant is normalised by closest BS on the predicted-rule config's own episodes
    store = PointStore(out)
    specs = plan_points(TINY.replace(uav_height_m=50.0), settings)
    train = next(s for s in specs if s.kind == "train" and s.config["candidate_rule"] == PRED)
    online = next(s for s in specs if s.kind == "baselines_online" and s.config["candidate_rule"] == PRED)
    mine = [r for r in store.load(train).records if r["protocol"] == "online"][2:]
    closest = {r["episode"]: r["throughput"] for r in store.load(online).records if r["scheme"] == "closest"}
    row = next(r for r in rows if r["scheme"] == "ddqn_none_predicted_sinr" and r["protocol"] == "online")
    expected_ratio = sum(r["throughput"] for r in mine) / sum(closest[r["episode"]] for r in mine)
    assert float(row["normalised_throughput_ratio_of_means"]) == pytest.approx(expected_ratio, rel=1e-12)
    assert json.loads(store.path(train).read_text())["spec"]["config"]["candidate_rule"] == PRED


def test_cli_interference_pairs_plan(capsys, tmp_path) -> None:
    args = [
        "sweep",
        "height",
        "--values",
        "50",
        "--preset",
        "fast",
        "--episodes",
        "4",
        "--last-k",
        "2",
        "--eval-episodes",
        "2",
        "--interference",
        "ipnn",
        f"ipnn:{PRED}",
        "--schemes",
        "closest",
        "--env",
        "episode_steps=6",
        "--out-dir",
        str(tmp_path),
        "--plan",
    ]
    assert main(args) == 0
    lines = [line.split()[-1] for line in capsys.readouterr().out.splitlines()]
    assert len(lines) == 2 + 2 * 2
    assert (
        sum(
            line.startswith(f"candidate_rule={PRED},episode_steps=6,uav_height_m=50/train_ipnn_seed0_")
            for line in lines
        )
        == 1
    )
    with pytest.raises(SystemExit):
        main([*args[:-1], "--interference", "ipnn:best", "--plan"])


def test_predicted_rule_episodes_differ_and_stay_matched(two_rule_sweep) -> None:
    """The two rules' candidate sets really differ on the held-out episodes, and each rule's candidate-set
    bound in the point files is the optimum over that rule's own candidates (recomputed on its own episodes);
    the sweep (which checks every episode's closest-BS throughput across the schemes matched on it) ran."""
    out, settings, _ = two_rule_sweep
    store = PointStore(out)
    config = TINY.replace(uav_height_m=50.0)
    seeds = range(settings.eval_seed, settings.eval_seed + settings.eval_episodes)
    for s in plan_points(config, settings):
        if s.kind != "baselines_heldout":
            continue
        rule = s.config["candidate_rule"]
        stored = {r["episode"]: r["throughput"] for r in store.load(s).records if r["scheme"] == "optimum_candidates"}
        for seed in seeds:
            ep = Episode.from_seed(config.replace(candidate_rule=rule), seed)
            value = episode_metrics(ep.scenario, CandidateOptimum().associate(ep), ep.initial_bs).throughput
            assert stored[seed] == pytest.approx(value, rel=1e-12)
    for seed in seeds:
        paper = Episode.from_seed(config, seed).scenario.candidate_ids
        predicted = Episode.from_seed(config.replace(candidate_rule=PRED), seed).scenario.candidate_ids
        assert not np.array_equal(paper, predicted)


def test_candidate_table_divides_by_the_optimum_of_the_same_episodes(two_rule_sweep) -> None:
    from reqiba_sb3.experiments.sweep.candidate_table import Row, candidate_table

    out, settings, _ = two_rule_sweep
    rows = (Row("learned", PRED, "ddqn_none_predicted_sinr"), Row("bound", PRED, "optimum_candidates"))
    table = candidate_table(out, "height", settings, values=[50], rows=rows, ratios=False)
    store = PointStore(out)
    recs = [
        r
        for s in plan_points(TINY.replace(uav_height_m=50.0), settings)
        if s.config["candidate_rule"] == PRED
        for r in store.load(s).records
        if r["protocol"] == "heldout"
    ]

    def mean(scheme, key="throughput"):
        return np.mean([r[key] for r in recs if r["scheme"] == scheme])

    learned = mean("ddqn_none_predicted_sinr") / mean("optimum")
    lines = table.splitlines()
    handovers = mean("ddqn_none_predicted_sinr", "handover_rate_per_min")
    assert lines[0].startswith("throughput / optimum (ratio of means) per value")
    assert lines[4].startswith(f"| learned | {learned:.3f} [") and lines[4].endswith(f"] | {handovers:.1f} |")
    assert lines[5].startswith(f"| bound | {mean('optimum_candidates') / mean('optimum'):.3f}")
    assert 0.0 < learned <= 1.0 + 1e-12
