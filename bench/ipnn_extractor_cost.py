"""Cost of the extractor's frozen IPNN stage versus the number of real interferers.

Run: ``python bench/ipnn_extractor_cost.py``. A replay-sized batch (2048 observations, zeta=10,
xi=125) is passed through ``ReqibaExtractor.frozen_stage`` with a growing fraction of real
(mask = 1) interferer entries; the time grows with the real entries, not with zeta * xi.
"""

from __future__ import annotations

import time

import torch

import reqiba_sb3
from reqiba_sb3.envs.reqiba_env import _observation_space
from reqiba_sb3.policies import ReqibaExtractor


def main(batch: int = 2048, repeats: int = 5) -> None:
    torch.set_num_threads(1)
    cfg = reqiba_sb3.ReqibaConfig()
    ext = ReqibaExtractor(_observation_space(cfg))
    z, xi = cfg.n_candidates, cfg.n_interferers
    g = torch.Generator().manual_seed(0)
    print(f"batch {batch} x zeta {z} x xi {xi} = {batch * z * xi} entries")
    print(f"{'real fraction':>14} {'real entries':>13} {'ms / batch':>11}")
    for fraction in (0.0, 0.01, 0.05, 0.13, 0.5, 1.0):
        mask = (torch.rand(batch, z, xi, generator=g) < fraction).float()
        obs = {
            "height_m": torch.full((batch, 1), 100.0),
            "interferer_distance_m": torch.rand(batch, z, xi, generator=g) * 3000 * mask,
            "interferer_los": (torch.rand(batch, z, xi, generator=g) < 0.3).float() * mask,
            "interferer_mask": mask,
        }
        ext.frozen_stage(obs)
        start = time.perf_counter()
        for _ in range(repeats):
            ext.frozen_stage(obs)
        ms = 1000 * (time.perf_counter() - start) / repeats
        print(f"{fraction:14.2f} {int(mask.sum()):13d} {ms:11.1f}")


if __name__ == "__main__":
    main()
