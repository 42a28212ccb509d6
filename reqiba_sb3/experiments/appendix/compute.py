"""``reqiba appendix``: the paper's Appendix checked and measured, written to ``sinr_cdf.md`` + two PNGs.

Sections of the report (every number computed here; the seeds are fixed by :class:`AppendixSettings`):

1. The analytic CDF (:func:`reqiba_sb3.analysis.sinr_cdf`) against a Monte Carlo of the same model
   (:func:`reqiba_sb3.analysis.sample_sinr`) on the heights x serving distances x LoS/NLoS x
   (m_LoS, m_NLoS) grid of the tests.
2. The analytic CDF against the env's own world (its building grid blocks links together, its BSs
   fill a square): the SINR of the env's links near the serving distance (measured, not asserted).
3. The ITU-R P.1410 LoS probability against the LoS fraction of the env's building grid per band.
4. Coverage probability of closest-BS association against height, analytic and in the env.
5. Optionally, a sweep CSV of REQIBA and the baselines trained and scored with fading on, compared
   with one without fading: does REQIBA keep its gain?
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from reqiba_sb3.analysis import empirical_cdf, los_probability, sample_sinr, sinr_cdf
from reqiba_sb3.analysis.closest_bs import closest_bs_coverage
from reqiba_sb3.analysis.env_samples import empirical_los_fraction, env_closest_sinr, env_link_sinr
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.common.file_reading import read_csv
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.experiments.appendix.results import AppendixResults, AppendixSettings


def compute(settings: AppendixSettings, progress: bool = False) -> AppendixResults:
    """Every table and curve of the report (minutes of CPU at the defaults)."""
    say = print if progress else (lambda *_: None)
    y = np.asarray(settings.thresholds_db)
    cdf_rows: list[dict[str, Any]] = []
    curves: dict[tuple[float, float, bool], dict[str, np.ndarray]] = {}
    for i, height in enumerate(settings.heights_m):
        say(f"analytic and Monte Carlo CDFs at {height:g} m")
        cfg = settings.config(height)
        for j, r_s in enumerate(settings.distances_m):
            for los in (True, False):
                for k, (m_los, m_nlos) in enumerate(settings.shapes):
                    kw: dict[str, Any] = {
                        "serving_distance_m": r_s,
                        "serving_los": los,
                        "m_los": m_los,
                        "m_nlos": m_nlos,
                    }
                    rng = np.random.default_rng([settings.seed, i, j, int(los), k])
                    analytic = sinr_cdf(y, cfg, **kw)
                    mc = empirical_cdf(sample_sinr(cfg, **kw, n_draws=settings.draws, rng=rng), y)
                    cdf_rows.append({"height": height, "distance": r_s, "los": los, "m": (m_los, m_nlos),
                                     "gap": float(np.abs(analytic - mc).max())})  # fmt: skip
                    if (m_los, m_nlos) == (10, 1):
                        curves[height, r_s, los] = {"analytic": analytic, "monte_carlo": mc}
    env_rows = _env_rows(settings, curves, say)
    los_rows = _los_rows(settings, say)
    coverage_rows = _coverage_rows(settings, say)
    return AppendixResults(cdf_rows, env_rows, los_rows, coverage_rows, curves)


def _env_rows(settings: AppendixSettings, curves: dict, say: Any) -> list[dict[str, Any]]:
    rows = []
    y = np.asarray(settings.thresholds_db)
    for i, height in enumerate(settings.heights_m):
        say(f"env links at {height:g} m ({settings.env_scenes} scenes)")
        samples = env_link_sinr(
            settings.config(height, fading=True),
            distances_m=settings.distances_m,
            tolerance_m=settings.env_tolerance_m,
            n_scenes=settings.env_scenes,
            seed=settings.seed + 1000 + i,
        )
        for (r_s, los), (sinr, distance) in samples.items():
            row = {"height": height, "distance": r_s, "los": los, "samples": int(sinr.size)}
            if sinr.size:
                env = empirical_cdf(sinr, y)
                band = band_cdf(y, settings.config(height), distance, los)
                curves[height, r_s, los].update(env=env, band=band)
                row.update(
                    max_gap=float(np.abs(curves[height, r_s, los]["analytic"] - env).max()),
                    band_gap=float(np.abs(band - env).max()),
                    mean_band_gap=float(np.abs(band - env).mean()),
                )
            rows.append(row)
    return rows


def band_cdf(
    thresholds_db: np.ndarray, config: ReqibaConfig, distances_m: np.ndarray, los: bool, bin_m: float = 1.0
) -> np.ndarray:
    """The analytic CDF (m = (10, 1)) averaged over the serving distances of a set of links (binned to
    ``bin_m``): the analytic counterpart of the env's CDF over a band of distances."""
    bins = np.round(np.asarray(distances_m) / bin_m) * bin_m
    centres, counts = np.unique(bins, return_counts=True)
    total = np.zeros(len(thresholds_db))
    for r, n in zip(centres, counts, strict=True):
        total += n * sinr_cdf(thresholds_db, config, serving_distance_m=float(r), serving_los=los)
    return total / counts.sum()


def _los_rows(settings: AppendixSettings, say: Any) -> list[dict[str, Any]]:
    rows = []
    half_side = 500.0  # the UAV's positions: the central square where the env's trajectories run
    top = settings.base.area_m / 2.0 - half_side * math.sqrt(2.0)
    edges = np.arange(0.0, top + 1e-9, settings.los_band_m)
    for i, height in enumerate(settings.heights_m):
        say(f"LoS fraction of the env's grid at {height:g} m")
        cfg = settings.config(height)
        fraction, counts = empirical_los_fraction(
            cfg,
            edges,
            n_scenes=settings.los_scenes,
            pairs_per_scene=settings.los_pairs,
            seed=settings.seed + 2000 + i,
            uav_half_side_m=half_side,
        )
        for lo, hi, f, n in zip(edges[:-1], edges[1:], fraction, counts, strict=True):
            itu = float(los_probability(np.linspace(lo, hi, 2001), cfg).mean())  # r is uniform in the band
            rows.append({"height": height, "band": (lo, hi), "env": float(f), "itu": itu, "links": int(n)})
    return rows


def _coverage_rows(settings: AppendixSettings, say: Any) -> list[dict[str, Any]]:
    rows = []
    y = np.asarray(settings.coverage_thresholds_db)
    for i, height in enumerate(settings.coverage_heights_m):
        say(f"closest-BS coverage at {height:g} m")
        analytic = closest_bs_coverage(y, settings.config(height))
        sinr = env_closest_sinr(
            settings.config(height, fading=True), n_scenes=settings.coverage_scenes, seed=settings.seed + 3000 + i
        )
        env = 1.0 - empirical_cdf(sinr, y)
        rows.append({"height": height, "analytic": analytic, "env": env, "samples": int(sinr.size)})
    return rows


# ------------------------------------------------------------------------------------------ fading sweep
#: Columns of a sweep CSV that the fading section (``text.fading_section``) reads as numbers.
SWEEP_NUMBERS = (
    "value",
    "episodes",
    "fraction_of_optimum_ratio_of_means",
    "handover_rate_per_min_mean",
    "normalised_throughput_ratio_of_means",
)


def read_sweep_rows(path: str | Path, value: float) -> dict[tuple[str, str], dict[str, Any]]:
    """``(protocol, scheme) -> row`` of a ``reqiba sweep`` CSV at one value of the swept field (the bounded
    CSV reader: the columns read present, the numbers numbers, a ``closest`` row for each protocol).

    :raises ReqibaFileError: one line naming the file and what is missing or wrong.
    """
    table = read_csv(path, "sweep CSV", required=("protocol", "scheme", "label"), numeric=SWEEP_NUMBERS)
    rows = [r for r in table if math.isclose(r["value"], value)]
    if not rows:
        raise ReqibaFileError(f"sweep CSV {path}: no row at value {value:g}")
    out = {(r["protocol"], r["scheme"]): r for r in rows}
    for protocol in ("online", "heldout"):
        if (protocol, "closest") not in out:
            raise ReqibaFileError(f"sweep CSV {path}: no {protocol} row of the closest BS at value {value:g}")
    for r in rows:  # episodes counts are shown as integers
        r["episodes"] = int(r["episodes"]) if float(r["episodes"]).is_integer() else r["episodes"]
    return out
