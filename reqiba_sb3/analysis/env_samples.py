"""Samples of the env's own world, to measure how far the Appendix's model is from it (ours).

The analytic CDF assumes independent blockage per link (:func:`~reqiba_sb3.analysis.los.los_probability`)
and a Poisson process in a disc about the UAV. The env has one building grid per episode (links
through the same buildings are blocked together), a square area and a UAV that is not at its
centre. These functions draw the env's quantities over many generated scenes; the gaps are
reported in ``docs/results/sinr_cdf.md``, not asserted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import BuildingGrid, Scenario

FloatArray = NDArray[np.float64]


def empirical_los_fraction(
    config: ReqibaConfig,
    band_edges_m: ArrayLike,
    *,
    n_scenes: int,
    pairs_per_scene: int,
    seed: int,
    uav_half_side_m: float = 500.0,
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Fraction of BS-UAV links with exact LoS through the env's building grid, per distance band.

    Each scene draws a grid (:meth:`BuildingGrid.sample`), UAV positions uniform in the central
    square of half-side ``uav_half_side_m`` (where the env's trajectories run) at the config's height,
    and BSs at a horizontal distance uniform over the bands' range in a uniform direction.

    :param config: the scenario (grid, heights).
    :param band_edges_m: increasing band edges (m), the last one at most
        ``area_m / 2 - uav_half_side_m * sqrt(2)`` (BSs stay in the area).
    :param n_scenes: grids drawn.
    :param pairs_per_scene: links per grid.
    :param seed: seed of the generator.
    :param uav_half_side_m: half-side of the square of UAV positions (m).
    :return: (LoS fraction per band, links per band).
    """
    edges = np.asarray(band_edges_m, dtype=np.float64)
    if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0) or edges[0] < 0:
        raise ReqibaValueError("band_edges_m must be at least two increasing distances >= 0 m")
    if edges[-1] > config.area_m / 2.0 - uav_half_side_m * math.sqrt(2.0):
        raise ReqibaValueError(
            f"band_edges_m ends at {edges[-1]:g} m: allowed up to area_m/2 - uav_half_side_m*sqrt(2) "
            f"= {config.area_m / 2.0 - uav_half_side_m * math.sqrt(2.0):g} m (the BSs must stay in the area)"
        )
    rng = np.random.default_rng(seed)
    hits = np.zeros(edges.size - 1)
    counts = np.zeros(edges.size - 1, dtype=np.int64)
    for _ in range(n_scenes):
        grid = BuildingGrid.sample(config, rng)
        uav = rng.uniform(-uav_half_side_m, uav_half_side_m, size=(pairs_per_scene, 2))
        r = rng.uniform(edges[0], edges[-1], size=pairs_per_scene)
        theta = rng.uniform(0.0, 2.0 * math.pi, size=pairs_per_scene)
        bs = uav + r[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
        los = grid.los(bs, config.bs_height_m, uav, config.uav_height_m)
        band = np.searchsorted(edges, r, side="right") - 1
        keep = (band >= 0) & (band < edges.size - 1)
        hits += np.bincount(band[keep], weights=los[keep], minlength=edges.size - 1)
        counts += np.bincount(band[keep], minlength=edges.size - 1)
    with np.errstate(invalid="ignore"):
        return hits / counts, counts


def env_link_sinr(
    config: ReqibaConfig, *, distances_m: Sequence[float], tolerance_m: float, n_scenes: int, seed: int
) -> dict[tuple[float, bool], tuple[FloatArray, FloatArray]]:
    """Directional SINRs (linear) of the env's links near given distances, by channel type.

    Every generated scene (with the config's fading) contributes the SINR, if it were the serving
    one (:meth:`Scenario.directional_sinr`), of every (step, BS) link whose horizontal distance is
    within ``tolerance_m`` of a distance, split by the link's exact LoS.

    :param config: the scenario (``fading`` decides whether the SINRs are faded).
    :param distances_m: serving distances (m).
    :param tolerance_m: half-width of each distance band (m).
    :param n_scenes: scenes generated.
    :param seed: seed of the generator (scene i uses ``default_rng([seed, i])``).
    :return: ``(distance, los) -> (SINRs, their links' horizontal distances in m)`` for every distance
        and both channel types.
    """
    keys = [(d, los) for d in distances_m for los in (True, False)]
    sinr: dict[tuple[float, bool], list[FloatArray]] = {k: [] for k in keys}
    dist: dict[tuple[float, bool], list[FloatArray]] = {k: [] for k in keys}
    for i in range(n_scenes):
        sc = Scenario.generate(config, np.random.default_rng([seed, i]))
        for d, los in keys:
            pick = (np.abs(sc.horizontal_m - d) <= tolerance_m) & (sc.los == los)
            sinr[d, los].append(sc.directional_sinr()[pick])
            dist[d, los].append(sc.horizontal_m[pick])
    return {k: (np.concatenate(sinr[k]), np.concatenate(dist[k])) for k in keys} if n_scenes else {}


def env_closest_sinr(config: ReqibaConfig, *, n_scenes: int, seed: int) -> FloatArray:
    """Directional SINRs (linear) of closest-BS association at every step of generated scenes.

    :param config: the scenario (``fading`` decides whether the SINRs are faded).
    :param n_scenes: scenes generated (T SINRs each).
    :param seed: seed of the generator (scene i uses ``default_rng([seed, i])``).
    """
    return np.concatenate(
        [Scenario.generate(config, np.random.default_rng([seed, i])).closest_sinr for i in range(n_scenes)]
    )
