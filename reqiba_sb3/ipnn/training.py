"""Supervised training of the IPNN on a Monte-Carlo dataset (the paper's "offline training").

The dataset is split (seeded) into train / validation / held-out parts. Adam minimises the mean
squared error in dB on the train part; the learning rate is halved when the validation RMSE
stops improving and training stops early after ``patience`` epochs without improvement, keeping
the best validation weights. The held-out errors are measured once, at the end.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from reqiba_sb3.ipnn.dataset import DEFAULT_GAIN_FLOOR_DB, IPNNDataset, generate_dataset
from reqiba_sb3.ipnn.weights import PAPER_ACTIVATIONS, PAPER_HIDDEN_SIZES
from reqiba_sb3.policies.ipnn import IPNN
from reqiba_sb3.threads import torch_threads

#: UAV height bands (m) over which the held-out RMSE is also reported.
HEIGHT_BANDS_M: tuple[tuple[float, float], ...] = ((0.0, 50.0), (50.0, 100.0), (100.0, 200.0), (200.0, 300.0))


@dataclass(frozen=True)
class TrainSettings:
    """Settings of :func:`train_ipnn`; the defaults produce the shipped weights.

    :param n_trials: Monte-Carlo trials (= samples) when the dataset is generated.
    :param seed: seed of the dataset generator, the split, the initialisation and the shuffling.
    :param hidden_sizes: IPNN hidden layer sizes.
    :param activations: IPNN activations (one per hidden layer).
    :param gain_floor_db: array-gain floor of the target, dB below the peak (dataset generation).
    :param val_fraction: fraction of samples for early stopping.
    :param test_fraction: fraction of samples held out for the reported errors.
    :param batch_size: minibatch size.
    :param lr: initial Adam learning rate.
    :param max_epochs: upper bound on the epochs.
    :param patience: epochs without a validation improvement (of at least ``min_delta_db``) before stopping.
    :param lr_patience: epochs without improvement before the learning rate is halved.
    :param min_delta_db: smallest validation RMSE decrease that counts as an improvement (dB).
    """

    n_trials: int = 200_000
    seed: int = 0
    hidden_sizes: tuple[int, ...] = PAPER_HIDDEN_SIZES
    activations: tuple[str, ...] = PAPER_ACTIVATIONS
    gain_floor_db: float = DEFAULT_GAIN_FLOOR_DB
    val_fraction: float = 0.1
    test_fraction: float = 0.1
    batch_size: int = 512
    lr: float = 3e-3
    max_epochs: int = 150
    patience: int = 12
    lr_patience: int = 4
    min_delta_db: float = 1e-3

    def __post_init__(self) -> None:
        checks = {
            "n_trials": (self.n_trials, 10, math.inf),
            "batch_size": (self.batch_size, 1, math.inf),
            "max_epochs": (self.max_epochs, 1, math.inf),
            "patience": (self.patience, 1, math.inf),
            "lr_patience": (self.lr_patience, 1, math.inf),
        }
        for name, (value, low, high) in checks.items():
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ValueError(f"{name}={value!r} is invalid: expected an integer >= {low}")
        for name in ("val_fraction", "test_fraction"):
            value = getattr(self, name)
            if not (isinstance(value, float | int) and 0.0 < value < 0.5):
                raise ValueError(f"{name}={value!r} is invalid: expected a fraction in (0, 0.5)")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr={self.lr!r} is invalid: expected a finite value > 0")
        if not (math.isfinite(self.min_delta_db) and self.min_delta_db >= 0):
            raise ValueError(f"min_delta_db={self.min_delta_db!r} is invalid: expected a finite value >= 0 (dB)")
        object.__setattr__(self, "hidden_sizes", tuple(self.hidden_sizes))
        object.__setattr__(self, "activations", tuple(self.activations))
        IPNN(self.hidden_sizes, self.activations)  # validates the architecture


@dataclass
class IPNNTrainResult:
    """Outcome of :func:`train_ipnn`.

    :param model: the trained network (best validation epoch), in eval mode.
    :param record: JSON-friendly training record written into the weights file metadata.
    :param history: validation RMSE (dB) after each epoch.
    """

    model: IPNN
    record: dict[str, Any]
    history: list[float] = field(default_factory=list)


def split_indices(n: int, val_fraction: float, test_fraction: float, seed: int) -> tuple[np.ndarray, ...]:
    """Seeded random (train, validation, held-out) index arrays covering ``0..n-1`` once."""
    perm = np.random.default_rng([seed, 1]).permutation(n)
    n_test = max(1, round(test_fraction * n))
    n_val = max(1, round(val_fraction * n))
    return perm[n_test + n_val :], perm[n_test : n_test + n_val], perm[:n_test]


def error_stats(error_db: np.ndarray) -> dict[str, float]:
    """RMSE, MAE, 95th percentile and maximum of absolute errors (dB)."""
    e = np.abs(np.asarray(error_db, dtype=np.float64))
    return {
        "rmse_db": float(np.sqrt(np.mean(e**2))),
        "mae_db": float(np.mean(e)),
        "p95_db": float(np.percentile(e, 95)),
        "max_db": float(np.max(e)),
    }


def predict_dbm(model: IPNN, dataset: IPNNDataset, index: np.ndarray | None = None) -> np.ndarray:
    """Model predictions (dBm) for the samples ``index`` (all when ``None``)."""
    idx = np.arange(len(dataset)) if index is None else index
    with torch.no_grad():
        out = model(
            torch.as_tensor(dataset.distance_m[idx]),
            torch.as_tensor(dataset.los[idx].astype(np.float64)),
            torch.as_tensor(dataset.height_m[idx]),
        )
    return out.double().numpy()


def evaluate(model: IPNN, dataset: IPNNDataset, index: np.ndarray | None = None) -> dict[str, Any]:
    """Held-out style errors of ``model`` on ``dataset[index]``.

    Keys: the :func:`error_stats` of the error against the target, ``n``, per-height-band
    RMSE (``rmse_db_by_height_m``), and ``unfloored`` = the same stats against the true power on
    the samples where the gain floor does not change the target.
    """
    idx = np.arange(len(dataset)) if index is None else index
    pred = predict_dbm(model, dataset, idx)
    err = pred - dataset.target_dbm[idx]
    out: dict[str, Any] = {"n": int(idx.size), **error_stats(err)}
    heights = dataset.height_m[idx]
    out["rmse_db_by_height_m"] = {
        f"{lo:g}-{hi:g}": float(np.sqrt(np.mean(err[(heights >= lo) & (heights < hi)] ** 2)))
        for lo, hi in HEIGHT_BANDS_M
        if np.any((heights >= lo) & (heights < hi))
    }
    same = np.abs(dataset.target_dbm[idx] - dataset.power_dbm[idx]) <= 1e-9
    out["floored_fraction"] = float(1.0 - same.mean())
    if np.any(same):
        out["unfloored"] = error_stats(pred[same] - dataset.power_dbm[idx][same])
    return out


def _fit_scaling(model: IPNN, dataset: IPNNDataset, index: np.ndarray) -> None:
    """Set the module's input/output scaling buffers from the training samples."""
    with torch.no_grad():
        raw = model.raw_features(
            torch.as_tensor(dataset.distance_m[index]),
            torch.as_tensor(dataset.los[index].astype(np.float64)),
            torch.as_tensor(dataset.height_m[index]),
        )
        shift = raw.mean(dim=0)
        scale = raw.std(dim=0).clamp_min(1e-6)
        shift[1], scale[1] = 0.5, 0.5  # the LoS flag maps to -1 / +1
        y = torch.as_tensor(dataset.target_dbm[index])
        model.input_shift.copy_(shift)
        model.input_scale.copy_(scale)
        model.output_shift.copy_(y.mean())
        model.output_scale.copy_(y.std().clamp_min(1e-6))


def train_ipnn(
    settings: TrainSettings | None = None,
    dataset: IPNNDataset | None = None,
    progress: bool = False,
    log: Any = None,
) -> IPNNTrainResult:
    """Generate (or use) a dataset and train an IPNN on it.

    :param settings: training settings (defaults: :class:`TrainSettings`).
    :param dataset: a dataset to train on; generated from ``settings`` when ``None``.
    :param progress: show progress bars (dataset generation and epochs).
    :param log: optional callable receiving one line of text per epoch.
    """
    s = settings or TrainSettings()
    with torch_threads(1):  # the network is tiny: one thread is fastest and run-to-run stable
        return _train(s, dataset, progress, log)


def _train(s: TrainSettings, dataset: IPNNDataset | None, progress: bool, log: Any) -> IPNNTrainResult:
    generated_s = None
    if dataset is None:
        start = time.perf_counter()
        dataset = generate_dataset(s.n_trials, seed=s.seed, gain_floor_db=s.gain_floor_db, progress=progress)
        generated_s = round(time.perf_counter() - start, 2)
    train_idx, val_idx, test_idx = split_indices(len(dataset), s.val_fraction, s.test_fraction, s.seed)
    torch.manual_seed(s.seed)
    model = IPNN(s.hidden_sizes, s.activations)
    _fit_scaling(model, dataset, train_idx)
    with torch.no_grad():
        x_all = (
            model.raw_features(
                torch.as_tensor(dataset.distance_m),
                torch.as_tensor(dataset.los.astype(np.float64)),
                torch.as_tensor(dataset.height_m),
            )
            - model.input_shift
        ) / model.input_scale
        y_all = (torch.as_tensor(dataset.target_dbm, dtype=torch.float32) - model.output_shift) / model.output_scale
    x_train, y_train = x_all[train_idx], y_all[train_idx]
    x_val, y_val = x_all[val_idx], y_all[val_idx]
    out_scale = float(model.output_scale)

    optimiser = torch.optim.Adam(model.net.parameters(), lr=s.lr)
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(optimiser, factor=0.5, patience=s.lr_patience)
    shuffle = torch.Generator().manual_seed(s.seed)
    best_rmse, best_state, best_epoch, stale = math.inf, copy.deepcopy(model.state_dict()), 0, 0
    history: list[float] = []
    epochs = range(s.max_epochs)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=s.max_epochs, desc="IPNN epochs", unit="epoch")
    train_start = time.perf_counter()
    for epoch in epochs:
        model.train()
        perm = torch.randperm(x_train.shape[0], generator=shuffle)
        for i in range(0, perm.numel(), s.batch_size):
            batch = perm[i : i + s.batch_size]
            optimiser.zero_grad(set_to_none=True)
            loss = torch.mean((model.net(x_train[batch]).squeeze(-1) - y_train[batch]) ** 2)
            loss.backward()
            optimiser.step()
        model.eval()
        with torch.no_grad():
            val_rmse = out_scale * float(torch.sqrt(torch.mean((model.net(x_val).squeeze(-1) - y_val) ** 2)))
        history.append(val_rmse)
        scheduler.step(val_rmse)
        if val_rmse < best_rmse - s.min_delta_db:
            best_rmse, best_state, best_epoch, stale = val_rmse, copy.deepcopy(model.state_dict()), epoch, 0
        else:
            stale += 1
        if log is not None:
            log(f"epoch {epoch:3d}  val RMSE {val_rmse:.4f} dB  lr {optimiser.param_groups[0]['lr']:.2e}")
        if bar is not None:
            bar.update(1)
            bar.set_postfix(val_rmse_db=f"{val_rmse:.3f}")
        if stale >= s.patience:
            break
    if bar is not None:
        bar.close()
    train_s = time.perf_counter() - train_start
    model.load_state_dict(best_state)
    model.eval()
    record = {
        "settings": {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(s).items()},
        "seed": s.seed,
        "dataset": {**dataset.metadata(), "config": None},
        "dataset_size": len(dataset),
        "split": {"train": int(train_idx.size), "validation": int(val_idx.size), "held_out": int(test_idx.size)},
        "epochs": len(history),
        "best_epoch": best_epoch,
        "validation_rmse_db": best_rmse,
        "held_out": evaluate(model, dataset, test_idx),
        "dataset_seconds": generated_s,  # None when the dataset was given
        "training_seconds": round(train_s, 2),
        "torch_version": torch.__version__,
    }
    record["dataset"].pop("config")  # the config is stored once, at the top level of the file metadata
    return IPNNTrainResult(model, record, history)
