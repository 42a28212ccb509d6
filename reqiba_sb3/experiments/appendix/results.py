"""What the Appendix report computes (:class:`AppendixSettings`) and what it holds (:class:`AppendixResults`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reqiba_sb3.config import ReqibaConfig


@dataclass(frozen=True)
class AppendixSettings:
    """What ``reqiba appendix`` computes (defaults: the committed ``docs/results/sinr_cdf.md``).

    :param base: the scenario (Table I); its height is replaced by each height below.
    :param heights_m: UAV heights of the CDF grid (m).
    :param distances_m: serving distances of the CDF grid (m).
    :param shapes: (m_LoS, m_NLoS) pairs of the CDF grid.
    :param thresholds_db: SINR thresholds of the CDFs (dB).
    :param draws: Monte Carlo draws per case.
    :param env_scenes: env scenes per height for the env-grid CDFs (section 2).
    :param env_tolerance_m: half-width of the serving-distance band of the env's links (m).
    :param los_scenes: building grids per height for the LoS fractions (section 3).
    :param los_pairs: links per grid.
    :param los_band_m: width of the distance bands of section 3 (m).
    :param coverage_heights_m: heights of the coverage curve (section 4) (m).
    :param coverage_thresholds_db: thresholds of the coverage curve (dB).
    :param coverage_scenes: env scenes per height of the coverage curve.
    :param seed: the seed of every generator (each case derives its own from it).
    """

    base: ReqibaConfig = field(default_factory=ReqibaConfig)
    heights_m: tuple[float, ...] = (20.0, 100.0, 200.0)
    distances_m: tuple[float, ...] = (150.0, 600.0)
    shapes: tuple[tuple[int, int], ...] = ((1, 1), (2, 2), (10, 1))
    thresholds_db: tuple[float, ...] = tuple(float(x) for x in range(-20, 41))
    draws: int = 40_000
    env_scenes: int = 300
    env_tolerance_m: float = 10.0
    los_scenes: int = 40
    los_pairs: int = 20_000
    los_band_m: float = 100.0
    coverage_heights_m: tuple[float, ...] = (20.0, 40.0, 60.0, 80.0, 100.0, 125.0, 150.0, 200.0, 250.0, 300.0)
    coverage_thresholds_db: tuple[float, ...] = (0.0, 10.0)
    coverage_scenes: int = 100
    seed: int = 0

    def config(self, height_m: float, fading: bool = False) -> ReqibaConfig:
        """The base scenario at a height; with Nakagami fading of m = (10, 1) (the analytic defaults) if ``fading``."""
        return self.base.replace(
            uav_height_m=height_m, fading="nakagami" if fading else "none", nakagami_m_los=10.0, nakagami_m_nlos=1.0
        )


@dataclass
class AppendixResults:
    """The computed tables (rows are plain dicts) and curves of the report."""

    cdf_rows: list[dict[str, Any]]
    env_rows: list[dict[str, Any]]
    los_rows: list[dict[str, Any]]
    coverage_rows: list[dict[str, Any]]
    curves: dict[tuple[float, float, bool], dict[str, np.ndarray]]
