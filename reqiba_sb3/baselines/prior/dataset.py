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
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import EpisodeObservations, Scenario
from reqiba_sb3.files import atomic_path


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
        """Read a file written by :meth:`save` (no pickle)."""
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"prior dataset not found: {p}")
        try:
            with np.load(p, allow_pickle=False) as data:
                arrays = {k: data[k] for k in ("features", "labels", "candidate_sinr", "trial", "height_m")}
        except KeyError as err:
            raise ValueError(f"{p} is not a prior dataset: missing array {err}") from None
        except (OSError, ValueError) as err:
            if "allow_pickle" in str(err):  # numpy's hint would be to unpickle: never
                raise ValueError(
                    f"{p} is not a readable .npz prior dataset: not a file of plain arrays (pickled data is "
                    "never loaded): allowed a prior dataset written by `reqiba prior-train`"
                ) from None
            raise ValueError(f"{p} is not a readable .npz prior dataset: {err}") from None
        n = arrays["labels"].shape[0]
        if any(a.shape[0] != n for a in arrays.values()):
            raise ValueError(f"{p}: arrays have different numbers of samples")
        return cls(**arrays)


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
    _check_int("n_scenarios", n_scenarios, 1, None)
    _check_int("positions_per_scenario", positions_per_scenario, 1, config.episode_steps)
    _check_int("seed", seed, 0, None)
    _check_int("n_nearest", n_nearest, 1, config.n_interferers)
    if not (0.0 < height_min_m <= height_max_m) or not np.isfinite(height_max_m):
        raise ValueError(
            f"height_min_m={height_min_m!r}, height_max_m={height_max_m!r} are invalid: "
            "allowed 0 < height_min_m <= height_max_m < inf"
        )
    trials = range(n_scenarios)
    if progress:
        from tqdm.auto import tqdm

        trials = tqdm(trials, desc="prior dataset", unit="scenario")
    feats, labels, sinrs, trial_ids, heights = [], [], [], [], []
    for i in trials:
        rng = np.random.default_rng([seed, i])
        height = float(rng.uniform(height_min_m, height_max_m))
        cfg = config.replace(uav_height_m=height)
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


def _check_int(name: str, value: object, low: int, high: int | None) -> None:
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool)
    if ok:
        ok = value >= low and (high is None or value <= high)
    if not ok:
        allowed = f">= {low}" if high is None else f"in {low}..{high}"
        raise ValueError(f"{name}={value!r} is invalid: expected an integer {allowed}")
