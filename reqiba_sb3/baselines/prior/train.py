"""Supervised training of the prior static classifier (cross-entropy on the best slot)."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from reqiba_sb3.baselines.prior.dataset import PriorDataset
from reqiba_sb3.baselines.prior.model import PriorClassifier
from reqiba_sb3.common.checks import check_int, check_number
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.common.process import limit_torch_threads


@dataclass(frozen=True)
class PriorReport:
    """Held-out quality of a trained classifier and of the trivial slot rules on the same samples.

    Accuracies are the fraction of samples whose chosen slot has the best directional SINR (a slot
    holding the same BS as the best counts as correct); rate ratios are the mean over samples of
    ``log2(1+SINR chosen) / log2(1+SINR best)``.
    """

    n_train: int
    n_test: int
    epochs: int
    train_seconds: float
    final_train_loss: float
    test_accuracy: float
    test_rate_ratio: float
    closest_accuracy: float
    closest_rate_ratio: float
    strongest_accuracy: float
    strongest_rate_ratio: float

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def slot_quality(candidate_sinr: np.ndarray, slots: np.ndarray) -> tuple[float, float]:
    """(accuracy, mean rate ratio) of chosen slots against the best slot of each sample.

    :param candidate_sinr: true directional SINR of every slot, shape (n, zeta) (linear).
    :param slots: chosen slot of each sample, shape (n,).
    """
    rate = np.log2(1.0 + np.asarray(candidate_sinr, dtype=np.float64))
    best = rate.max(axis=1)
    chosen = rate[np.arange(rate.shape[0]), np.asarray(slots)]
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(best > 0, chosen / best, 1.0)
    return float(np.mean(chosen >= best)), float(np.mean(ratio))


def train_prior(
    dataset: PriorDataset,
    n_candidates: int,
    n_nearest: int,
    epochs: int = 30,
    batch_size: int = 256,
    lr: float = 1e-3,
    test_fraction: float = 0.1,
    seed: int = 0,
    hidden: int = 500,
    num_threads: int | None = 1,
) -> tuple[PriorClassifier, PriorReport]:
    """Train a :class:`PriorClassifier` and evaluate it on held-out trials.

    The last ``test_fraction`` of the Monte-Carlo trials (whole scenarios) are held out.

    :param dataset: samples from :func:`~reqiba_sb3.baselines.prior.dataset.generate_prior_dataset`.
    :param n_candidates: zeta of the dataset's configuration.
    :param n_nearest: interferers per candidate used by the dataset's features.
    :param epochs: passes over the training samples (>= 1).
    :param batch_size: minibatch size (>= 1).
    :param lr: Adam learning rate (> 0).
    :param test_fraction: fraction of trials held out, in (0, 1).
    :param seed: torch seed of initialisation and shuffling.
    :param hidden: hidden-layer width.
    :param num_threads: torch intra-op threads during training (restored afterwards); one thread is
        fastest for this small network on a shared machine; None keeps torch's setting.
    """
    check_number("test_fraction", test_fraction, "float", 0.0, 1.0, False, False)
    for name, value in (("epochs", epochs), ("batch_size", batch_size)):
        check_int(name, value, 1)
    check_number("lr", lr, "float", 0.0, np.inf, False, False)
    trials = np.unique(dataset.trial)
    n_test_trials = max(1, round(test_fraction * trials.size))
    if n_test_trials >= trials.size:
        raise ReqibaValueError(
            f"the dataset has {trials.size} trial(s): too few to hold out {test_fraction:.0%} of them"
        )
    test_mask = np.isin(dataset.trial, trials[-n_test_trials:])
    train, test = dataset.subset(~test_mask), dataset.subset(test_mask)

    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    model = PriorClassifier(n_candidates, n_nearest, hidden)
    if train.features.shape[1] != model.n_inputs:
        raise ReqibaValueError(
            f"dataset features have {train.features.shape[1]} columns, expected {model.n_inputs} for "
            f"n_candidates={n_candidates}, n_nearest={n_nearest}"
        )
    model.set_normalisation(train.features)
    x = torch.as_tensor(train.features)
    y = torch.as_tensor(train.labels)
    start = time.perf_counter()
    with limit_torch_threads(num_threads):
        epoch_loss = _fit(model, x, y, epochs, batch_size, lr, generator)
    seconds = time.perf_counter() - start
    model.eval()
    with torch.no_grad():
        pred = model(torch.as_tensor(test.features)).argmax(dim=1).numpy()
    acc, ratio = slot_quality(test.candidate_sinr, pred)
    c_acc, c_ratio = slot_quality(test.candidate_sinr, np.zeros(len(test), dtype=np.intp))
    s_acc, s_ratio = slot_quality(test.candidate_sinr, np.full(len(test), n_candidates // 2, dtype=np.intp))
    report = PriorReport(
        n_train=len(train),
        n_test=len(test),
        epochs=epochs,
        train_seconds=round(seconds, 3),
        final_train_loss=epoch_loss,
        test_accuracy=acc,
        test_rate_ratio=ratio,
        closest_accuracy=c_acc,
        closest_rate_ratio=c_ratio,
        strongest_accuracy=s_acc,
        strongest_rate_ratio=s_ratio,
    )
    return model, report


def _fit(
    model: PriorClassifier,
    x: torch.Tensor,
    y: torch.Tensor,
    epochs: int,
    batch_size: int,
    lr: float,
    generator: torch.Generator,
) -> float:
    """Adam on cross-entropy over shuffled minibatches; returns the last epoch's mean loss."""
    optimiser = torch.optim.Adam(model.parameters(), lr=lr)
    loss_fn = nn.CrossEntropyLoss()
    model.train()
    epoch_loss = float("nan")
    for _ in range(epochs):
        order = torch.randperm(x.shape[0], generator=generator)
        total = 0.0
        for i in range(0, x.shape[0], batch_size):
            idx = order[i : i + batch_size]
            optimiser.zero_grad()
            loss = loss_fn(model(x[idx]), y[idx])
            loss.backward()
            optimiser.step()
            total += loss.item() * idx.shape[0]
        epoch_loss = total / x.shape[0]
    return epoch_loss
