"""ITU-R P.1410 building grid and exact line-of-sight tests through it.

Units: metres. The grid has pitch ``P = 1000/sqrt(beta)``, building width ``W = 1000*sqrt(delta/beta)``,
``n = round(area/P)`` cells per side and origin ``x0 = -n*P/2`` (SPEC section 2). Building (i, j)
(i along x, j along y) is the open box
``(x0+i*P+(P-W)/2, x0+i*P+(P+W)/2) x (same with j) x (0, heights[i, j])``.

Line of sight: the 3-D segment between two points is blocked iff it passes through the *interior*
of some building box, i.e. its horizontal projection crosses a footprint over a part of positive
length and the building is taller than the lower end of the segment over that part (the height is
linear along the segment). A segment that only touches a building (grazes a corner, runs along a
wall, or meets a roof exactly at the roof height) keeps line of sight.

Two implementations are provided: :func:`los_reference`, a direct shapely test against every
building (slow, obviously correct), and :meth:`BuildingGrid.los`, a vectorised grid traversal that
agrees with it exactly and is what the environment uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from reqiba_sb3.config import ReqibaConfig

#: Columns processed per pass of the vectorised traversal (rays already blocked stop early).
_CHUNK_COLUMNS = 4


@dataclass(frozen=True)
class BuildingGrid:
    """The building grid of one scenario.

    :param pitch_m: grid pitch P (m).
    :param width_m: building side W (m), ``0 < W < P``.
    :param heights_m: building heights, shape (n, n), index [i, j] with i along x (m).
    """

    pitch_m: float
    width_m: float
    heights_m: NDArray[np.float64]

    def __post_init__(self) -> None:
        h = np.asarray(self.heights_m, dtype=np.float64)
        if h.ndim != 2 or h.shape[0] != h.shape[1]:
            raise ValueError(f"building heights must be a square (n, n) array, got shape {h.shape}")
        if not np.all(np.isfinite(h)) or np.any(h < 0):
            raise ValueError("building heights must be finite and >= 0 m")
        h = h.copy()
        h.setflags(write=False)
        object.__setattr__(self, "heights_m", h)

    # ------------------------------------------------------------------ construction
    @staticmethod
    def dimensions(config: ReqibaConfig) -> tuple[float, float, int]:
        """(pitch P, width W, cells per side n) of the grid for a configuration."""
        beta = config.building_density_per_km2
        pitch = 1000.0 / math.sqrt(beta)
        width = 1000.0 * math.sqrt(config.building_coverage / beta)
        n = round(config.area_m / pitch)
        return pitch, width, n

    @classmethod
    def from_config(cls, config: ReqibaConfig, heights_m: NDArray[np.float64]) -> BuildingGrid:
        """Grid of ``config`` with the given heights, which must have shape (n, n)."""
        pitch, width, n = cls.dimensions(config)
        h = np.asarray(heights_m, dtype=np.float64)
        if h.shape != (n, n):
            raise ValueError(
                f"building_heights has shape {h.shape}, expected ({n}, {n}) for area_m={config.area_m:g} "
                f"and building_density_per_km2={config.building_density_per_km2:g}"
            )
        return cls(pitch, width, h)

    @classmethod
    def sample(cls, config: ReqibaConfig, rng: np.random.Generator) -> BuildingGrid:
        """Grid of ``config`` with Rayleigh(kappa) heights drawn from ``rng``."""
        _, _, n = cls.dimensions(config)
        heights = rng.rayleigh(scale=config.building_height_scale_m, size=(n, n))
        return cls.from_config(config, heights)

    # ------------------------------------------------------------------ geometry
    @property
    def n(self) -> int:
        """Cells per side."""
        return int(self.heights_m.shape[0])

    @property
    def origin_m(self) -> float:
        """Grid origin x0 = y0 = -n*P/2 (m)."""
        return -self.n * self.pitch_m / 2.0

    @property
    def gap_m(self) -> float:
        """Offset (P - W)/2 of a building inside its cell (m)."""
        return (self.pitch_m - self.width_m) / 2.0

    def footprints(self) -> NDArray[np.float64]:
        """Footprints as (n, n, 4) arrays ``[x_lo, x_hi, y_lo, y_hi]`` (m)."""
        lo = self.origin_m + np.arange(self.n) * self.pitch_m + self.gap_m
        hi = lo + self.width_m
        out = np.empty((self.n, self.n, 4))
        out[..., 0] = lo[:, None]
        out[..., 1] = hi[:, None]
        out[..., 2] = lo[None, :]
        out[..., 3] = hi[None, :]
        return out

    # ------------------------------------------------------------------ line of sight
    def los(
        self,
        a_xy: NDArray[np.float64],
        a_height_m: NDArray[np.float64] | float,
        b_xy: NDArray[np.float64],
        b_height_m: NDArray[np.float64] | float,
    ) -> NDArray[np.bool_]:
        """Exact line of sight of the 3-D segments a -> b (vectorised grid traversal).

        :param a_xy: horizontal positions of one end, shape (M, 2) (m).
        :param a_height_m: heights of that end, scalar or shape (M,) (m).
        :param b_xy: horizontal positions of the other end, shape (M, 2) (m).
        :param b_height_m: heights of the other end, scalar or shape (M,) (m).
        :return: shape (M,), True where no building blocks the segment.
        """
        a_xy = np.asarray(a_xy, dtype=np.float64).reshape(-1, 2)
        b_xy = np.asarray(b_xy, dtype=np.float64).reshape(-1, 2)
        m = a_xy.shape[0]
        ha = np.broadcast_to(np.asarray(a_height_m, dtype=np.float64), (m,))
        hb = np.broadcast_to(np.asarray(b_height_m, dtype=np.float64), (m,))
        # Start every ray at its lower end: blocking is most likely there, so most rays are
        # resolved by the first pass.
        swap = hb < ha
        p0 = np.where(swap[:, None], b_xy, a_xy)
        p1 = np.where(swap[:, None], a_xy, b_xy)
        h0 = np.where(swap, hb, ha)
        h1 = np.where(swap, ha, hb)
        blocked = np.zeros(m, dtype=bool)

        d = p1 - p0
        point = (d[:, 0] == 0.0) & (d[:, 1] == 0.0)
        if np.any(point):
            blocked[point] = self._blocked_vertical(p0[point], h0[point])
        x_major = ~point & (np.abs(d[:, 0]) >= np.abs(d[:, 1]))
        y_major = ~point & ~x_major
        if np.any(x_major):
            blocked[x_major] = self._blocked_major(p0[x_major], p1[x_major], h0[x_major], h1[x_major], self.heights_m)
        if np.any(y_major):
            # Swap the roles of x and y (the grid is the same along both axes).
            blocked[y_major] = self._blocked_major(
                p0[y_major][:, ::-1], p1[y_major][:, ::-1], h0[y_major], h1[y_major], self.heights_m.T
            )
        return ~blocked

    def _blocked_vertical(self, xy: NDArray[np.float64], h_low: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Segments with no horizontal extent: blocked iff strictly inside a footprint that is
        taller than the lower end."""
        g, w, pitch, x0 = self.gap_m, self.width_m, self.pitch_m, self.origin_m
        i = np.floor((xy - x0) / pitch).astype(np.int64)
        inside_grid = np.all((i >= 0) & (i < self.n), axis=1)
        off = xy - (x0 + i * pitch + g)
        inside = inside_grid & np.all((off > 0) & (off < w), axis=1)
        ic = np.clip(i, 0, self.n - 1)
        return inside & (self.heights_m[ic[:, 0], ic[:, 1]] > h_low)

    def _blocked_major(
        self,
        p0: NDArray[np.float64],
        p1: NDArray[np.float64],
        h0: NDArray[np.float64],
        h1: NDArray[np.float64],
        heights: NDArray[np.float64],
    ) -> NDArray[np.bool_]:
        """Rays whose x-extent is at least their y-extent; ``heights`` is indexed [column, row]."""
        n, pitch, w, g, x0 = self.n, self.pitch_m, self.width_m, self.gap_m, self.origin_m
        m = p0.shape[0]
        blocked = np.zeros(m, dtype=bool)
        h_max = float(heights.max()) if heights.size else 0.0
        heights_flat = np.ascontiguousarray(heights).reshape(-1)
        dx = p1[:, 0] - p0[:, 0]
        dy = p1[:, 1] - p0[:, 1]
        dh = h1 - h0
        # Beyond s_stop the ray is higher than every building: only [0, s_stop] can block.
        with np.errstate(divide="ignore", invalid="ignore"):
            s_stop = np.where(dh > 0, (h_max - h0) / dh, 1.0)
        s_stop = np.clip(s_stop, 0.0, 1.0)
        never = h0 >= h_max  # the whole ray is at or above the tallest roof
        x_end = p0[:, 0] + s_stop * dx
        # Conservative column range (exact interval tests below discard extra columns).
        step = np.sign(dx).astype(np.int64)
        c_first = np.floor((p0[:, 0] - x0) / pitch).astype(np.int64)
        c_last = np.floor((x_end - x0) / pitch).astype(np.int64)
        count = np.abs(c_last - c_first) + 1
        count[never] = 0
        alive = np.flatnonzero(count > 0)
        k0 = 0
        while alive.size:
            ks = k0 + np.arange(_CHUNK_COLUMNS)
            valid = ks[None, :] < count[alive, None]
            cols = c_first[alive, None] + step[alive, None] * ks[None, :]
            valid &= (cols >= 0) & (cols < n)
            ax, ay = p0[alive, 0, None], p0[alive, 1, None]
            rdx, rdy = dx[alive, None], dy[alive, None]
            x_lo = x0 + cols * pitch + g
            sx1 = (x_lo - ax) / rdx
            sx2 = (x_lo + w - ax) / rdx
            s_a = np.maximum(np.minimum(sx1, sx2), 0.0)
            s_b = np.minimum(np.maximum(sx1, sx2), 1.0)
            valid &= s_b > s_a
            ya = ay + s_a * rdy
            yb = ay + s_b * rdy
            y_min = np.minimum(ya, yb)
            r_base = np.floor((y_min - x0 - g - w) / pitch).astype(np.int64)
            # The y-range within a building column spans <= W < P, so at most two building rows
            # are crossed; three candidates keep that exact despite rounding in r_base.
            rows = r_base[..., None] + np.arange(3)
            ok = valid[..., None] & (rows >= 0) & (rows < n)
            y_lo = x0 + rows * pitch + g
            ay3, rdy3 = ay[..., None], rdy[..., None]
            with np.errstate(divide="ignore", invalid="ignore"):
                sy1 = (y_lo - ay3) / rdy3
                sy2 = (y_lo + w - ay3) / rdy3
            sy_lo = np.minimum(sy1, sy2)
            sy_hi = np.maximum(sy1, sy2)
            flat = rdy3 == 0.0
            if np.any(flat):  # horizontal rays: inside the row's open y-interval or not at all
                inside = (ay3 > y_lo) & (ay3 < y_lo + w)
                sy_lo = np.where(flat, np.where(inside, -np.inf, np.inf), sy_lo)
                sy_hi = np.where(flat, np.where(inside, np.inf, -np.inf), sy_hi)
            s3 = np.maximum(s_a[..., None], sy_lo)
            ok &= np.minimum(s_b[..., None], sy_hi) > s3
            z_low = h0[alive, None, None] + dh[alive, None, None] * s3  # rising ray: entry is lowest
            flat_index = np.clip(cols[..., None] * n + rows, 0, n * n - 1)  # masked by ok when off-grid
            bh = np.take(heights_flat, flat_index)
            hit = np.any(ok & (bh > z_low), axis=2)
            blocked[alive] = hit.any(axis=1)
            k0 += _CHUNK_COLUMNS
            alive = alive[~blocked[alive] & (count[alive] > k0)]
        return blocked


def los_reference(
    grid: BuildingGrid,
    a_xy: NDArray[np.float64],
    a_height_m: NDArray[np.float64] | float,
    b_xy: NDArray[np.float64],
    b_height_m: NDArray[np.float64] | float,
) -> NDArray[np.bool_]:
    """Slow exact line of sight with shapely, one segment at a time, against every building.

    For each building whose footprint *interior* the horizontal segment meets (DE-9IM
    ``T********``), the crossed part is the intersection segment; the ray is blocked there iff the
    building is taller than the lower of the two ray heights at the ends of that part. Same
    arguments and result as :meth:`BuildingGrid.los`.
    """
    import shapely

    a_xy = np.asarray(a_xy, dtype=np.float64).reshape(-1, 2)
    b_xy = np.asarray(b_xy, dtype=np.float64).reshape(-1, 2)
    m = a_xy.shape[0]
    ha = np.broadcast_to(np.asarray(a_height_m, dtype=np.float64), (m,))
    hb = np.broadcast_to(np.asarray(b_height_m, dtype=np.float64), (m,))
    fp = grid.footprints().reshape(-1, 4)
    heights = grid.heights_m.reshape(-1)
    boxes = shapely.box(fp[:, 0], fp[:, 2], fp[:, 1], fp[:, 3])
    out = np.ones(m, dtype=bool)
    for k in range(m):
        a, b = a_xy[k], b_xy[k]
        length = float(np.hypot(*(b - a)))
        if length == 0.0:
            inside = shapely.contains_xy(boxes, a[0], a[1])
            out[k] = not np.any(inside & (heights > min(ha[k], hb[k])))
            continue
        line = shapely.LineString([a, b])
        crossing = shapely.relate_pattern(line, boxes, "T********")
        for idx in np.flatnonzero(crossing):
            part = np.asarray(shapely.get_coordinates(shapely.intersection(line, boxes[idx])))
            frac = np.hypot(part[:, 0] - a[0], part[:, 1] - a[1]) / length
            z = ha[k] + (hb[k] - ha[k]) * frac
            if heights[idx] > z.min():
                out[k] = False
                break
    return out
