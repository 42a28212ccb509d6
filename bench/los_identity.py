"""Whether two source trees' line of sight agrees on many hard rays (prints JSON).

Each tree (its own ``reqiba_sb3``, in a subprocess: ``tree_runs.py``) evaluates ``BuildingGrid.los`` on the
same rays over ``--grids`` random building grids (building densities 100-2000 per km^2, 2 km areas) and prints
the SHA-256 of the results: rays between uniform points (ends up to 200 m beside the grid), axis-parallel rays,
very short rays, rays with both ends on cell or footprint edges, 45-degree rays, flat rays (both ends at one
height, also exactly at roof heights), rising and falling. Identical hashes mean identical results on every ray.

    python bench/los_identity.py --trees /path/base /path/new [--grids 300]
"""

from __future__ import annotations

import argparse
import json

from tree_runs import run_in_tree

RAYS = r"""
import hashlib, json, sys
import numpy as np
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs.buildings import BuildingGrid
rng = np.random.default_rng(0)
out = []
for _ in range(int(sys.argv[1])):
    beta = float(rng.choice([100.0, 300.0, 1000.0, 2000.0]))
    cfg = ReqibaConfig(building_density_per_km2=beta, area_m=2000.0, episode_steps=50, bs_density_per_km2=20.0)
    grid = BuildingGrid.sample(cfg, rng)
    m = 3000
    a, b = rng.uniform(-1200, 1200, (m, 2)), rng.uniform(-1200, 1200, (m, 2))
    b[: m // 10, 1] = a[: m // 10, 1]
    b[m // 10 : m // 5, 0] = a[m // 10 : m // 5, 0]
    b[m // 4 : m // 3] = a[m // 4 : m // 3] + rng.normal(0, 20, (m // 3 - m // 4, 2))
    p, x0 = grid.pitch_m, grid.origin_m
    edges = [0.0, grid.gap_m, grid.gap_m + grid.width_m]
    q = slice(m // 3, m // 2)
    for end in (a, b):
        end[q] = x0 + np.round((end[q] - x0) / p) * p + rng.choice(edges, (m // 2 - m // 3, 2))
    d = slice(m // 2, m // 2 + 300)
    length = rng.uniform(-500, 500, 300)
    b[d] = a[d] + np.stack([length, length * rng.choice([1.0, -1.0], 300)], axis=1)
    ha, hb = rng.uniform(0, 120, m), rng.uniform(0, 200, m)
    hb[:200] = ha[:200]
    roofs = np.round(grid.heights_m.ravel()[rng.integers(0, grid.n**2, 300)], 6)
    ha[-300:] = roofs
    hb[-300:] = roofs
    with np.errstate(invalid="ignore"):
        out.append(grid.los(a, ha, b, hb))
res = np.concatenate(out)
print(json.dumps({"rays": int(res.size), "los_fraction": float(res.mean()),
                  "sha256": hashlib.sha256(res.tobytes()).hexdigest()[:16]}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", nargs=2, required=True, metavar=("BASE", "NEW"))
    parser.add_argument("--grids", type=int, default=300)
    args = parser.parse_args()
    runs = {}
    for tree in args.trees:
        done = run_in_tree(tree, RAYS, [str(args.grids)])
        runs[tree] = json.loads(done.stdout.strip().splitlines()[-1])
    hashes = {run["sha256"] for run in runs.values()}
    print(json.dumps({"benchmark": "los_identity", "grids": args.grids, "identical": len(hashes) == 1, "runs": runs}))


if __name__ == "__main__":
    main()
