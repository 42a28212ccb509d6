"""Monte-Carlo dataset for the interference prediction network (paper Section V; docs/model.md §10).

Each trial is a fresh scenario (new building grid) with the UAV hovering at the centre of the
area at a height drawn from U[h_min, h_max] and one base station. A sample records the BS's
horizontal distance (m), the exact line of sight of the link through the building map, the UAV
height (m), the true omni-equivalent received power (dBm) and the regression target (dBm, see
below).

**Where the BS is (ours).** In the paper's trials (Sec. V) the BS is a random BS of the Poisson field,
i.e. uniform over the area; then only ~1 % of the samples are within 300 m of the UAV, where the
interferers that dominate the interference sum are and where the BS array's side lobes make the
power oscillate with the elevation. So a fraction ``log_fraction`` of the trials (default 1/2)
puts the BS at a horizontal distance log-uniform in [``LOG_DISTANCE_MIN_M``, area/sqrt(2)] instead,
with a bearing uniform over the part of that circle inside the area (every bearing below area/2);
the other trials are the paper's (``log_fraction=0`` gives exactly the paper's dataset). For the
held-out evaluation, ``distance_range_m=(lo, hi)`` draws every distance uniform in [lo, hi].

**Target and the array nulls.** The BS pattern ``mu(phi)`` of the 8-element ULA has exact nulls
(``sin phi = k/4``, and overhead), where the received power in dB goes to -inf. No smooth
regressor can follow those singularities and they carry no interference power, so the target is
the received power with the array gain floored at ``gain_floor_db`` dB below its peak ``N_t``
(default 30 dB, the side-lobe floor of the 3GPP TR 38.901 vertical element pattern)::

    target_dbm = 10*log10(p * max(mu, N_t * 10**(gain_floor_db/10)) * c * d**-alpha_z) + 30

The floor changes the target only near the nulls (measured in :func:`floor_fraction`), and the
power it adds there is at least ``-gain_floor_db`` dB below a peak-gain BS at the same distance.

Vectorisation: the trials of a batch are laid out as tiles of one large building grid (each tile
is the grid of one scenario, centred on its UAV), so one call of the exact grid line-of-sight
traversal resolves the whole batch; rays never leave their tile, so each trial sees only its own
buildings.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from reqiba_sb3.common.checks import check_int, check_number
from reqiba_sb3.common.errors import ReqibaFileError, ReqibaValueError, shorten
from reqiba_sb3.common.file_reading import MAX_METADATA_DEPTH, json_object, read_npz
from reqiba_sb3.common.files import atomic_write
from reqiba_sb3.common.progress import progress_bar
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import channel
from reqiba_sb3.envs.buildings import BuildingGrid
from reqiba_sb3.envs.limits import check_channel_limits

FloatArray = NDArray[np.float64]

#: Format tag and version written into every dataset file.
DATASET_FORMAT = "reqiba-ipnn-dataset"
DATASET_VERSION = 2
#: Versions this code reads (version 1: every BS uniform over the area, i.e. ``log_fraction = 0``).
READABLE_DATASET_VERSIONS = (1, 2)
#: Default side-lobe floor of the BS array gain in the target, dB below the peak gain N_t.
DEFAULT_GAIN_FLOOR_DB = -30.0
#: Default UAV height range of the trials (m; ours: the paper gives none).
DEFAULT_HEIGHT_RANGE_M = (0.0, 300.0)
#: Default fraction of trials whose BS is at a log-uniform distance (ours; the rest are the paper's).
DEFAULT_LOG_FRACTION = 0.5
#: Lower end of the log-uniform BS distance (m).
LOG_DISTANCE_MIN_M = 1.0
#: Trials per tile of the batched building grid (tiles per side; 12 x 12 = 144 trials per pass).
TILES_PER_SIDE = 12

_ARRAYS = ("distance_m", "los", "height_m", "power_dbm", "target_dbm")
#: Largest total of a dataset file's arrays read (bytes, decompressed; ours: 10 million samples).
MAX_DATASET_BYTES = 2**30


@dataclass(frozen=True)
class IPNNDataset:
    """Samples of the IPNN regression, one per Monte-Carlo trial.

    :param distance_m: horizontal BS-UAV distance r, shape (n,) (m).
    :param los: line of sight of the link, shape (n,) (bool).
    :param height_m: UAV height gamma, shape (n,) (m).
    :param power_dbm: true omni-equivalent received power, shape (n,) (dBm; very negative near the
        array nulls, -inf where the power is exactly 0 W).
    :param target_dbm: regression target: the power with the array gain floored, shape (n,) (dBm).
    :param config: the scenario configuration of the trials (its ``uav_height_m`` is unused).
    :param seed: seed of the generator.
    :param height_range_m: (min, max) of the uniform UAV height (m).
    :param gain_floor_db: array-gain floor of the target, dB relative to the peak gain (< 0).
    :param log_fraction: fraction of trials whose BS distance is log-uniform (the others: uniform
        over the area); unused when ``distance_range_m`` is given.
    :param distance_range_m: if given, every BS distance is uniform in this range (m).
    """

    distance_m: FloatArray
    los: NDArray[np.bool_]
    height_m: FloatArray
    power_dbm: FloatArray
    target_dbm: FloatArray
    config: ReqibaConfig
    seed: int
    height_range_m: tuple[float, float] = DEFAULT_HEIGHT_RANGE_M
    gain_floor_db: float = DEFAULT_GAIN_FLOOR_DB
    log_fraction: float = 0.0
    distance_range_m: tuple[float, float] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.distance_m.shape[0]
        for name in _ARRAYS:
            a = getattr(self, name)
            if a.shape != (n,):
                raise ReqibaValueError(f"dataset array {name!r} has shape {a.shape}, expected ({n},)")

    def __len__(self) -> int:
        return int(self.distance_m.shape[0])

    def metadata(self) -> dict[str, Any]:
        """JSON-friendly description of how the dataset was generated."""
        return {
            "format": DATASET_FORMAT,
            "version": DATASET_VERSION,
            "n_samples": len(self),
            "seed": self.seed,
            "height_range_m": list(self.height_range_m),
            "gain_floor_db": self.gain_floor_db,
            "log_fraction": self.log_fraction,
            "distance_range_m": None if self.distance_range_m is None else list(self.distance_range_m),
            "config": self.config.to_dict(),
            **self.extra,
        }


# ---------------------------------------------------------------------- channel with per-sample height
def received_power_w(
    distance_m: FloatArray,
    los: NDArray[np.bool_],
    height_m: FloatArray,
    config: ReqibaConfig,
    gain_floor_db: float | None = None,
) -> FloatArray:
    """Omni-equivalent received power ``p * mu * c * d^-alpha_z`` with a per-sample UAV height (W).

    The formula is :func:`reqiba_sb3.envs.channel.omni_power_w` (its one home); this adds only the
    gain floor in dB relative to the peak gain N_t.

    :param distance_m: horizontal distance r (m).
    :param los: line-of-sight flags (broadcast with ``distance_m``).
    :param height_m: UAV height (m), broadcast with ``distance_m``.
    :param config: the channel parameters.
    :param gain_floor_db: if given, the array gain is floored at ``N_t * 10**(gain_floor_db/10)``.
    """
    min_gain = 0.0 if gain_floor_db is None else config.bs_antenna_elements * 10.0 ** (gain_floor_db / 10.0)
    return channel.omni_power_w(distance_m, los, config, uav_height_m=height_m, min_gain=min_gain)


def target_dbm(
    distance_m: FloatArray,
    los: NDArray[np.bool_],
    height_m: FloatArray,
    config: ReqibaConfig,
    gain_floor_db: float = DEFAULT_GAIN_FLOOR_DB,
) -> FloatArray:
    """The IPNN regression target: received power with the array gain floored (dBm)."""
    return channel.to_dbm(received_power_w(distance_m, los, height_m, config, gain_floor_db))


def floor_fraction(dataset: IPNNDataset, tolerance_db: float = 0.01) -> float:
    """Fraction of samples whose target differs from the true power by more than ``tolerance_db``."""
    return float(np.mean(np.abs(dataset.target_dbm - dataset.power_dbm) > tolerance_db))


# ---------------------------------------------------------------------- generation
def max_distance_m(config: ReqibaConfig) -> float:
    """Largest horizontal distance of a BS in the area from the UAV at its centre: area/sqrt(2) (m)."""
    return config.area_m / math.sqrt(2.0)


def _check_args(
    n_trials: int,
    height_range_m: tuple[float, float],
    gain_floor_db: float,
    log_fraction: float,
    distance_range_m: tuple[float, float] | None,
    config: ReqibaConfig,
) -> None:
    check_int("n_trials", n_trials, 1)
    lo, hi = (float(v) for v in height_range_m)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
        raise ReqibaValueError(f"height_range_m={height_range_m!r} is invalid: expected finite 0 <= min < max (m)")
    check_number("gain_floor_db", gain_floor_db, "float", -math.inf, 0.0, False, False)
    check_number("log_fraction", log_fraction, "float", 0.0, 1.0)
    if distance_range_m is not None:
        top = max_distance_m(config)
        lo, hi = (float(v) for v in distance_range_m)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi <= top):
            raise ReqibaValueError(
                f"distance_range_m={distance_range_m!r} is invalid: expected 0 <= min < max <= {top:.1f} m "
                f"(area_m/sqrt(2), the farthest point of the area)"
            )


@dataclass(frozen=True)
class TrialBatch:
    """Up to ``tiles_per_side**2`` trials laid out as the tiles of one large building grid.

    :param grid: the tiled grid; tile (a, b) is cells ``[a*n, (a+1)*n) x [b*n, (b+1)*n)``.
    :param cells: cells per side n of one scenario's grid.
    :param tiles_per_side: tiles per side of the large grid.
    :param uav_xy: UAV position of each trial in grid coordinates (the centre of its tile), (m, 2) (m).
    :param offset_xy: BS position relative to its UAV, shape (m, 2) (m).
    :param height_m: UAV height of each trial, shape (m,) (m).
    """

    grid: BuildingGrid
    cells: int
    tiles_per_side: int
    uav_xy: FloatArray
    offset_xy: FloatArray
    height_m: FloatArray

    def tile_heights(self, trial: int) -> FloatArray:
        """Building heights (n, n) of the scenario of one trial (the same grid layout as ``from_config``)."""
        a, b = divmod(trial, self.tiles_per_side)
        n = self.cells
        return self.grid.heights_m[a * n : (a + 1) * n, b * n : (b + 1) * n]

    def los(self, config: ReqibaConfig) -> NDArray[np.bool_]:
        """Exact line of sight of every trial's BS-UAV link, shape (m,)."""
        return self.grid.los(self.uav_xy + self.offset_xy, config.bs_height_m, self.uav_xy, self.height_m)


def offsets_at_distance(distance_m: FloatArray, half_m: float, rng: np.random.Generator) -> FloatArray:
    """BS offsets at the given horizontal distances, bearing uniform over the arc inside the area.

    The arc is the part of the circle of radius r inside the square ``[-half, half]^2``: every
    bearing for ``r <= half``, the four arcs about the diagonals for ``half < r <= half*sqrt(2)``.

    :param distance_m: horizontal distances r, shape (m,), each <= ``half_m * sqrt(2)`` (m).
    :param half_m: half the side of the area (m).
    :param rng: draws one uniform and one quadrant per trial.
    :return: shape (m, 2) (m).
    """
    r = np.asarray(distance_m, dtype=np.float64)
    with np.errstate(divide="ignore"):
        lo = np.arccos(np.minimum(1.0, np.divide(half_m, r, out=np.full(r.shape, np.inf), where=r > 0)))
    theta = lo + rng.random(r.shape) * (np.pi / 2.0 - 2.0 * lo) + rng.integers(0, 4, r.shape) * (np.pi / 2.0)
    return np.stack([r * np.cos(theta), r * np.sin(theta)], axis=-1)


def draw_trial_batch(
    config: ReqibaConfig,
    rng: np.random.Generator,
    n: int,
    height_range_m: tuple[float, float],
    tiles_per_side: int,
    log_fraction: float = 0.0,
    distance_range_m: tuple[float, float] | None = None,
) -> TrialBatch:
    """Draw ``n <= tiles_per_side**2`` trials: building heights, BS offsets uniform over the area,
    UAV heights, then (when ``log_fraction > 0`` or ``distance_range_m`` is given) the distances
    and bearings that replace some or all of those offsets (in that order)."""
    pitch, width, cells = BuildingGrid.dimensions(config)
    k = tiles_per_side
    if not 1 <= n <= k * k:
        raise ValueError(f"n={n!r} trials do not fit in {k} x {k} tiles")
    heights = rng.rayleigh(scale=config.building_height_scale_m, size=(k * cells, k * cells))
    grid = BuildingGrid(pitch, width, heights)
    tile = np.arange(n)
    # Centre of tile (a, b) = centre of the single-scenario grid placed at cells [a*cells, (a+1)*cells).
    centre = np.asarray(grid.origin_m + (np.stack([tile // k, tile % k], axis=1) + 0.5) * cells * pitch, np.float64)
    half = config.area_m / 2.0
    offset = rng.uniform(-half, half, size=(n, 2))  # a random PPP base station is uniform in the area
    h = rng.uniform(height_range_m[0], height_range_m[1], size=n)
    if distance_range_m is not None:
        offset = offsets_at_distance(rng.uniform(distance_range_m[0], distance_range_m[1], size=n), half, rng)
    elif log_fraction > 0.0:
        near = rng.random(n) < log_fraction
        log_r = rng.uniform(math.log(LOG_DISTANCE_MIN_M), math.log(max_distance_m(config)), size=n)
        placed = offsets_at_distance(np.exp(log_r), half, rng)
        offset = np.where(near[:, None], placed, offset)
    return TrialBatch(grid, cells, k, centre, offset, h)


def generate_dataset(
    n_trials: int,
    seed: int = 0,
    config: ReqibaConfig | None = None,
    height_range_m: tuple[float, float] = DEFAULT_HEIGHT_RANGE_M,
    gain_floor_db: float = DEFAULT_GAIN_FLOOR_DB,
    progress: bool = False,
    log_fraction: float = DEFAULT_LOG_FRACTION,
    distance_range_m: tuple[float, float] | None = None,
) -> IPNNDataset:
    """Run ``n_trials`` Monte-Carlo trials (deterministic under ``seed``).

    :param n_trials: number of trials = samples.
    :param seed: seed of the NumPy generator.
    :param config: scenario configuration (default: the paper's); ``uav_height_m`` is ignored.
    :param height_range_m: (min, max) of the uniform UAV height (m).
    :param gain_floor_db: array-gain floor of the target, dB below the peak gain (< 0).
    :param progress: show a progress bar (:mod:`reqiba_sb3.common.progress`: a line every 10 % in a log).
    :param log_fraction: fraction of trials whose BS is at a log-uniform distance in
        [``LOG_DISTANCE_MIN_M``, area/sqrt(2)] (ours, default 1/2); the others put it uniformly
        over the area (the paper's trials; ``0`` gives exactly the paper's dataset).
    :param distance_range_m: if given, every trial's BS distance is uniform in this range (m),
        e.g. the held-out evaluation set; ``log_fraction`` is then unused.
    """
    cfg = config if config is not None else ReqibaConfig()
    check_channel_limits(cfg)
    _check_args(n_trials, height_range_m, gain_floor_db, log_fraction, distance_range_m, cfg)
    if distance_range_m is not None:
        distance_range_m = (float(distance_range_m[0]), float(distance_range_m[1]))
        log_fraction = 0.0
    rng = np.random.default_rng(seed)
    per_batch = TILES_PER_SIDE**2
    parts: list[tuple[FloatArray, NDArray[np.bool_], FloatArray]] = []
    bar = None
    if progress:
        bar = progress_bar(total=n_trials, desc="IPNN trials", unit="trial")
    done = 0
    while done < n_trials:
        m = min(per_batch, n_trials - done)
        batch = draw_trial_batch(cfg, rng, m, height_range_m, TILES_PER_SIDE, log_fraction, distance_range_m)
        parts.append((np.hypot(batch.offset_xy[:, 0], batch.offset_xy[:, 1]), batch.los(cfg), batch.height_m))
        done += m
        if bar is not None:
            bar.update(m)
    if bar is not None:
        bar.close()
    distance = np.concatenate([p[0] for p in parts])
    los = np.concatenate([p[1] for p in parts])
    height = np.concatenate([p[2] for p in parts])
    with np.errstate(divide="ignore"):
        power = channel.to_dbm(received_power_w(distance, los, height, cfg))
    target = target_dbm(distance, los, height, cfg, gain_floor_db)
    return IPNNDataset(
        distance,
        los,
        height,
        power,
        target,
        cfg,
        int(seed),
        (float(height_range_m[0]), float(height_range_m[1])),
        float(gain_floor_db),
        float(log_fraction),
        distance_range_m,
    )


# ---------------------------------------------------------------------- files
def save_dataset(dataset: IPNNDataset, path: str | os.PathLike[str]) -> Path:
    """Write the dataset to an ``.npz`` file (atomically: temporary file, then ``os.replace``)."""
    arrays = {name: getattr(dataset, name) for name in _ARRAYS}

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, metadata=np.array(json.dumps(dataset.metadata())), **arrays)

    return atomic_write(path, write)


def load_dataset(path: str | os.PathLike[str]) -> IPNNDataset:
    """Read a dataset written by :func:`save_dataset` (at most :data:`MAX_DATASET_BYTES` of arrays,
    none pickled, :func:`reqiba_sb3.common.file_reading.read_npz`).

    :raises ReqibaFileError: the file is missing, unreadable, over the limit, of another format or
        version, or its metadata or arrays are invalid; the message names the file and the problem.
    """
    path = Path(path)
    where = f"IPNN dataset file '{path}'"
    if not os.path.lexists(path):  # anything else (a directory, a FIFO, /proc): the reader's reason
        raise ReqibaFileError(f"{where} does not exist")
    try:
        arrays = read_npz(path, ("metadata", *_ARRAYS), MAX_DATASET_BYTES, "IPNN dataset file")
    except ReqibaFileError as err:
        raise ReqibaFileError(f"{err} (unreadable: allowed a file written by `reqiba ipnn-dataset`)") from None
    metadata = arrays.pop("metadata")
    if metadata.shape != () or metadata.dtype.kind != "U":
        raise ReqibaFileError(
            f"{where}: metadata is an array of shape {metadata.shape} and dtype {metadata.dtype}: allowed one "
            "JSON string (shape ())"
        )
    meta = json_object(str(metadata), f"{where}: metadata", depth=MAX_METADATA_DEPTH)
    if meta.get("format") != DATASET_FORMAT or meta.get("version") not in READABLE_DATASET_VERSIONS:
        raise ReqibaFileError(
            f"{where} has format {shorten(meta.get('format'))} version {shorten(meta.get('version'))}, "
            f"expected {DATASET_FORMAT!r} version {' or '.join(map(str, READABLE_DATASET_VERSIONS))}"
        )
    odd = [k for k, a in arrays.items() if a.dtype.kind not in "biuf"]
    if odd:
        raise ReqibaFileError(f"{where}: arrays {odd} are not numbers")
    try:
        span = meta.get("distance_range_m")
        return IPNNDataset(
            arrays["distance_m"].astype(np.float64),
            arrays["los"].astype(bool),
            arrays["height_m"].astype(np.float64),
            arrays["power_dbm"].astype(np.float64),
            arrays["target_dbm"].astype(np.float64),
            ReqibaConfig.from_dict(meta["config"]),
            _meta_int(meta["seed"]),
            _pair(meta["height_range_m"]),
            _meta_float(meta["gain_floor_db"]),
            _meta_float(meta.get("log_fraction", 0.0)),
            None if span is None else _pair(span),
        )
    except KeyError as err:
        raise ReqibaFileError(f"{where}: metadata lacks {err}: not a dataset of this version") from None
    except (TypeError, ValueError) as err:
        raise ReqibaFileError(f"{where}: invalid metadata or arrays: {err}") from None


def _meta_int(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"expected an integer, got {shorten(value)}")
    return value


def _meta_float(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"expected a number, got {shorten(value)}")
    return float(value)


def _pair(value: Any) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ValueError(f"expected two numbers, got {shorten(value)}")
    return _meta_float(value[0]), _meta_float(value[1])
