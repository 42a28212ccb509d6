"""Cost of the IPNN: the extractor's frozen torch stage, and the env's torch-free NumPy network.

Run: ``python bench/ipnn_extractor_cost.py``.

1. A replay-sized batch (2048 observations, zeta=10, xi=125) is passed through
   ``ReqibaExtractor.frozen_stage`` with a growing fraction of real (mask = 1) interferer entries;
   the time grows with the real entries, not with zeta * xi.
2. ``NumpyIPNN.power_w`` on one reset's links: T x N = 100 steps x 125 BSs = 12 500 (distance,
   LoS) pairs at one UAV height (what the predicted-SINR candidate rule evaluates per reset);
   target: well under 3 ms.
"""

from __future__ import annotations

import time

import numpy as np
import torch

import reqiba_sb3
from reqiba_sb3.envs.reqiba_env import _observation_space
from reqiba_sb3.ipnn.inference import load_numpy_ipnn
from reqiba_sb3.policies import ReqibaExtractor


def extractor_cost(batch: int = 2048, repeats: int = 5) -> None:
    torch.set_num_threads(1)
    cfg = reqiba_sb3.ReqibaConfig()
    ext = ReqibaExtractor(_observation_space(cfg))
    z, xi = cfg.n_candidates, cfg.n_interferers
    g = torch.Generator().manual_seed(0)
    print(f"torch frozen stage: batch {batch} x zeta {z} x xi {xi} = {batch * z * xi} entries")
    print(f"{'real fraction':>14} {'real entries':>13} {'ms / batch':>11}")
    for fraction in (0.0, 0.01, 0.05, 0.13, 0.5, 1.0):
        mask = (torch.rand(batch, z, xi, generator=g) < fraction).float()
        obs = {
            "height_m": torch.full((batch, 1), 100.0),
            "interferer_distance_m": torch.rand(batch, z, xi, generator=g) * 3000 * mask,
            "interferer_los": (torch.rand(batch, z, xi, generator=g) < 0.3).float() * mask,
            "interferer_mask": mask,
        }
        ext.interference_dbm(obs)
        start = time.perf_counter()
        for _ in range(repeats):
            ext.interference_dbm(obs)
        ms = 1000 * (time.perf_counter() - start) / repeats
        print(f"{fraction:14.2f} {int(mask.sum()):13d} {ms:11.1f}")


def numpy_cost(steps: int = 100, n_bs: int = 125, repeats: int = 200) -> None:
    rng = np.random.default_rng(0)
    distance = rng.uniform(0.0, 3500.0, (steps, n_bs))
    los = rng.random((steps, n_bs)) < 0.3
    net = load_numpy_ipnn()
    start = time.perf_counter()
    for _ in range(20):
        load_numpy_ipnn()
    load_us = 1e6 * (time.perf_counter() - start) / 20
    print(f"\nNumpyIPNN {net.architecture}: power_w on {distance.size} links at one height")
    for height in (20.0, 100.0, 200.0):
        net.power_w(distance, los, height)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            net.power_w(distance, los, height)
            times.append(time.perf_counter() - start)
        print(
            f"  height {height:5.0f} m: median {1e3 * np.median(times):.3f} ms, "
            f"p90 {1e3 * np.percentile(times, 90):.3f} ms per call (target: well under 3 ms)"
        )
    print(f"  load_numpy_ipnn() of an unchanged file (memoised): {load_us:.1f} us per call")


if __name__ == "__main__":
    extractor_cost()
    numpy_cost()
