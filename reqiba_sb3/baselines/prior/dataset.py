"""Seeded dataset generator for the prior static classifier.

Each Monte-Carlo trial draws a UAV height ``U[height_min_m, height_max_m]``, a fresh random
scenario at that height (BSs, buildings, trajectory) and ``positions_per_scenario`` distinct steps
of its trajectory; each position is one sample: the classifier features of the candidates there and
the label = slot with the highest true directional SINR (first slot on ties). Trial ``i`` uses the
generator ``default_rng([seed, i])``, so the dataset depends only on its arguments.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reqiba_sb3.baselines.prior.features import prior_features
from reqiba_sb3.common.checks import check_int, check_seed
from reqiba_sb3.common.errors import ReqibaFileError, ReqibaValueError, shorten
from reqiba_sb3.common.file_reading import read_npz
from reqiba_sb3.common.files import atomic_path
from reqiba_sb3.common.progress import progress_bar
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import EpisodeObservations, Scenario
from reqiba_sb3.envs.limits import check_channel_limits

_ARRAYS = ("features", "labels", "candidate_sinr", "trial", "height_m")
#: Largest total of a prior dataset's arrays read (bytes, decompressed; ours).
MAX_PRIOR_DATASET_BYTES = 2**30


@dataclass(frozen=True)
class PriorDataset:
    """Samples for the prior classifier.

    :param features: raw features, shape (n, n_inputs) (float32).
    :param labels: best slot, shape (n,).
    :param candidate_sinr: true directional SINR of every slot, shape (n, zeta) (linear).
    :param trial: index of the Monte-Carlo trial (scenario) of each sample, shape (n,).
    :param height_m: UAV height of each sample, shape (n,) (m).
    """

    features: np.ndarray
    labels: np.ndarray
    candidate_sinr: np.ndarray
    trial: np.ndarray
    height_m: np.ndarray

    def __len__(self) -> int:
        return int(self.labels.shape[0])

    def subset(self, mask: np.ndarray) -> PriorDataset:
        """The samples where ``mask`` is True."""
        return PriorDataset(
            *(a[mask] for a in (self.features, self.labels, self.candidate_sinr, self.trial, self.height_m))
        )

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write as ``.npz`` (temporary file, then ``os.replace``)."""
        out = Path(path)
        with atomic_path(out) as tmp:
            np.savez_compressed(
                tmp,
                features=self.features,
                labels=self.labels,
                candidate_sinr=self.candidate_sinr,
                trial=self.trial,
                height_m=self.height_m,
            )
        return out

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> PriorDataset:
        """Read a file written by :meth:`save` (plain arrays only, at most :data:`MAX_PRIOR_DATASET_BYTES`).

        :raises ReqibaFileError: the file is missing, unreadable, over the limit, lacks an array, or
            its arrays differ in length; one line naming the file.
        """
        p = Path(path)
        if not os.path.lexists(p):  # anything else (a directory, a FIFO, /proc): the reader's reason
            raise ReqibaFileError(f"prior dataset not found: {p}")
        try:
            arrays = read_npz(p, _ARRAYS, MAX_PRIOR_DATASET_BYTES, "prior dataset")
        except ReqibaFileError as err:
            raise ReqibaFileError(
                f"{err} (not a readable .npz prior dataset: allowed a prior dataset written by `reqiba prior-train`)"
            ) from None
        return cls(**check_prior_arrays(arrays, f"prior dataset {p}"))


#: Dimensions of each array of a prior dataset: (n, n_inputs), (n,), (n, zeta), (n,), (n,).
_NDIM = {"features": 2, "labels": 1, "candidate_sinr": 2, "trial": 1, "height_m": 1}


def check_prior_arrays(arrays: dict[str, np.ndarray], where: str) -> dict[str, np.ndarray]:
    """``arrays`` if they are a prior dataset: numbers, the dimensions of :data:`_NDIM`, one length ``n``,
    finite features, integer labels that index a slot (``0 <= label < zeta``).

    :param arrays: the arrays read from a file.
    :param where: the file, for messages.
    :raises ReqibaFileError: naming the array and what is allowed.
    """
    for name, ndim in _NDIM.items():
        a = arrays[name]
        if a.dtype.kind not in "biuf" or a.ndim != ndim:
            raise ReqibaFileError(
                f"{where}: array {name!r} has dtype {a.dtype} and shape {shorten(a.shape, 60)}: allowed numbers "
                f"of {ndim} dimension(s)"
            )
    n = arrays["labels"].shape[0]
    odd = [k for k, a in arrays.items() if a.shape[0] != n]
    if odd:
        raise ReqibaFileError(f"{where}: arrays {odd} have different numbers of samples than labels ({n})")
    zeta = arrays["candidate_sinr"].shape[1]
    labels = arrays["labels"]
    if labels.dtype.kind not in "iu" or (n and (int(labels.min()) < 0 or int(labels.max()) >= zeta)):
        raise ReqibaFileError(f"{where}: labels must be integers in 0..{zeta - 1} (a slot of candidate_sinr)")
    if not bool(np.isfinite(arrays["features"]).all()):
        raise ReqibaFileError(f"{where}: array 'features' has non-finite values")
    return arrays


def generate_prior_dataset(
    config: ReqibaConfig,
    n_scenarios: int,
    positions_per_scenario: int = 10,
    seed: int = 0,
    height_min_m: float = 20.0,
    height_max_m: float = 200.0,
    n_nearest: int = 5,
    progress: bool = False,
) -> PriorDataset:
    """Generate the classifier's dataset (see the module docstring).

    :param config: base scenario configuration (its ``uav_height_m`` is replaced per trial).
    :param n_scenarios: Monte-Carlo trials (>= 1).
    :param positions_per_scenario: distinct trajectory positions sampled per trial, 1..episode_steps.
    :param seed: dataset seed (>= 0).
    :param height_min_m: lowest UAV height (m), > 0.
    :param height_max_m: highest UAV height (m), >= height_min_m.
    :param n_nearest: interferers per candidate in the features (<= n_interferers).
    :param progress: show a progress bar.
    """
    check_int("n_scenarios", n_scenarios, 1)
    check_int("positions_per_scenario", positions_per_scenario, 1, config.episode_steps)
    check_seed("seed", seed)
    check_int("n_nearest", n_nearest, 1, config.n_interferers)
    if not (0.0 < height_min_m <= height_max_m) or not np.isfinite(height_max_m):
        raise ReqibaValueError(
            f"height_min_m={height_min_m!r}, height_max_m={height_max_m!r} are invalid: "
            "allowed 0 < height_min_m <= height_max_m < inf"
        )
    trials = range(n_scenarios)
    if progress:
        trials = progress_bar(trials, desc="prior dataset", unit="scenario")
    feats, labels, sinrs, trial_ids, heights = [], [], [], [], []
    for i in trials:
        rng = np.random.default_rng([seed, i])
        height = float(rng.uniform(height_min_m, height_max_m))
        cfg = config.replace(uav_height_m=height)
        check_channel_limits(cfg)  # the env would check it: this dataset builds scenarios without one
        full = Scenario.generate(cfg, rng)
        steps = np.sort(rng.choice(cfg.episode_steps, size=positions_per_scenario, replace=False))
        # only the sampled positions: a scenario whose trajectory is those positions
        sub_cfg = cfg.replace(episode_steps=positions_per_scenario)
        fading = None if full.fading is None else full.fading.at_steps(steps)
        sc = Scenario(sub_cfg, full.bs_xy, full.grid, full.trajectory[steps], full.headings[steps], fading)
        feats.append(prior_features(EpisodeObservations.build(sc).batch(), n_nearest))
        labels.append(np.argmax(sc.candidate_sinr, axis=1))
        sinrs.append(np.asarray(sc.candidate_sinr))
        trial_ids.append(np.full(positions_per_scenario, i))
        heights.append(np.full(positions_per_scenario, height))
    return PriorDataset(
        features=np.concatenate(feats).astype(np.float32),
        labels=np.concatenate(labels).astype(np.int64),
        candidate_sinr=np.concatenate(sinrs),
        trial=np.concatenate(trial_ids).astype(np.int64),
        height_m=np.concatenate(heights),
    )
