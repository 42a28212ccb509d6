"""IPNN training: learning, early stopping, determinism, the commands, and the retrain check."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from reqiba_sb3.cli import ipnn as ipnn_main
from reqiba_sb3.cli import main as cli
from reqiba_sb3.cli.ipnn_dataset import DEFAULT_TRIALS
from reqiba_sb3.ipnn.weights import ARCHITECTURE_PRESETS
from reqiba_sb3.policies import IPNN
from reqiba_sb3.training.ipnn import TrainSettings, band_table, split_indices, train_ipnn
from reqiba_sb3.training.ipnn_dataset import generate_dataset, load_dataset


@pytest.fixture(scope="module")
def small_dataset():
    return generate_dataset(8000, seed=2)


def test_split_is_a_seeded_partition() -> None:
    tr, va = split_indices(1000, 0.2, seed=3)
    assert (tr.size, va.size) == (800, 200)
    np.testing.assert_array_equal(np.sort(np.concatenate([tr, va])), np.arange(1000))
    np.testing.assert_array_equal(split_indices(1000, 0.2, seed=3)[1], va)
    assert not np.array_equal(split_indices(1000, 0.2, seed=4)[1], va)


@pytest.mark.integration
def test_training_learns_and_is_deterministic(small_dataset) -> None:
    s = TrainSettings(n_trials=len(small_dataset), max_epochs=20, batch_size=128, seed=4, held_out_trials=800)
    a = train_ipnn(s, small_dataset)
    b = train_ipnn(s, small_dataset)
    for (k, x), (_, y) in zip(a.model.state_dict().items(), b.model.state_dict().items(), strict=True):
        assert torch.equal(x, y), k
    assert a.history == b.history
    assert a.history[-1] < 0.5 * a.history[0]  # validation RMSE at least halves in 20 epochs
    held = a.record["held_out"]
    assert held["rmse_db"] < 3.0 and held["n"] == 800
    assert a.record["held_out"] == b.record["held_out"]
    assert a.record["split"] == {"train": 7200, "validation": 800}
    # The held-out set is its own draw: BS distance uniform in [5, 3500] m, another seed.
    assert a.record["held_out_set"] == {
        "n_samples": 800,
        "seed": 1_000_007,
        "distance_range_m": [5.0, 3500.0],
        "height_range_m": [0.0, 300.0],
    }
    rows = held["by_distance_band"]
    assert sum(r["n"] for r in rows) == 800 and {r["los"] for r in rows} == {True, False}
    assert [r["distance_m"] for r in rows if r["los"]] == [
        [5.0, 50.0],
        [50.0, 100.0],
        [100.0, 200.0],
        [200.0, 300.0],
        [300.0, 1000.0],
        [1000.0, 3500.0],
    ]
    table = band_table(held).splitlines()
    assert table[0].split() == ["distance", "(m)", "LoS", "n", "RMSE", "MAE", "p95", "max"] and len(table) == 13
    assert a.record["validation_rmse_db"] == pytest.approx(min(a.history))
    assert torch.get_num_threads() >= 1  # restored after training


def test_early_stopping_and_best_weights(small_dataset) -> None:
    """With an unreachable improvement threshold, only epoch 0 counts: training stops after
    ``patience`` more epochs and returns the epoch-0 weights."""
    s = TrainSettings(n_trials=len(small_dataset), max_epochs=50, patience=3, min_delta_db=1e6, held_out_trials=100)
    res = train_ipnn(s, small_dataset)
    assert res.record["epochs"] == 4 and res.record["best_epoch"] == 0
    assert res.record["validation_rmse_db"] == pytest.approx(res.history[0])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_trials": 5}, "n_trials"),
        ({"held_out_trials": 0}, "held_out_trials"),
        ({"val_fraction": 0.7}, "val_fraction"),
        ({"log_fraction": 1.5}, "log_fraction"),
        ({"features": "raw"}, "features"),
        ({"lr": -1.0}, "lr"),
        ({"hidden_sizes": (0,)}, "hidden_sizes"),
    ],
)
def test_bad_settings(kwargs, field) -> None:
    with pytest.raises(ValueError, match=field):
        TrainSettings(**kwargs)


def test_commands_write_dataset_and_weights(tmp_path, capsys) -> None:
    data = tmp_path / "d.npz"
    assert cli.main(["ipnn-dataset", "--trials", "1500", "--seed", "3", "--out", str(data), "--no-progress"]) == 0
    assert "1500 samples" in capsys.readouterr().out
    assert len(load_dataset(data)) == 1500
    weights = tmp_path / "w.safetensors"
    argv = ["train", "--dataset", str(data), "--max-epochs", "3", "--hidden", "8,8", "--activations", "tanh,tanh"]
    assert ipnn_main.main([*argv, "--out", str(weights), "--no-progress", "--held-out-trials", "150"]) == 0
    out = capsys.readouterr().out
    assert "held-out (150 samples, BS distance uniform in [5, 3500] m): RMSE" in out and "MAE" in out and "p95" in out
    assert "held-out errors by distance band and LoS state" in out and "1000-3500  NLoS" in out
    net = IPNN.load(weights)
    assert net.hidden_sizes == (8, 8) and net.features == "elevation"
    paper = tmp_path / "paper.safetensors"
    argv = ["train", "--dataset", str(data), "--max-epochs", "2", "--architecture", "paper", "--held-out-trials", "50"]
    assert ipnn_main.main([*argv, "--out", str(paper), "--no-progress"]) == 0
    arch = IPNN.load(paper).architecture
    assert (arch["features"], arch["bs_height_m"], arch["hidden_sizes"]) == ("paper", None, [10, 20, 20])
    assert arch["activations"] == ["linear", "linear", "tanh"]
    meta = json.loads(weights.with_suffix(".json").read_text())
    assert meta["training"]["dataset_size"] == 1500 and meta["training"]["dataset"]["seed"] == 3
    assert meta["training"]["held_out"]["rmse_db"] == pytest.approx(net.metadata["held_out"]["rmse_db"])


def test_command_defaults_are_the_training_defaults() -> None:
    parser = cli.build_parser(["ipnn-train"])
    args = parser.parse_args(["ipnn-train"])
    d = TrainSettings()
    assert DEFAULT_TRIALS == d.n_trials
    preset = ARCHITECTURE_PRESETS[args.architecture]
    assert (args.trials, args.seed, preset["hidden_sizes"], preset["activations"], preset["features"]) == (
        d.n_trials,
        d.seed,
        d.hidden_sizes,
        d.activations,
        d.features,
    )
    assert (args.log_fraction, args.held_out_trials) == (d.log_fraction, d.held_out_trials)
    assert (args.batch_size, args.lr, args.max_epochs, args.patience) == (d.batch_size, d.lr, d.max_epochs, d.patience)
    assert args.gain_floor_db == d.gain_floor_db


@pytest.mark.slow
def test_retraining_with_the_defaults_reproduces_the_shipped_weights(tmp_path, capsys) -> None:
    """``reqiba ipnn-train`` with its defaults gives the shipped file: the same held-out errors and
    bit-identical tensors (single-threaded training; same torch version and machine)."""
    out = tmp_path / "retrained.safetensors"
    assert cli.main(["ipnn-train", "--out", str(out), "--no-progress"]) == 0
    print(capsys.readouterr().out)
    new, shipped = IPNN.load(out), IPNN.pretrained()
    assert new.metadata["held_out"] == shipped.metadata["held_out"]
    assert new.metadata["held_out"]["rmse_db"] <= 1.0
    for (k, a), (_, b) in zip(new.state_dict().items(), shipped.state_dict().items(), strict=True):
        assert torch.equal(a, b), k


@pytest.mark.slow
def test_the_paper_features_miss_the_accuracy_target_near_the_uav(capsys) -> None:
    """Why the default features are ours: with the paper's inputs (log horizontal distance, LoS,
    height), the same network, data and budget stay several dB off below 300 m."""
    settings = TrainSettings(features="paper")
    result = train_ipnn(settings)
    rows = [r for r in result.record["held_out"]["by_distance_band"] if r["distance_m"][1] <= 300.0]
    print("\n" + band_table(result.record["held_out"]))
    assert max(r["rmse_db"] for r in rows) > 1.5
    assert max(r["rmse_db"] for r in rows) > 3 * max(
        r["rmse_db"] for r in IPNN.pretrained().metadata["held_out"]["by_distance_band"] if r["distance_m"][1] <= 300.0
    )
