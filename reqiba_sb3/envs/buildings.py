"""ITU-R P.1410 building grid and exact line-of-sight tests through it.

Units: metres. The grid has pitch ``P = 1000/sqrt(beta)``, building width ``W = 1000*sqrt(delta/beta)``,
``n = round(area/P)`` cells per side and origin ``x0 = -n*P/2`` (docs/model.md §3). Building (i, j)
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
from reqiba_sb3.errors import ReqibaValueError

#: Columns in the first pass of the vectorised traversal; each later pass doubles it, and rays
#: already blocked stop early (most rays are blocked next to their low end).
_FIRST_CHUNK_COLUMNS = 3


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
            raise ReqibaValueError(f"building heights must be a square (n, n) array, got shape {h.shape}")
        if not np.all(np.isfinite(h)) or np.any(h < 0):
            raise ReqibaValueError("building heights must be finite and >= 0 m")
        h = h.copy()
        h.setflags(write=False)
        object.__setattr__(self, "heights_m", h)

    # ------------------------------------------------------------------ construction
    @staticmethod
    def dimensions(config: ReqibaConfig) -> tuple[float, float, int]:
        """(pitch P, width W, cells per side n) of the grid for a configuration."""
        beta = config.building_density_per_km2
        pitch = config.building_pitch_m
        width = 1000.0 * math.sqrt(config.building_coverage / beta)
        n = round(config.area_m / pitch)
        return pitch, width, n

    @classmethod
    def from_config(cls, config: ReqibaConfig, heights_m: NDArray[np.float64]) -> BuildingGrid:
        """Grid of ``config`` with the given heights, which must have shape (n, n)."""
        pitch, width, n = cls.dimensions(config)
        h = np.asarray(heights_m, dtype=np.float64)
        if h.shape != (n, n):
            raise ReqibaValueError(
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
        rays = np.flatnonzero(~point)
        if rays.size:
            # Rotate every ray so that its major axis is "u" (x for x-major rays, y otherwise):
            # along u it crosses one building column per grid cell, and within a column its
            # extent along the minor axis "v" is <= W < P, so it meets at most two buildings.
            y_major = np.abs(d[rays, 1]) > np.abs(d[rays, 0])
            q0 = np.where(y_major[:, None], p0[rays][:, ::-1], p0[rays])
            q1 = np.where(y_major[:, None], p1[rays][:, ::-1], p1[rays])
            blocked[rays] = self._blocked_rays(q0, q1, h0[rays], h1[rays], y_major)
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

    def _blocked_rays(
        self,
        p0: NDArray[np.float64],
        p1: NDArray[np.float64],
        h0: NDArray[np.float64],
        h1: NDArray[np.float64],
        swapped: NDArray[np.bool_],
    ) -> NDArray[np.bool_]:
        """Blocking of rays given in (u, v) coordinates with |du| >= |dv| > 0 or |du| > 0, rising
        from p0 (h1 >= h0). ``swapped`` marks rays whose (u, v) is (y, x)."""
        n, pitch, w, g, x0 = self.n, self.pitch_m, self.width_m, self.gap_m, self.origin_m
        m = p0.shape[0]
        blocked = np.zeros(m, dtype=bool)
        heights_flat = self.heights_m.reshape(-1)  # index i*n + j, i along x
        h_max = float(heights_flat.max()) if heights_flat.size else 0.0
        du = p1[:, 0] - p0[:, 0]
        dv = p1[:, 1] - p0[:, 1]
        dh = h1 - h0
        # Beyond s_stop the ray is higher than every building: only [0, s_stop] can block.
        with np.errstate(divide="ignore", invalid="ignore"):
            s_stop = np.where(dh > 0, (h_max - h0) / dh, 1.0)
        s_stop = np.clip(s_stop, 0.0, 1.0)
        u_end = p0[:, 0] + s_stop * du
        # Conservative column range from the start cell (exact interval tests discard extras).
        step = np.sign(du).astype(np.int64)
        c_first = np.floor((p0[:, 0] - x0) / pitch).astype(np.int64)
        count = np.abs(np.floor((u_end - x0) / pitch).astype(np.int64) - c_first) + 1
        count[h0 >= h_max] = 0  # the whole ray is at or above the tallest roof
        # flat index = column * col_stride + row * row_stride (columns are along x unless swapped)
        col_stride = np.where(swapped, 1, n)
        row_stride = np.where(swapped, n, 1)
        alive = np.flatnonzero(count > 0)
        k0 = 0
        chunk = _FIRST_CHUNK_COLUMNS
        row_offsets = np.arange(2)
        while alive.size:
            ks = k0 + np.arange(chunk)
            valid = ks[None, :] < count[alive, None]
            cols = c_first[alive, None] + step[alive, None] * ks[None, :]
            valid &= (cols >= 0) & (cols < n)
            au, av = p0[alive, 0, None], p0[alive, 1, None]
            rdu, rdv = du[alive, None], dv[alive, None]
            u_lo = x0 + cols * pitch + g
            su1 = (u_lo - au) / rdu
            su2 = (u_lo + w - au) / rdu
            s_a = np.maximum(np.minimum(su1, su2), 0.0)
            s_b = np.minimum(np.maximum(su1, su2), 1.0)
            valid &= s_b > s_a
            v_min = av + np.minimum(s_a * rdv, s_b * rdv)
            # The first row whose top edge is above v_min (rounding fixed up with the same edge
            # formula as below), and the next one: the span <= W < P reaches no further row.
            first = np.floor((v_min - x0 - g - w) / pitch).astype(np.int64) + 1
            first -= (x0 + (first - 1) * pitch + g + w) > v_min
            first += (x0 + first * pitch + g + w) <= v_min
            rows = first[..., None] + row_offsets
            ok = valid[..., None] & (rows >= 0) & (rows < n)
            v_lo = x0 + rows * pitch + g
            av3, rdv3 = av[..., None], rdv[..., None]
            with np.errstate(divide="ignore", invalid="ignore"):
                sv1 = (v_lo - av3) / rdv3
                sv2 = (v_lo + w - av3) / rdv3
            sv_lo = np.minimum(sv1, sv2)
            sv_hi = np.maximum(sv1, sv2)
            flat = rdv3 == 0.0
            if np.any(flat):  # rays parallel to u: inside the row's open v-interval or not at all
                inside = (av3 > v_lo) & (av3 < v_lo + w)
                sv_lo = np.where(flat, np.where(inside, -np.inf, np.inf), sv_lo)
                sv_hi = np.where(flat, np.where(inside, np.inf, -np.inf), sv_hi)
            s3 = np.maximum(s_a[..., None], sv_lo)
            ok &= np.minimum(s_b[..., None], sv_hi) > s3
            z_low = h0[alive, None, None] + dh[alive, None, None] * s3  # rising ray: entry is lowest
            flat_index = cols[..., None] * col_stride[alive, None, None] + rows * row_stride[alive, None, None]
            bh = np.take(heights_flat, np.clip(flat_index, 0, n * n - 1))  # off-grid entries are masked by ok
            blocked[alive] = np.any(ok & (bh > z_low), axis=(1, 2))
            k0 += chunk
            chunk *= 2  # rays still alive after the first columns are mostly clear: take longer strides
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
