"""Supervised training of the IPNN on a Monte-Carlo dataset (the paper's "offline training").

The dataset is split (seeded) into train / validation parts. Adam minimises the mean squared
error in dB on the train part; the learning rate is halved when the validation RMSE stops
improving and training stops early after ``patience`` epochs without improvement, keeping the
best validation weights. The held-out errors are measured once, at the end, on a separately
drawn set (ours): ``held_out_trials`` trials of the same scenario with the BS horizontal distance
uniform in :data:`HELD_OUT_DISTANCE_M` (the UAV height as in the dataset), reported overall, per
UAV height band and per (distance band, LoS state).
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from reqiba_sb3.common.checks import check_int, check_number
from reqiba_sb3.common.process import limit_torch_threads
from reqiba_sb3.common.progress import progress_bar
from reqiba_sb3.ipnn.network import IPNN
from reqiba_sb3.ipnn.weights import DEFAULT_ACTIVATIONS, DEFAULT_FEATURES, DEFAULT_HIDDEN_SIZES, USES_BS_HEIGHT
from reqiba_sb3.training.ipnn_dataset import (
    DEFAULT_GAIN_FLOOR_DB,
    DEFAULT_LOG_FRACTION,
    IPNNDataset,
    generate_dataset,
    max_distance_m,
)

#: UAV height bands (m) over which the held-out RMSE is also reported.
HEIGHT_BANDS_M: tuple[tuple[float, float], ...] = ((0.0, 50.0), (50.0, 100.0), (100.0, 200.0), (200.0, 300.0))
#: Horizontal distance bands (m) of the per-band table (each reported per LoS state).
DISTANCE_BANDS_M: tuple[tuple[float, float], ...] = (
    (5.0, 50.0),
    (50.0, 100.0),
    (100.0, 200.0),
    (200.0, 300.0),
    (300.0, 1000.0),
    (1000.0, 3500.0),
)
#: BS horizontal distance range of the held-out set (m): uniform in it (ours, the accuracy targets of docs/ipnn.md).
HELD_OUT_DISTANCE_M: tuple[float, float] = (5.0, 3500.0)
#: The held-out set of training seed ``s`` is drawn with seed ``HELD_OUT_SEED_OFFSET + s``.
HELD_OUT_SEED_OFFSET = 1_000_003


@dataclass(frozen=True)
class TrainSettings:
    """Settings of :func:`train_ipnn`; the defaults produce the shipped weights.

    :param n_trials: Monte-Carlo trials (= samples) when the dataset is generated.
    :param seed: seed of the dataset generator, the split, the initialisation and the shuffling
        (and, offset by :data:`HELD_OUT_SEED_OFFSET`, of the held-out set).
    :param hidden_sizes: IPNN hidden layer sizes (default ours: 32, 32).
    :param activations: IPNN activations, one per hidden layer (default ours: tanh, tanh).
    :param features: IPNN feature set (default ours: ``"elevation"``; ``"paper"``: the paper's inputs).
    :param gain_floor_db: array-gain floor of the target, dB below the peak (dataset generation).
    :param log_fraction: fraction of trials with a log-uniform BS distance (dataset generation).
    :param val_fraction: fraction of samples for early stopping.
    :param held_out_trials: trials of the held-out set (BS distance uniform in
        :data:`HELD_OUT_DISTANCE_M`).
    :param batch_size: minibatch size.
    :param lr: initial Adam learning rate.
    :param max_epochs: upper bound on the epochs.
    :param patience: epochs without a validation improvement (of at least ``min_delta_db``) before stopping.
    :param lr_patience: epochs without improvement before the learning rate is halved.
    :param min_delta_db: smallest validation RMSE decrease that counts as an improvement (dB).
    """

    n_trials: int = 200_000
    seed: int = 0
    hidden_sizes: tuple[int, ...] = DEFAULT_HIDDEN_SIZES
    activations: tuple[str, ...] = DEFAULT_ACTIVATIONS
    features: str = DEFAULT_FEATURES
    gain_floor_db: float = DEFAULT_GAIN_FLOOR_DB
    log_fraction: float = DEFAULT_LOG_FRACTION
    val_fraction: float = 0.1
    held_out_trials: int = 50_000
    batch_size: int = 512
    lr: float = 3e-3
    max_epochs: int = 300
    patience: int = 12
    lr_patience: int = 4
    min_delta_db: float = 1e-3

    def __post_init__(self) -> None:
        checks = {
            "n_trials": (self.n_trials, 10),
            "held_out_trials": (self.held_out_trials, 10),
            "batch_size": (self.batch_size, 1),
            "max_epochs": (self.max_epochs, 1),
            "patience": (self.patience, 1),
            "lr_patience": (self.lr_patience, 1),
        }
        for name, (value, low) in checks.items():
            check_int(name, value, low)
        check_number("val_fraction", self.val_fraction, "float", 0.0, 0.5, False, False)
        check_number("log_fraction", self.log_fraction, "float", 0.0, 1.0)
        check_number("lr", self.lr, "float", 0.0, math.inf, False, False)
        check_number("min_delta_db", self.min_delta_db, "float", 0.0, math.inf)
        object.__setattr__(self, "hidden_sizes", tuple(self.hidden_sizes))
        object.__setattr__(self, "activations", tuple(self.activations))
        IPNN(self.hidden_sizes, self.activations, self.features)  # validates the architecture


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


def split_indices(n: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded random (train, validation) index arrays covering ``0..n-1`` once."""
    perm = np.random.default_rng([seed, 1]).permutation(n)
    n_val = max(1, round(val_fraction * n))
    return perm[n_val:], perm[:n_val]


def held_out_set(dataset: IPNNDataset, n_trials: int, seed: int, progress: bool = False) -> IPNNDataset:
    """The held-out set of a training dataset: same scenario, heights and gain floor, BS distance
    uniform in :data:`HELD_OUT_DISTANCE_M` (capped at the area's farthest point), seed
    ``HELD_OUT_SEED_OFFSET + seed``."""
    lo, hi = HELD_OUT_DISTANCE_M
    return generate_dataset(
        n_trials,
        seed=HELD_OUT_SEED_OFFSET + seed,
        config=dataset.config,
        height_range_m=dataset.height_range_m,
        gain_floor_db=dataset.gain_floor_db,
        progress=progress,
        distance_range_m=(lo, min(hi, max_distance_m(dataset.config))),
    )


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
    RMSE (``rmse_db_by_height_m``), per-LoS-state stats (``by_los``), the per (distance band, LoS
    state) table (``by_distance_band``: rows with ``distance_m`` [lo, hi), ``los``, ``n`` and the
    :func:`error_stats`; bands without samples are left out), and ``unfloored`` = the stats
    against the true power on the samples where the gain floor does not change the target.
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
    los = dataset.los[idx]
    distance = dataset.distance_m[idx]
    out["by_los"] = {
        ("los" if flag else "nlos"): {"n": int(np.sum(los == flag)), **error_stats(err[los == flag])}
        for flag in (True, False)
        if np.any(los == flag)
    }
    rows = []
    for lo, hi in DISTANCE_BANDS_M:
        for flag in (True, False):
            sel = (distance >= lo) & (distance < hi) & (los == flag)
            if np.any(sel):
                rows.append({"distance_m": [lo, hi], "los": flag, "n": int(sel.sum()), **error_stats(err[sel])})
    out["by_distance_band"] = rows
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
    with limit_torch_threads(1):  # the network is tiny: one thread is fastest and run-to-run stable
        return _train(s, dataset, progress, log)


def _train(s: TrainSettings, dataset: IPNNDataset | None, progress: bool, log: Any) -> IPNNTrainResult:
    generated_s = None
    if dataset is None:
        start = time.perf_counter()
        dataset = generate_dataset(
            s.n_trials, seed=s.seed, gain_floor_db=s.gain_floor_db, progress=progress, log_fraction=s.log_fraction
        )
        generated_s = round(time.perf_counter() - start, 2)
    train_idx, val_idx = split_indices(len(dataset), s.val_fraction, s.seed)
    torch.manual_seed(s.seed)
    bs_height = dataset.config.bs_height_m if s.features in USES_BS_HEIGHT else None
    model = IPNN(s.hidden_sizes, s.activations, s.features, bs_height)
    _fit_scaling(model, dataset, train_idx)
    x_all, y_all = _scaled_samples(model, dataset)
    fit = _fit(model, (x_all[train_idx], y_all[train_idx]), (x_all[val_idx], y_all[val_idx]), s, progress, log)
    best_rmse, best_state, best_epoch, history, train_s = fit
    model.load_state_dict(best_state)
    model.eval()
    start = time.perf_counter()
    held = held_out_set(dataset, s.held_out_trials, s.seed, progress=progress)
    held_out_s = round(time.perf_counter() - start, 2)
    record: dict[str, Any] = {
        "settings": {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(s).items()},
        "seed": s.seed,
        "dataset": {**dataset.metadata(), "config": None},
        "dataset_size": len(dataset),
        "split": {"train": int(train_idx.size), "validation": int(val_idx.size)},
        "epochs": len(history),
        "best_epoch": best_epoch,
        "validation_rmse_db": best_rmse,
        "held_out_set": {
            "n_samples": len(held),
            "seed": held.seed,
            "distance_range_m": list(held.distance_range_m or ()),
            "height_range_m": list(held.height_range_m),
        },
        "held_out": evaluate(model, held),
        "dataset_seconds": generated_s,  # None when the dataset was given
        "training_seconds": round(train_s, 2),
        "held_out_seconds": held_out_s,
        "torch_version": torch.__version__,
    }
    record["dataset"].pop("config")  # the config is stored once, at the top level of the file metadata
    return IPNNTrainResult(model, record, history)


def _scaled_samples(model: IPNN, dataset: IPNNDataset) -> tuple[torch.Tensor, torch.Tensor]:
    """The dataset's features and targets as the network sees them: shifted and scaled by the
    model's fitted input and output scaling."""
    with torch.no_grad():
        x = (
            model.raw_features(
                torch.as_tensor(dataset.distance_m),
                torch.as_tensor(dataset.los.astype(np.float64)),
                torch.as_tensor(dataset.height_m),
            )
            - model.input_shift
        ) / model.input_scale
        y = (torch.as_tensor(dataset.target_dbm, dtype=torch.float32) - model.output_shift) / model.output_scale
    return x, y


def _fit(
    model: IPNN,
    train: tuple[torch.Tensor, torch.Tensor],
    validation: tuple[torch.Tensor, torch.Tensor],
    s: TrainSettings,
    progress: bool,
    log: Any,
) -> tuple[float, dict[str, torch.Tensor], int, list[float], float]:
    """Adam on the mean squared error of mini-batches (reshuffled every epoch, seeded by ``s.seed``),
    the learning rate halved on validation plateaus, early stopping after ``s.patience`` epochs
    without an improvement of ``s.min_delta_db``.

    :return: (best validation RMSE in dB, the state dict of that epoch, that epoch, the validation
        RMSE of every epoch in dB, the training time in s).
    """
    (x_train, y_train), (x_val, y_val) = train, validation
    out_scale = float(model.output_scale)
    optimiser = torch.optim.Adam(model.net.parameters(), lr=s.lr)
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(optimiser, factor=0.5, patience=s.lr_patience)
    shuffle = torch.Generator().manual_seed(s.seed)
    best_rmse, best_state, best_epoch, stale = math.inf, copy.deepcopy(model.state_dict()), 0, 0
    history: list[float] = []
    bar = None
    if progress:
        bar = progress_bar(total=s.max_epochs, desc="IPNN epochs", unit="epoch")
    start = time.perf_counter()
    for epoch in range(s.max_epochs):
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
    return best_rmse, best_state, best_epoch, history, time.perf_counter() - start


def band_table(stats: dict[str, Any]) -> str:
    """The per (distance band, LoS state) rows of :func:`evaluate` as a text table (dB)."""
    lines = [f"{'distance (m)':>13} {'LoS':>5} {'n':>6} {'RMSE':>7} {'MAE':>7} {'p95':>7} {'max':>7}"]
    for row in stats["by_distance_band"]:
        lo, hi = row["distance_m"]
        lines.append(
            f"{f'{lo:g}-{hi:g}':>13} {'LoS' if row['los'] else 'NLoS':>5} {row['n']:6d} {row['rmse_db']:7.3f} "
            f"{row['mae_db']:7.3f} {row['p95_db']:7.3f} {row['max_db']:7.2f}"
        )
    return "\n".join(lines)
