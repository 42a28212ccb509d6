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
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import shapely
from numpy.typing import NDArray

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig

#: Columns in the first pass of the vectorised traversal; each later pass doubles it, and rays
#: already blocked stop early (most rays are blocked next to their low end, many in its own column).
#: Measured (docs/benchmarks.md): 1 is the fastest of 1-4 in every scenario tried.
_FIRST_CHUNK_COLUMNS = 1
#: Slack of the column screen (m): rows within it of the ray's v-range count as touched, and the ray is
#: taken this much lower (scaled by its heights), far above float64 rounding at the grid's scale.
_SCREEN_TOLERANCE_M = 1e-6
#: Rows of -inf padding on either side of the screen's table, and the shift of its float row numbers: the
#: rows of rays within the padding are >= 0, where NumPy's float-to-int truncation is floor (rays reaching
#: beyond it, far beside the grid, have their rows clipped to the -inf rows next to the grid).
_ROW_SHIFT = 64


class _ColumnScreen(NamedTuple):
    """The column screen of the walking rays of :meth:`BuildingGrid._blocked_rays`, per walking ray (its index k
    into these arrays), each quantity affine in the column counter j as ``x_a + x_b * j``."""

    #: the walking rays: indices into the per-ray arrays
    alive: NDArray[np.intp]
    #: the first on-grid column of the ray (along u), and the number of its on-grid columns
    c_lo: NDArray[np.int64]
    span: NDArray[np.int64]
    #: its direction along u (+1 or -1): column j is ``c_lo + rstep * j``
    rstep: NDArray[np.int64]
    #: the ray's height where it enters column j's footprints, less the tolerance (m); at j = 0 ``z_first``
    z_first: NDArray[np.float64]
    z_a: NDArray[np.float64]
    z_b: NDArray[np.float64]
    #: the float row numbers (shifted by _ROW_SHIFT) of the first and the last row touched in column j
    first_a: NDArray[np.float64]
    last_a: NDArray[np.float64]
    row_b: NDArray[np.float64]
    #: the offset of column j in the screen's flat table of rows
    column_a: NDArray[np.int64]
    column_b: NDArray[np.int64]
    #: whether some ray's rows reach beyond the table's padding (then rows are clipped to it)
    clip_rows: bool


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
    #: the column screen's table (:meth:`_screen_rows`), built on first use
    _tables: dict[str, NDArray[np.float64]] = field(default_factory=dict, init=False, repr=False, compare=False)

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
        # Start every ray at its lower end: blocking is most likely there, so most rays are
        # resolved by the first pass. Coordinates go as separate x and y arrays (NumPy loops fast
        # over long axes, slowly over a last axis of length 2). Heights given as two numbers (the
        # env's) stay numbers: the same values in every operation, without arrays of them.
        x0, y0, x1, y1 = a_xy[:, 0], a_xy[:, 1], b_xy[:, 0], b_xy[:, 1]
        h0: NDArray[np.float64] | float
        h1: NDArray[np.float64] | float
        if np.ndim(a_height_m) == 0 and np.ndim(b_height_m) == 0:
            h0, h1 = np.float64(a_height_m), np.float64(b_height_m)  # NumPy's float rules (errstate)
            if h1 < h0:
                x0, y0, x1, y1, h0, h1 = x1, y1, x0, y0, h1, h0
        else:
            ha = np.broadcast_to(np.asarray(a_height_m, dtype=np.float64), (m,))
            hb = np.broadcast_to(np.asarray(b_height_m, dtype=np.float64), (m,))
            swap = hb < ha
            if np.any(swap):
                x0, x1 = np.where(swap, x1, x0), np.where(swap, x0, x1)
                y0, y1 = np.where(swap, y1, y0), np.where(swap, y0, y1)
            h0 = np.where(swap, hb, ha)
            h1 = np.where(swap, ha, hb)
        blocked = np.zeros(m, dtype=bool)

        dx = x1 - x0
        dy = y1 - y0
        point = (dx == 0.0) & (dy == 0.0)
        if np.any(point):
            blocked[point] = self._blocked_vertical(np.stack([x0[point], y0[point]], axis=1), _pick(h0, point))
            rays = np.flatnonzero(~point)
            x0, y0, dx, dy = (v[rays] for v in (x0, y0, dx, dy))
            h0, h1 = _pick(h0, rays), _pick(h1, rays)
        else:
            rays = None
        if x0.size:
            # Rotate every ray so that its major axis is "u" (x for x-major rays, y otherwise):
            # along u it crosses one building column per grid cell, and within a column its
            # extent along the minor axis "v" is <= W < P, so it meets at most two buildings.
            y_major = np.abs(dy) > np.abs(dx)
            u0, v0 = np.where(y_major, y0, x0), np.where(y_major, x0, y0)
            du, dv = np.where(y_major, dy, dx), np.where(y_major, dx, dy)
            hit = self._blocked_rays(u0, v0, du, dv, h0, h1 - h0, y_major)
            if rays is None:
                blocked = hit
            else:
                blocked[rays] = hit
        return ~blocked

    def buried(self, xy: NDArray[np.float64], height_m: float) -> NDArray[np.bool_]:
        """Points inside a building: strictly inside its footprint and below its roof, both by more than the
        column screen's tolerance (1e-6 m). Every segment from such a point is blocked (it starts in the
        building's interior), and :meth:`los` finds exactly that, so a caller may leave such points' segments out.

        :param xy: horizontal positions, shape (M, 2) (m).
        :param height_m: their height (m).
        :return: shape (M,).
        """
        return self._inside_below_roof(np.asarray(xy, dtype=np.float64).reshape(-1, 2), height_m, _SCREEN_TOLERANCE_M)

    def _blocked_vertical(self, xy: NDArray[np.float64], h_low: NDArray[np.float64] | float) -> NDArray[np.bool_]:
        """Segments with no horizontal extent: blocked iff strictly inside a footprint that is
        taller than the lower end."""
        return self._inside_below_roof(xy, h_low, 0.0)

    def _inside_below_roof(
        self, xy: NDArray[np.float64], height_m: NDArray[np.float64] | float, margin_m: float
    ) -> NDArray[np.bool_]:
        """Points (M, 2) strictly inside a footprint and below its roof, both by more than ``margin_m`` (m)."""
        g, w, pitch, x0 = self.gap_m, self.width_m, self.pitch_m, self.origin_m
        i = np.floor((xy - x0) / pitch).astype(np.int64)
        off = xy - (x0 + i * pitch + g)
        inside = np.all((i >= 0) & (i < self.n) & (off > margin_m) & (off < w - margin_m), axis=1)
        ic = np.clip(i, 0, self.n - 1)
        return inside & (self.heights_m[ic[:, 0], ic[:, 1]] > height_m + margin_m)

    def _blocked_rays(
        self,
        u0: NDArray[np.float64],
        v0: NDArray[np.float64],
        du: NDArray[np.float64],
        dv: NDArray[np.float64],
        h0: NDArray[np.float64] | float,
        dh: NDArray[np.float64] | float,
        swapped: NDArray[np.bool_],
    ) -> NDArray[np.bool_]:
        """Blocking of rays from (u0, v0) at height h0 to (u0 + du, v0 + dv) at h0 + dh, given in
        (u, v) coordinates with |du| >= |dv| and |du| > 0, rising (dh >= 0). ``swapped`` marks rays
        whose (u, v) is (y, x). ``h0`` and ``dh`` are per-ray arrays, or numbers shared by every ray.

        The rays walk the building columns along u from their low end, in passes
        (:data:`_FIRST_CHUNK_COLUMNS` columns, then doubling; a blocked ray stops). In a column a ray
        meets at most two buildings, of the rows its v-range over the column's footprints touches. A
        cheap necessary condition screens each (ray, column): the taller of the first and the last of
        those rows (found with :data:`_SCREEN_TOLERANCE_M` of slack, so rounding never drops one) must
        be taller than the ray where it enters the footprints (the ray rises, so it is lowest there;
        :data:`_SCREEN_TOLERANCE_M` lower). Only the pairs that pass it get the exact interval test
        (:meth:`_blocked_in_columns`), which alone decides. Along a ray the screen's quantities are
        affine in the column counter j, so a pass evaluates them as ``a + b * j`` per ray
        (:meth:`_column_screen`, walked by :meth:`_walk_columns`).
        """
        blocked = np.zeros(u0.shape[0], dtype=bool)
        step, c_first, k_lo, k_hi = self._column_ranges(u0, du, h0, dh)
        alive = np.flatnonzero(k_hi > k_lo)
        if not alive.size:
            return blocked
        c_lo = c_first[alive] + step[alive] * k_lo[alive]
        span = k_hi[alive] - k_lo[alive]
        screen = self._column_screen(alive, c_lo, span, u0, v0, du, dv, h0, dh, swapped)
        self._walk_columns(screen, blocked, u0, v0, du, dv, h0, dh, swapped)
        return blocked

    def _column_ranges(
        self,
        u0: NDArray[np.float64],
        du: NDArray[np.float64],
        h0: NDArray[np.float64] | float,
        dh: NDArray[np.float64] | float,
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        """The building columns each ray of :meth:`_blocked_rays` may be blocked in.

        A conservative range from the ray's start cell to where it rises above the tallest roof (exact
        interval tests discard extras): column ``c = c_first + step * k`` for k = 0 .. count - 1, of which
        k = ``k_lo`` .. ``k_hi`` - 1 are on the grid (none for rays at or above the tallest roof).

        :return: ``(step, c_first, k_lo, k_hi)``, each shape (M,): the direction along u (+1 or -1), the
            start column, and the first and one past the last counter k on the grid.
        """
        n, pitch, x0 = self.n, self.pitch_m, self.origin_m
        heights_flat = self.heights_m.reshape(-1)  # index i*n + j, i along x
        h_max = float(heights_flat.max()) if heights_flat.size else 0.0
        # Beyond s_stop the ray is higher than every building: only [0, s_stop] can block.
        with np.errstate(divide="ignore", invalid="ignore"):
            s_stop = np.where(dh > 0, (h_max - h0) / dh, 1.0)
        s_stop = np.clip(s_stop, 0.0, 1.0)
        u_end = u0 + s_stop * du
        step = np.sign(du).astype(np.int64)
        c_first = np.floor((u0 - x0) / pitch).astype(np.int64)
        count = np.abs(np.floor((u_end - x0) / pitch).astype(np.int64) - c_first) + 1
        above = h0 >= h_max  # the whole ray is at or above the tallest roof
        if np.ndim(above):
            count[above] = 0
        elif above:
            count[:] = 0
        forward = step > 0
        k_lo = np.maximum(np.where(forward, -c_first, c_first - n + 1), 0)
        k_hi = np.minimum(count, np.where(forward, n - c_first, c_first + 1))
        return step, c_first, k_lo, k_hi

    def _column_screen(
        self,
        alive: NDArray[np.intp],
        c_lo: NDArray[np.int64],
        span: NDArray[np.int64],
        u0: NDArray[np.float64],
        v0: NDArray[np.float64],
        du: NDArray[np.float64],
        dv: NDArray[np.float64],
        h0: NDArray[np.float64] | float,
        dh: NDArray[np.float64] | float,
        swapped: NDArray[np.bool_],
    ) -> _ColumnScreen:
        """The screen of the walking rays ``alive`` (indices into the per-ray arrays), over their on-grid
        columns ``c = c_lo + step * j`` (j = 0 .. span - 1), as ``a + b * j`` per ray (:class:`_ColumnScreen`).
        """
        n, pitch, x0, g, w = self.n, self.pitch_m, self.origin_m, self.gap_m, self.width_m
        ru0, rv0, rdu, rdv = (x[alive] for x in (u0, v0, du, dv))
        rh0, rdh = _pick(h0, alive), _pick(dh, alive)
        rstep = np.sign(du[alive]).astype(np.int64)
        ds = pitch / np.abs(rdu)  # the ray's parameter per column
        # where it enters the footprints of column c_lo: u = x0 + c P + g going forward, + W going back
        s_in = (x0 + c_lo * pitch + np.where(rstep > 0, g, g + w) - ru0) / rdu
        # its height there, lowered by the tolerance (at j = 0 it may start inside: max(s, 0))
        z_slack = _SCREEN_TOLERANCE_M * (1.0 + np.abs(rh0) + rdh)
        z_first = rh0 + rdh * np.maximum(s_in, 0.0) - z_slack
        z_a = rh0 + rdh * s_in - z_slack
        z_b = rdh * ds
        # its v-range over the footprints: from v(s_in) over dv * W / |du|; rows by their open
        # intervals (x0 + r P + g, x0 + r P + g + W): the first whose top edge is above the lowest v
        # and the last whose bottom edge is below the highest v, both with the tolerance; as float row
        # numbers shifted by _ROW_SHIFT (>= 0 within the table's padding, where truncation is floor)
        v_in = rv0 + s_in * rdv
        fp_dv = rdv * (w / np.abs(rdu))
        slack = _SCREEN_TOLERANCE_M
        first_a = (v_in + np.minimum(fp_dv, 0.0) - slack - (x0 + g + w)) / pitch + (1.0 + _ROW_SHIFT)
        last_a = (v_in + np.maximum(fp_dv, 0.0) + slack - (x0 + g)) / pitch + _ROW_SHIFT
        row_b = rdv * ds / pitch
        rows_per_column = n + 2 * _ROW_SHIFT  # rows -_ROW_SHIFT .. n + _ROW_SHIFT - 1 (-inf off the grid)
        column_a = np.where(swapped[alive], n * rows_per_column, 0) + c_lo * rows_per_column
        column_b = rstep * rows_per_column
        # Rays whose rows stay within the padding of the grid (all but rays far beside it) need no clipping.
        end = (span - 1).astype(np.float64)
        reach = (first_a, first_a + row_b * end, last_a, last_a + row_b * end)
        clip_rows = min(float(x.min()) for x in reach) < 0.0 or max(float(x.max()) for x in reach) >= rows_per_column
        return _ColumnScreen(
            alive, c_lo, span, rstep, z_first, z_a, z_b, first_a, last_a, row_b, column_a, column_b, clip_rows
        )

    def _walk_columns(
        self,
        screen: _ColumnScreen,
        blocked: NDArray[np.bool_],
        u0: NDArray[np.float64],
        v0: NDArray[np.float64],
        du: NDArray[np.float64],
        dv: NDArray[np.float64],
        h0: NDArray[np.float64] | float,
        dh: NDArray[np.float64] | float,
        swapped: NDArray[np.bool_],
    ) -> None:
        """Walk the screen's rays along their columns in passes, setting ``blocked`` (shape (M,)) of each ray
        that the exact test (:meth:`_blocked_in_columns`) finds blocked in a column that passes the screen.
        """
        n, s = self.n, screen
        alive, span = s.alive, s.span
        table = self._screen_rows().reshape(-1)
        live = np.arange(alive.size)  # walking rays, indices into the per-walking-ray arrays
        j0 = 0
        chunk = _FIRST_CHUNK_COLUMNS
        # Arrays of a pass are (columns, rays): NumPy's inner loops then run over the long axis. Entries
        # past a ray's span are computed too (their table reads clipped to the table) and dropped after.
        while live.size:
            chunk = min(chunk, int(span[live].max()) - j0)
            js = (j0 + np.arange(chunk))[:, None]
            column = s.column_b[live] * js
            column += s.column_a[live]  # table offset of the column
            rise = s.row_b[live] * js
            first = np.add(rise, s.first_a[live])
            rise += s.last_a[live]
            taller = np.empty(first.shape)
            for row_f in (first, rise):  # the first row, then the last row
                row = row_f.astype(np.int64)
                if s.clip_rows:
                    np.clip(row, _ROW_SHIFT - 1, _ROW_SHIFT + n, out=row)
                row += column
                if row_f is first:
                    np.take(table, row, out=taller, mode="clip")
                else:
                    np.maximum(taller, np.take(table, row, mode="clip"), out=taller)
            z = s.z_b[live] * js
            z += s.z_a[live]
            if j0 == 0:
                z[0] = s.z_first[live]
            candidates = np.flatnonzero(taller > z)
            if candidates.size:
                walking = live[candidates % live.size]
                j = j0 + candidates // live.size
                in_span = j < span[walking]
                walking, j = walking[in_span], j[in_span]
                ray = alive[walking]
                cols = s.c_lo[walking] + s.rstep[walking] * j
                hit = self._blocked_in_columns(cols, ray, u0, v0, du, dv, h0, dh, swapped)
                blocked[ray[hit]] = True
            j0 += chunk
            chunk *= 2  # rays still walking after the first columns are mostly clear: take longer strides
            live = live[~blocked[alive[live]] & (span[live] > j0)]

    def _blocked_in_columns(
        self,
        cols: NDArray[np.int64],
        ray: NDArray[np.intp],
        u0: NDArray[np.float64],
        v0: NDArray[np.float64],
        du: NDArray[np.float64],
        dv: NDArray[np.float64],
        h0: NDArray[np.float64] | float,
        dh: NDArray[np.float64] | float,
        swapped: NDArray[np.bool_],
    ) -> NDArray[np.bool_]:
        """Exact blocking of (ray, column) pairs: ray ``ray[k]`` (an index into the per-ray arrays; ``h0``
        and ``dh`` may be numbers shared by every ray) in building column ``cols[k]`` (on the grid, along u).

        The ray's parameter interval over the column's footprints, then the buildings of the first
        row whose top edge is above the ray's lowest v there and of the next row (the ray's v-span
        over a footprint is <= W < P: it reaches no further row; :meth:`_blocked_in_rows`).
        """
        pitch, w, g, x0 = self.pitch_m, self.width_m, self.gap_m, self.origin_m
        au, av, rdu, rdv = u0[ray], v0[ray], du[ray], dv[ray]
        u_lo = x0 + cols * pitch + g
        su1 = (u_lo - au) / rdu
        su2 = (u_lo + w - au) / rdu
        s_a = np.maximum(np.minimum(su1, su2), 0.0)
        s_b = np.minimum(np.maximum(su1, su2), 1.0)
        crossed = s_b > s_a
        v_min = av + np.minimum(s_a * rdv, s_b * rdv)
        # the first row whose top edge is above v_min (rounding fixed up with the edge formula of
        # _blocked_in_rows)
        first = np.floor((v_min - x0 - g - w) / pitch).astype(np.int64) + 1
        first -= (x0 + (first - 1) * pitch + g + w) > v_min
        first += (x0 + first * pitch + g + w) <= v_min
        # (the column screen of _blocked_rays already kept only pairs whose rows are taller than the ray's
        # entry: most of them are blocked, so there is no second screen here)
        return crossed & self._blocked_in_rows(
            cols, first, s_a, s_b, av, rdv, _pick(h0, ray), _pick(dh, ray), swapped[ray]
        )

    def _blocked_in_rows(
        self,
        cols: NDArray[np.int64],
        first: NDArray[np.int64],
        s_a: NDArray[np.float64],
        s_b: NDArray[np.float64],
        av: NDArray[np.float64],
        rdv: NDArray[np.float64],
        h0: NDArray[np.float64] | float,
        dh: NDArray[np.float64] | float,
        swapped: NDArray[np.bool_],
    ) -> NDArray[np.bool_]:
        """Exact blocking of (ray, column) pairs by the buildings of rows ``first`` and ``first + 1``.

        Each pair: the ray's column ``cols`` (along u), its parameter interval ``(s_a, s_b)`` over the
        column's footprints, and the ray's start ``av`` and extent ``rdv`` along v, start height
        ``h0`` and rise ``dh``. Blocked iff it crosses the open v-interval of one of the two buildings
        over a part of positive length, and that building is taller than the ray where it enters.
        """
        n, pitch, w, g, x0 = self.n, self.pitch_m, self.width_m, self.gap_m, self.origin_m
        rows = first + np.arange(2)[:, None]  # (2, pairs)
        ok = (rows >= 0) & (rows < n)
        v_lo = x0 + rows * pitch + g
        with np.errstate(divide="ignore", invalid="ignore"):
            sv1 = (v_lo - av) / rdv
            sv2 = (v_lo + w - av) / rdv
        sv_lo = np.minimum(sv1, sv2)
        sv_hi = np.maximum(sv1, sv2)
        flat = rdv == 0.0
        if np.any(flat):  # rays parallel to u: inside the row's open v-interval or not at all
            inside = (av > v_lo) & (av < v_lo + w)
            sv_lo = np.where(flat, np.where(inside, -np.inf, np.inf), sv_lo)
            sv_hi = np.where(flat, np.where(inside, np.inf, -np.inf), sv_hi)
        s3 = np.maximum(s_a, sv_lo)
        ok &= np.minimum(s_b, sv_hi) > s3
        with np.errstate(invalid="ignore"):  # 0 * inf on flat rays beside the row: masked by ok
            z_low = h0 + dh * s3  # rising ray: entry is lowest
        flat_index = np.where(swapped, cols + rows * n, cols * n + rows)
        bh = np.take(self.heights_m.reshape(-1), np.clip(flat_index, 0, n * n - 1))  # off-grid: masked by ok
        return (ok[0] & (bh[0] > z_low[0])) | (ok[1] & (bh[1] > z_low[1]))

    def _screen_rows(self) -> NDArray[np.float64]:
        """``out[o, c, r + _ROW_SHIFT]``: the height of row ``r`` of column ``c`` for r = 0..n-1, -inf for
        the :data:`_ROW_SHIFT` rows off the grid on either side, with columns along x (o = 0, rows along y)
        or along y (o = 1); computed once per grid."""
        cached = self._tables.get("rows")
        if cached is None:
            n = self.n
            cached = np.full((2, n, n + 2 * _ROW_SHIFT), -np.inf)
            cached[0, :, _ROW_SHIFT : _ROW_SHIFT + n] = self.heights_m
            cached[1, :, _ROW_SHIFT : _ROW_SHIFT + n] = self.heights_m.T
            cached.setflags(write=False)
            self._tables["rows"] = cached
        return cached


def _pick(x: NDArray[np.float64] | float, index: NDArray[np.intp] | NDArray[np.bool_]) -> NDArray[np.float64] | float:
    """``x[index]`` for a per-ray array, ``x`` itself for a number shared by every ray."""
    return x[index] if isinstance(x, np.ndarray) and x.ndim else x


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
