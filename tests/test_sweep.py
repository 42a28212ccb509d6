"""``reqiba sweep``: a tiny sweep's CSV/Markdown/PNG outputs, the aggregation (hand-computed), HParams,
and clear errors on bad inputs."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import re

import numpy as np
import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.cli.main import main
from reqiba_sb3.common.provenance import PROVENANCE_COLUMNS, settings_hash
from reqiba_sb3.experiments import (
    SWEEP_COLUMNS,
    SWEEPS,
    PointStore,
    SweepSettings,
    aggregate_value,
    plan_points,
    run_sweeps,
)

TINY_CONFIG = ReqibaConfig(episode_steps=10, n_interferers=20)
TINY_HYPER = {"batch_size": 16, "learning_starts": 20, "buffer_size": 500}
SCHEMES = ("closest", "omni_sinr", "ipnn_only", "random", "optimum")


def tiny_settings(**changes) -> SweepSettings:
    kwargs = dict(
        base=TINY_CONFIG,
        preset="fast",
        episodes=6,
        last_k=4,
        eval_episodes=3,
        seeds=(0,),
        interference=("ipnn", "none"),
        schemes=SCHEMES,
        overrides=TINY_HYPER,
    )
    kwargs.update(changes)
    return SweepSettings(**kwargs)


def read_csv(path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    logs: list[str] = []
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        report = run_sweeps(
            ["height"],
            values={"height": [50, 150]},
            settings=tiny_settings(),
            out_dir=out,
            workers=1,
            log=logs.append,
            progress=True,
        )
    logs.append(f"stderr: {err.getvalue()}")
    return out, report, logs


@pytest.mark.integration
def test_tiny_sweep_outputs(tiny_sweep) -> None:
    out, report, _ = tiny_sweep
    rows = read_csv(out / "height.csv")
    assert list(rows[0]) == [*SWEEP_COLUMNS, *PROVENANCE_COLUMNS]
    # the provenance: one settings hash on every row and in the Markdown, its settings in the record
    record = json.loads((out / "height.provenance.json").read_text())
    assert {r["settings_hash"] for r in rows} == {record["settings_hash"]}
    assert record["settings_hash"] == settings_hash(record["settings"], record["behaviour"])
    assert record["settings"]["values"] == [50.0, 150.0] and record["settings"]["points"]
    assert (out / "height.md").read_text().rstrip().endswith(f"settings hash {record['settings_hash']}.")
    schemes = ["ddqn_ipnn", "ddqn_none", *SCHEMES]
    # one row per value x protocol x scheme, values and schemes in order
    assert [(float(r["value"]), r["protocol"], r["scheme"]) for r in rows] == [
        (v, p, s) for v in (50.0, 150.0) for p in ("online", "heldout") for s in schemes
    ]
    assert {r["sweep"] for r in rows} == {"height"} and {r["parameter"] for r in rows} == {"uav_height_m"}
    for r in rows:
        assert int(r["episodes"]) == (4 if r["protocol"] == "online" else 3)  # last K x 1 seed / held-out seeds
        if r["scheme"] == "closest":
            assert (
                float(r["normalised_throughput_mean_of_ratios"]) == 1.0
                and float(r["normalised_throughput_ratio_of_means"]) == 1.0
            )
        if r["scheme"] == "optimum":
            assert float(r["fraction_of_optimum_mean_of_ratios"]) == pytest.approx(1.0, abs=1e-12)
        assert 0.0 <= float(r["fraction_of_optimum_mean_of_ratios"]) <= 1.0 + 1e-12  # the optimum bounds every scheme
    for kind in ("throughput_png", "handovers_png"):
        data = report.results[0].paths[kind].read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    md = (out / "height.md").read_text()
    assert "IPNN+DDQN" in md and "| Optimum" in md and "held-out" in md
    assert "Budget: preset fast, 6 training episodes per point (online: the last 4), held-out: 3 episodes, 1 seed" in md
    assert not [p for p in out.rglob(".*")]  # no temporary files left behind


def test_the_sweep_progress_is_on_stderr_in_the_style_of_every_command(tiny_sweep) -> None:
    *_, logs = tiny_sweep
    err = logs[-1].removeprefix("stderr: ")
    # the bar counts the points (value x training seed) and ends at 100%, with the time left before that
    assert re.search(r"^sweep: 100% \((\d+)/\1 points\), [\d.]+ s elapsed$", err, re.M), err
    assert re.search(r"^sweep: \d+% \(\d+/\d+ points\), .* left$", err, re.M), err


def test_held_out_plots_and_other_references_are_written_beside(tiny_sweep) -> None:
    out, _, _ = tiny_sweep
    settings = tiny_settings()
    held = run_sweeps(
        ["height"],
        values={"height": [50, 150]},
        settings=settings,
        out_dir=out,
        workers=1,
        plot_protocol="heldout",
        log=lambda _: None,
    )
    assert not held.ran and held.results[0].paths["throughput_png"] == out / "height_heldout_throughput.png"
    prior = run_sweeps(
        ["height"],
        values={"height": [50, 150]},
        settings=settings,
        out_dir=out,
        workers=1,
        reference="omni_sinr",
        plot=False,
        log=lambda _: None,
    )
    assert not prior.ran and prior.results[0].paths["csv"] == out / "height_vs_omni_sinr.csv"
    rows = read_csv(out / "height_vs_omni_sinr.csv")
    assert {float(r["normalised_throughput_ratio_of_means"]) for r in rows if r["scheme"] == "omni_sinr"} == {1.0}
    assert (out / "height.csv").is_file() and (out / "height_throughput.png").is_file()  # the closest-BS ones stay


def test_learned_rows_are_the_last_k_training_episodes(tiny_sweep) -> None:
    out, report, _ = tiny_sweep
    settings = tiny_settings()
    spec = next(s for s in plan_points(TINY_CONFIG.replace(uav_height_m=50.0), settings) if s.kind == "train")
    data = json.loads(PointStore(out).path(spec).read_text())
    online = [r for r in data["records"] if r["protocol"] == "online"]
    assert [r["episode"] for r in online] == list(range(6))  # every training episode is kept
    last = online[2:]
    row = next(
        r
        for r in report.results[0].rows
        if r["value"] == 50.0 and r["scheme"] == "ddqn_ipnn" and r["protocol"] == "online"
    )
    thr = np.array([r["throughput"] for r in last])
    closest = np.array([r["closest_throughput"] for r in last])
    assert row["throughput_mean"] == pytest.approx(thr.mean(), rel=1e-12)
    assert row["normalised_throughput_mean_of_ratios"] == pytest.approx(np.mean(thr / closest), rel=1e-12)
    assert row["normalised_throughput_ratio_of_means"] == pytest.approx(thr.sum() / closest.sum(), rel=1e-12)
    # the optimum of those training episodes comes from the baselines point: it bounds the agent
    assert 0.0 < row["fraction_of_optimum_mean_of_ratios"] < 1.0


def test_tensorboard_hparams_session(tiny_sweep) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from tensorboard.plugins.hparams import plugin_data_pb2

    out, _, _ = tiny_sweep
    spec = next(s for s in plan_points(TINY_CONFIG.replace(uav_height_m=150.0), tiny_settings()) if s.kind == "train")
    acc = EventAccumulator(str(out / "tensorboard" / spec.group / spec.stem))
    acc.Reload()
    content = acc.PluginTagToContent("hparams")["_hparams_/session_start_info"]
    start = plugin_data_pb2.HParamsPluginData.FromString(content)
    hp = start.session_start_info.hparams
    assert hp["uav_height_m"].number_value == 150.0 and hp["interference"].string_value == "ipnn"
    assert hp["batch_size"].number_value == 16 and hp["preset"].string_value == "fast"
    assert "online/normalised_throughput_ratio_of_means" in acc.Tags()["scalars"]
    assert (out / "models" / spec.group / f"{spec.stem}.zip").stat().st_size > 0


def test_rerun_reuses_every_point(tiny_sweep) -> None:
    out, first, _ = tiny_sweep
    logs: list[str] = []
    again = run_sweeps(
        ["height"], values={"height": [50, 150]}, settings=tiny_settings(), out_dir=out, workers=1, log=logs.append
    )
    assert again.ran == {} and len(again.skipped) == len(first.ran) == 2 * (2 + 2)
    assert logs[0].startswith(f"skipping {len(first.ran)} finished point(s)")
    assert again.results[0].rows == first.results[0].rows
    # another reference (Figs. 3-4 normalise by the prior solution) reuses the same points
    by_random = run_sweeps(
        ["height"],
        values={"height": [50, 150]},
        settings=tiny_settings(),
        out_dir=out,
        workers=1,
        reference="random",
        plot=False,
        log=logs.append,
    )
    row = next(r for r in by_random.results[0].rows if r["scheme"] == "random" and r["protocol"] == "online")
    assert by_random.ran == {} and row["normalised_throughput_mean_of_ratios"] == 1.0 and row["reference"] == "random"


def record(scheme, episode, thr, closest, optimum=math.nan, protocol="online", train_seed=0, ho=3.0, rule="paper"):
    return {
        "scheme": scheme,
        "protocol": protocol,
        "candidate_rule": rule,
        "train_seed": train_seed,
        "episode": episode,
        "throughput": thr,
        "rate": thr,
        "handovers": 1.0,
        "handover_rate_per_min": ho,
        "mean_sinr_db": 0.0,
        "steps": 10.0,
        "closest_throughput": closest,
        "optimum_throughput": optimum,
    }


def test_aggregation_hand_computed() -> None:
    recs = [
        record("ddqn_ipnn", 7, 20.0, 10.0, ho=6.0),
        record("ddqn_ipnn", 8, 20.0, 20.0, ho=0.0),
        record("closest", 7, 10.0, 10.0, 40.0),
        record("closest", 8, 20.0, 20.0, 40.0),
        record("optimum", 7, 40.0, 10.0, 40.0),
        record("optimum", 8, 40.0, 20.0, 40.0),
        record("ddqn_ipnn", 6, 99.0, 1.0),  # outside the last K: ignored
    ]
    rows = {r["scheme"]: r for r in aggregate_value(recs, online_episodes=[7, 8])}
    agent = rows["ddqn_ipnn"]
    assert agent["episodes"] == 2
    assert agent["normalised_throughput_mean_of_ratios"] == pytest.approx(1.5)  # mean of 20/10 and 20/20
    assert agent["normalised_throughput_median_of_ratios"] == pytest.approx(1.5)
    assert agent["normalised_throughput_ratio_of_means"] == pytest.approx(40.0 / 30.0)
    assert agent["fraction_of_optimum_mean_of_ratios"] == pytest.approx(
        0.5
    )  # the optimum comes from the baselines' records
    assert agent["handover_rate_per_min_mean"] == pytest.approx(3.0)
    # 95% bootstrap interval over the 2 episodes (ratios 2 and 1): both drawn once -> 40/30, twice -> 2 or 1
    assert (
        agent["normalised_throughput_mean_of_ratios_ci95_low"],
        agent["normalised_throughput_mean_of_ratios_ci95_high"],
    ) == (1, 2)
    assert (
        agent["normalised_throughput_ratio_of_means_ci95_low"],
        agent["normalised_throughput_ratio_of_means_ci95_high"],
    ) == (1, 2)
    by_opt = {r["scheme"]: r for r in aggregate_value(recs, "optimum", [7, 8])}
    assert by_opt["ddqn_ipnn"]["normalised_throughput_mean_of_ratios"] == pytest.approx(0.5)
    assert by_opt["optimum"]["normalised_throughput_mean_of_ratios"] == 1.0
    bad = [*recs[:2], record("closest", 7, 10.0, 11.0, 40.0)]  # another episode under the same key
    with pytest.raises(RuntimeError, match="not the same"):
        aggregate_value(bad, online_episodes=[7, 8])
    with pytest.raises(ValueError, match="reference='angle'"):
        aggregate_value(recs, "angle", [7, 8])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"names": ["altitude"]}, r"sweep='altitude' is unknown"),
        ({"names": ["beamwidth"], "values": {"beamwidth": [45, 120]}}, r"value 120 is invalid for beamwidth_deg.*120"),
        ({"names": ["handover_penalty"], "values": {"handover_penalty": [-0.5]}}, r"handover_penalty=-0.5 is out of"),
        ({"names": ["height"], "values": {"height": [50, 50]}}, r"repeated value\(s\) \[50.0\] for uav_height_m"),
        ({"names": ["height"], "values": {"beamwidth": [45]}}, r"values given for sweep\(s\) \['beamwidth'\]"),
        ({"names": ["height"], "plot_metric": "best"}, r"plot_metric='best' is unknown"),
        ({"names": ["height"], "reference": "angle"}, r"reference='angle' is invalid"),
        ({"names": ["height"], "backend": "slurm"}, r"backend='slurm' is unknown"),
        ({"names": ["height"], "workers": 0}, r"workers=0 is invalid"),
    ],
)
def test_bad_inputs(tmp_path, kwargs, match) -> None:
    names = kwargs.pop("names")
    with pytest.raises(ValueError, match=match):
        run_sweeps(names, settings=tiny_settings(), out_dir=tmp_path, log=lambda _: None, **kwargs)
    assert not list(tmp_path.iterdir())  # nothing ran, nothing written


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"episodes": 6, "last_k": 7}, r"last_k=7 is out of range: allowed 1..episodes=6"),
        ({"preset": "huge"}, r"preset='huge' is unknown"),
        ({"interference": ("ipnn", "cnn")}, r"interference=\['ipnn', 'cnn'\] is invalid"),
        ({"schemes": ("closest", "oracle")}, r"schemes=\['closest', 'oracle'\] is invalid"),
        ({"seeds": (0, 0)}, r"seeds=\[0, 0\] is invalid"),
        ({"overrides": {"batchsize": 16}}, r"unknown DoubleDQN hyperparameter\(s\) \['batchsize'\]"),
        ({"eval_episodes": -1}, r"eval_episodes=-1 is invalid"),
    ],
)
def test_bad_settings(changes, match) -> None:
    with pytest.raises(ValueError, match=match):
        tiny_settings(**changes)


def test_swept_field_in_base_config_is_refused(tmp_path) -> None:
    settings = tiny_settings(base=TINY_CONFIG.replace(uav_height_m=60.0))
    with pytest.raises(ValueError, match=r"varies uav_height_m, which the base config also sets \(uav_height_m=60.0\)"):
        run_sweeps(["height"], settings=settings, out_dir=tmp_path, log=lambda _: None)
    with pytest.raises(ValueError, match=r"nothing to run: interference and schemes are both empty"):
        run_sweeps(
            ["height"], settings=tiny_settings(interference=(), schemes=()), out_dir=tmp_path, log=lambda _: None
        )


def test_cli_errors_and_list(capsys, tmp_path) -> None:
    assert main(["sweep", "bs_density", "--values", "0", "5", "--out-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert re.search(r"value 0.0 is invalid for bs_density_per_km2: bs_density_per_km2=0.0 is out", err)
    assert main(["sweep", "heigth", "--out-dir", str(tmp_path)]) == 2
    assert re.search(r"sweep\(s\) \['heigth'\] unknown", capsys.readouterr().err)
    assert main(["sweep", "--list"]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in listed] == list(SWEEPS)
    assert "20, 50, 100, 150, 200" in listed[0] and "uav_height_m" in listed[0]


def test_sweep_and_train_default_to_the_same_preset() -> None:
    from reqiba_sb3.cli.main import build_parser
    from reqiba_sb3.cli.train import resolve

    sweep = build_parser(["sweep"]).parse_args(["sweep", "height"])
    assert sweep.preset == resolve(build_parser(["train"]).parse_args(["train"]))["preset_name"] == "fast"
    assert build_parser(["sweep"]).parse_args(["sweep", "height", "--preset", "paper"]).preset == "paper"


def test_plan_lists_points(capsys, tmp_path) -> None:
    args = [
        "sweep",
        "height",
        "--values",
        "50",
        "100",
        "--preset",
        "fast",
        "--episodes",
        "6",
        "--last-k",
        "4",
        "--eval-episodes",
        "3",
        "--interference",
        "ipnn",
        "--schemes",
        "closest",
        "optimum",
        "--out-dir",
        str(tmp_path),
        "--plan",
        "--env",
        "episode_steps=10",
    ]
    assert main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    # 2 values x (1 training + 1 online-baselines + 1 held-out-baselines); Table I height 100 -> "episode_steps=10"
    assert len(lines) == 6 and all(line.startswith("to run") for line in lines)
    assert any("episode_steps=10,uav_height_m=50/train_ipnn_seed0_" in line for line in lines)
    assert any(line.split()[-1].startswith("episode_steps=10/baselines_heldout_") for line in lines)
