"""The sector sums of many blocks of steps at once, each block as its own
:class:`~reqiba_sb3.envs.channel.SectorWindows` would sum it, bit for bit (ours; the look-ahead's points,
:mod:`reqiba_sb3.envs.lookahead`).

The look-ahead sums the predicted interference of its extrapolated points per block of
:data:`~reqiba_sb3.envs.lookahead.BLOCK_POINTS` points, each block on its own: a ``SectorWindows`` of the
block's steps, whose sums depend on the block (the searchsorted keys carry a per-step offset ``8 pi t``
with t counted within the block, and every window of the block has the block's widest width K, which sets
the order of NumPy's pairwise additions). :class:`BlockSectorWindows` computes those very sums for every
block of a batch of steps with one vectorised pass per distinct width (a handful), instead of one
``SectorWindows`` and one pass per block (a hundred small NumPy calls each):

- the keys and the window bounds of each step are those of its block (offset ``8 pi (t mod P)``, the
  same float operations, one ``searchsorted`` per block);
- each block's windows have the block's own width K, and blocks of equal K are summed together (a
  column's pairwise sum does not depend on the other columns);
- a window read past its block's last key reads that key (the block's ``take(..., mode="clip")``).

``tests/test_block_windows.py`` checks sums, sizes and the dense flag against one ``SectorWindows`` per
block, bit for bit. Units: metres, radians; the sums in the unit of the values (e.g. W).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from reqiba_sb3.config.bounds import BLOCK_BYTES, SINR_BLOCK_STEPS, WINDOW_BYTES
from reqiba_sb3.envs.channel import SectorWindows, angular_separation, elevation_rad, ring_radii
from reqiba_sb3.envs.ordering import stable_argsort
from reqiba_sb3.envs.pairwise import column_sums

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]


class BlockSectorWindows:
    """The illuminated sector W_s of every BS s at every step t, for steps in blocks of ``block_steps``, each
    block as ``SectorWindows(horizontal_m[block], bearing_rad[block], ...)`` (see the module docstring).

    :param horizontal_m: horizontal distances, shape (T, N) (m), T a multiple of ``block_steps``.
    :param bearing_rad: bearings from the UAV in [-pi, pi], shape (T, N) (rad).
    :param height_difference_m: dgamma (m).
    :param beamwidth_rad: beamwidth w in (0, pi/2] (rad).
    :param block_steps: P, steps per block (>= 1).
    """

    def __init__(
        self,
        horizontal_m: FloatArray,
        bearing_rad: FloatArray,
        height_difference_m: float,
        beamwidth_rad: float,
        block_steps: int,
    ) -> None:
        r = np.asarray(horizontal_m, dtype=np.float64)
        b = np.asarray(bearing_rad, dtype=np.float64)
        steps, n = r.shape
        if block_steps < 1 or steps % block_steps:
            raise ValueError(f"BlockSectorWindows: {steps} steps are not whole blocks of {block_steps}")
        p = int(block_steps)
        n_blocks = steps // p
        half = beamwidth_rad / 2.0
        margin = SectorWindows.MARGIN_RAD
        self._r, self._b, self._half = r, b, half
        self._n, self._p, self._n_blocks = n, p, n_blocks
        self._u, self._v = ring_radii(elevation_rad(r, height_difference_m), height_difference_m, beamwidth_rad)
        order = stable_argsort(b)  # each row's own order: the same in any batch of rows
        flat_order = order + n * np.arange(steps)[:, None]
        self._flat_order = flat_order
        sorted_b = np.take(b, flat_order)
        ext_b = np.concatenate([sorted_b - 2.0 * np.pi, sorted_b, sorted_b + 2.0 * np.pi], axis=1)
        # the offsets of a block's own SectorWindows: 8 pi t, t counted from the block's first step
        local = np.arange(steps) % p
        offset = 8.0 * np.pi * local[:, None]
        keys = ext_b + offset  # (T, 3N); block i's keys are rows i P .. (i + 1) P - 1, laid end to end
        lo_sorted = sorted_b - half - margin + offset
        hi_sorted = sorted_b + half + margin + offset
        size = p * 3 * n  # keys per block
        lo_s = np.empty((steps, n), dtype=np.intp)
        hi_s = np.empty((steps, n), dtype=np.intp)
        for i in range(n_blocks):  # one search per block (a block's keys are sorted, not the batch's)
            rows = slice(i * p, (i + 1) * p)
            block_keys = keys[rows].reshape(-1)
            lo_s[rows] = np.searchsorted(block_keys, lo_sorted[rows].reshape(-1)).reshape(p, n)
            hi_s[rows] = np.searchsorted(block_keys, hi_sorted[rows].reshape(-1), side="right").reshape(p, n)
        # window bounds in BS order, as positions within the block's keys
        lo = np.empty((steps, n), dtype=np.intp)
        hi = np.empty((steps, n), dtype=np.intp)
        np.put(lo, flat_order, lo_s)
        np.put(hi, flat_order, hi_s)
        self._lo, self._hi = lo, hi
        #: The width K of each block's windows (its widest), shape (n_blocks,).
        self.widths = (hi - lo).reshape(n_blocks, p * n).max(axis=1, initial=0)
        self._base = (np.arange(steps) // p * size)[:, None]  # first key of each step's block, (T, 1)
        self._size = size
        flat_keys = keys.reshape(-1)
        if n:
            first_key = np.take(flat_keys, np.minimum(lo, size - 1) + self._base)
            last_key = np.take(flat_keys, np.maximum(hi - 1, 0) + self._base)
            self._edge = (hi > lo) & (
                (first_key < b - half + margin + offset) | (last_key > b + half - margin + offset)
            )
        else:
            self._edge = np.zeros((steps, n), dtype=bool)
        rank = np.empty((steps, n), dtype=np.intp)
        np.put(rank, flat_order, np.tile(np.arange(n), steps))
        self._self_pos = 3 * n * local[:, None] + n + rank  # within the block's keys
        self._ext_r, self._ext_b = self._in_keys_layout(r), self._in_keys_layout(b)

    def _in_keys_layout(self, x: FloatArray) -> FloatArray:
        """Per-step values in the layout of the keys: bearing order, three times, flat (every block's in turn)."""
        ordered = np.take(np.asarray(x, dtype=np.float64), self._flat_order)
        return np.concatenate([ordered, ordered, ordered], axis=1).ravel()

    def _rows_per_pass(self, width: int) -> int:
        """Steps summed together at a width: whole blocks, as many as keep the (K, steps, N) window arrays
        within the memory of :meth:`SectorWindows.block_steps` (at least one block)."""
        fit = (SINR_BLOCK_STEPS * self._n * BLOCK_BYTES) // max(WINDOW_BYTES * width, 1)
        return max(1, int(fit) // self._p) * self._p

    def sums(
        self, values: Sequence[FloatArray], sizes: NDArray[np.bool_] | bool = True
    ) -> tuple[list[FloatArray], IntArray | None]:
        """For every step t and every BS s: the sum of ``values[t, j]`` over the BSs j of W_s, as the block's
        ``SectorWindows.sums`` makes it (the same values bit for bit), and the size of W_s.

        :param values: per-BS quantities to sum (e.g. received powers in W), each of shape (T, N).
        :param sizes: whether to count the sizes: for every block (a bool) or per block (shape (n_blocks,)).
        :return: the sums, one (T, N) array per value, and the sector sizes, shape (T, N), 0 in the blocks not
            counted (None if no block is counted).
        """
        steps, n, p = self._lo.shape[0], self._n, self._p
        count = np.broadcast_to(np.asarray(sizes, dtype=bool), (self._n_blocks,))
        ext_values = [self._in_keys_layout(x) for x in values]
        sums = [np.empty((steps, n)) for _ in values]
        counts = np.zeros((steps, n), dtype=np.intp) if count.any() else None
        for width in np.unique(self.widths).tolist():
            blocks = np.flatnonzero(self.widths == width)
            per_pass = self._rows_per_pass(width) // p
            for j0 in range(0, blocks.size, per_pass):
                group = blocks[j0 : j0 + per_pass]
                rows = (group[:, None] * p + np.arange(p)).reshape(-1)
                hit, pos, terms = self._hits(rows, width)
                for total, x in zip(sums, ext_values, strict=True):
                    np.take(x, pos, out=terms)
                    terms *= hit
                    total[rows] = column_sums(terms.reshape(width, -1)).reshape(rows.size, n)
                if counts is not None:
                    counted = np.repeat(count[group], p)
                    counts[rows[counted]] = hit[:, counted].sum(axis=0)
        return sums, counts

    def sums_and_overflow(self, values: Sequence[FloatArray], xi: int) -> tuple[list[FloatArray], BoolArray]:
        """:meth:`sums`, and for each block whether some sector of it holds more than ``xi`` BSs (as the block's
        ``SectorWindows.sums_and_overflow`` finds: sizes counted only where the block's windows can hold that many).

        :param values: per-BS quantities to sum, each of shape (T, N).
        :param xi: the number of interferers kept per sector.
        :return: the sums, one (T, N) array per value, and the dense flag of each block, shape (n_blocks,).
        """
        counted = self.widths - 1 > xi
        sums, sizes = self.sums(values, sizes=counted)
        if sizes is None:
            return sums, np.zeros(self._n_blocks, dtype=bool)
        most = sizes.reshape(self._n_blocks, -1).max(axis=1, initial=0)
        return sums, counted & (most > xi)

    def _hits(self, rows: IntArray, width: int) -> tuple[BoolArray, IntArray, FloatArray]:
        """Which window entries of the steps ``rows`` (windows of width ``width``) are in W_s, shape (K, R, N); the
        entries' positions in the flat keys layout (clipped to their block, as the block's ``take`` clips); and a
        float64 buffer of that shape (the computations of ``SectorWindows._hits``, written into fewer arrays)."""
        lo = self._lo[rows]
        pos = lo + np.arange(width)[:, None, None]  # positions in the block's keys
        hit = np.less(pos, self._hi[rows])
        np.minimum(pos, self._size - 1, out=pos)
        pos += self._base[rows]
        r_j = np.take(self._ext_r, pos)
        test = np.greater_equal(r_j, self._u[rows])
        hit &= test
        np.less_equal(r_j, self._v[rows], out=test)
        hit &= test
        own = (self._self_pos[rows] - lo).reshape(-1)  # s itself, in its own window
        hit.reshape(width, -1)[own, np.arange(own.size)] = False
        edge = self._edge[rows]
        if edge.any():
            bearing = angular_separation(np.take(self._ext_b, pos), self._b[rows]) <= self._half
            hit &= bearing | ~edge
        return hit, pos, r_j
