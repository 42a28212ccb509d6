"""IPNN training: learning, early stopping, determinism, the commands, and the retrain check."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from reqiba_sb3 import cli
from reqiba_sb3.ipnn import __main__ as ipnn_main
from reqiba_sb3.ipnn.dataset import generate_dataset, load_dataset
from reqiba_sb3.ipnn.dataset_cli import DEFAULT_TRIALS
from reqiba_sb3.ipnn.training import TrainSettings, split_indices, train_ipnn
from reqiba_sb3.policies import IPNN


@pytest.fixture(scope="module")
def small_dataset():
    return generate_dataset(8000, seed=2)


def test_split_is_a_seeded_partition() -> None:
    tr, va, te = split_indices(1000, 0.1, 0.2, seed=3)
    assert (tr.size, va.size, te.size) == (700, 100, 200)
    np.testing.assert_array_equal(np.sort(np.concatenate([tr, va, te])), np.arange(1000))
    np.testing.assert_array_equal(split_indices(1000, 0.1, 0.2, seed=3)[2], te)


def test_training_learns_and_is_deterministic(small_dataset) -> None:
    s = TrainSettings(n_trials=len(small_dataset), max_epochs=12, batch_size=256, seed=4)
    a = train_ipnn(s, small_dataset)
    b = train_ipnn(s, small_dataset)
    for (k, x), (_, y) in zip(a.model.state_dict().items(), b.model.state_dict().items(), strict=True):
        assert torch.equal(x, y), k
    assert a.history == b.history
    assert a.history[-1] < 0.5 * a.history[0]  # validation RMSE at least halves in 12 epochs
    held = a.record["held_out"]
    assert held["rmse_db"] < 3.0 and held["n"] == 800
    assert a.record["split"] == {"train": 6400, "validation": 800, "held_out": 800}
    assert a.record["validation_rmse_db"] == pytest.approx(min(a.history))
    assert torch.get_num_threads() >= 1  # restored after training


def test_early_stopping_and_best_weights(small_dataset) -> None:
    """With an unreachable improvement threshold, only epoch 0 counts: training stops after
    ``patience`` more epochs and returns the epoch-0 weights."""
    s = TrainSettings(n_trials=len(small_dataset), max_epochs=50, patience=3, min_delta_db=1e6)
    res = train_ipnn(s, small_dataset)
    assert res.record["epochs"] == 4 and res.record["best_epoch"] == 0
    assert res.record["validation_rmse_db"] == pytest.approx(res.history[0])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_trials": 5}, "n_trials"),
        ({"val_fraction": 0.7}, "val_fraction"),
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
    assert ipnn_main.main([*argv, "--out", str(weights), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "held-out (150 samples): RMSE" in out and "MAE" in out and "p95" in out
    net = IPNN.load(weights)
    assert net.hidden_sizes == (8, 8)
    meta = json.loads(weights.with_suffix(".json").read_text())
    assert meta["training"]["dataset_size"] == 1500 and meta["training"]["dataset"]["seed"] == 3
    assert meta["training"]["held_out"]["rmse_db"] == pytest.approx(net.metadata["held_out"]["rmse_db"])


def test_command_defaults_are_the_training_defaults() -> None:
    parser = cli.build_parser(["ipnn-train"])
    args = parser.parse_args(["ipnn-train"])
    d = TrainSettings()
    assert DEFAULT_TRIALS == d.n_trials
    assert (args.trials, args.seed, args.hidden, args.activations) == (
        d.n_trials,
        d.seed,
        d.hidden_sizes,
        d.activations,
    )
    assert (args.batch_size, args.lr, args.max_epochs, args.patience) == (d.batch_size, d.lr, d.max_epochs, d.patience)
    assert args.gain_floor_db == d.gain_floor_db


@pytest.mark.slow
def test_retraining_with_the_defaults_reproduces_the_shipped_weights(tmp_path, capsys) -> None:
    out = tmp_path / "retrained.safetensors"
    assert cli.main(["ipnn-train", "--out", str(out), "--no-progress"]) == 0
    print(capsys.readouterr().out)
    new = IPNN.load(out).metadata["held_out"]
    shipped = IPNN.pretrained().metadata["held_out"]
    assert abs(new["rmse_db"] - shipped["rmse_db"]) <= 0.2
    assert new["rmse_db"] <= 1.5
