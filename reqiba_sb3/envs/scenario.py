"""One episode's world: base stations, building grid, UAV trajectory, and the per-step channel.

Everything is precomputed per episode with vectorised NumPy over (T steps x N BSs); the
expensive parts that only some users need (the directional SINR of every BS) are computed on
first use and cached. Units: metres, radians, watts; SINR values are linear.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.config.bounds import SINR_BLOCK_STEPS
from reqiba_sb3.envs import channel
from reqiba_sb3.envs.blas import one_blas_thread
from reqiba_sb3.envs.buildings import BuildingGrid
from reqiba_sb3.envs.candidates import candidate_ids, needed_base_stations
from reqiba_sb3.envs.fading import FadingGains, sample_gains
from reqiba_sb3.envs.lookahead import predicted_rates
from reqiba_sb3.envs.ordering import stable_argsort
from reqiba_sb3.envs.trajectory import sample_trajectory
from reqiba_sb3.ipnn.inference import load_numpy_ipnn

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]

#: Redraws of the BS process before giving up (the config guarantees a mean of at least zeta BSs).
_MAX_REDRAWS = 1000


class Scenario:
    """The world of one episode (paper Section III; docs/model.md §2-7).

    Build it with :meth:`generate` (random, from a config and a NumPy generator) or
    :meth:`from_arrays` (explicit BSs, building heights and trajectory).

    Arrays are indexed ``[t, i]`` with t the step (0..T-1) and i the BS id (0..N-1).

    Fading (the paper's Appendix, ``config.fading == "nakagami"``): every SINR and true interference
    of this class (``candidate_sinr``, ``directional_sinr``, ``served_sinr``, ``closest_sinr``,
    ``interference_w``, ``candidate_interference_w``) is computed from :attr:`link_power_w`, the powers
    times the episode's fading gains, so the env's reward, every scheme, the metrics and the exact
    optimum see the same faded SINR; what the UAV observes (``omni_power_w``, ``omni_sinr``, the
    candidates, the IPNN-predicted quantities) stays fade-free.

    :param config: the scenario configuration.
    :param bs_xy: BS horizontal positions, shape (N, 2) (m).
    :param grid: the building grid.
    :param trajectory: UAV horizontal positions, shape (T, 2) (m).
    :param headings: UAV heading at each step, shape (T,) (rad): ``headings[t]`` is the direction of the move
        into position t, ``headings[0]`` the heading the UAV starts with (NaN: unknown). None: from the
        trajectory's past moves only (:func:`headings_from_moves`), with the initial heading
        ``initial_heading_rad``.
    :param initial_heading_rad: the heading at t = 0 when ``headings`` is None (rad; None: unknown, NaN in
        :attr:`headings`). Never taken from ``p_1 - p_0``: that is the first *future* move.
    :param fading: the Nakagami-m power gains of every link (:mod:`~reqiba_sb3.envs.fading`), shape
        (T, N); required when ``config.fading == "nakagami"``, None (no fading) otherwise.
    """

    def __init__(
        self,
        config: ReqibaConfig,
        bs_xy: FloatArray,
        grid: BuildingGrid,
        trajectory: FloatArray,
        headings: FloatArray | None = None,
        fading: FadingGains | None = None,
        *,
        initial_heading_rad: float | None = None,
    ) -> None:
        self.config = config
        self.bs_xy = _frozen(bs_xy, copy=True)
        self.grid = grid
        self.trajectory = _frozen(trajectory, copy=True)
        if headings is None:
            headings = headings_from_moves(self.trajectory, initial_heading_rad)
        elif initial_heading_rad is not None:
            raise ReqibaValueError(
                "give headings or initial_heading_rad, not both (headings[0] is the initial heading)"
            )
        self.headings = _frozen(headings, copy=True)
        self.fading = _checked_fading(config, fading, (self.n_steps, self.n_bs))
        self._lookahead_rates: dict[int, FloatArray] = {}  # horizon -> (T, K, N), see lookahead_rates()

    # ------------------------------------------------------------------ constructors
    @classmethod
    def generate(cls, config: ReqibaConfig, rng: np.random.Generator) -> Scenario:
        """A random scenario: PPP base stations (redrawn while fewer than zeta), Rayleigh
        building heights and a random trajectory, all drawn from ``rng`` in that order; with
        ``config.fading == "nakagami"`` then the fading gains, from a generator seeded with ``rng``'s
        state, which is not advanced (:func:`~reqiba_sb3.envs.fading.fading_generator`)."""
        half = config.area_m / 2.0
        mean = config.bs_density_per_km2 * config.area_km2
        for _ in range(_MAX_REDRAWS):
            count = int(rng.poisson(mean))
            if count >= config.n_candidates:
                break
        else:  # pragma: no cover - the config guarantees mean >= zeta, so P(fail) < 2**-1000
            raise RuntimeError(f"drew fewer than {config.n_candidates} base stations {_MAX_REDRAWS} times")
        bs_xy = rng.uniform(-half, half, size=(count, 2))
        grid = BuildingGrid.sample(config, rng)
        trajectory, headings = sample_trajectory(config, rng)
        fading = sample_gains(config, (trajectory.shape[0], count), rng)
        return cls(config, bs_xy, grid, trajectory, headings, fading)

    @classmethod
    def from_arrays(
        cls,
        config: ReqibaConfig,
        bs_xy: ArrayLike,
        building_heights: ArrayLike,
        trajectory: ArrayLike,
        fading_gains: ArrayLike | None = None,
        initial_heading_rad: float | None = None,
    ) -> Scenario:
        """A scenario from explicit arrays (checked, with errors naming the argument).

        The heading at step t >= 1 is the direction of the move ``p_t - p_{t-1}`` (the past); the heading at
        t = 0 is ``initial_heading_rad``, an input: unknown (NaN) if None, never the direction of the first
        move ``p_1 - p_0``, which lies in the future at t = 0 (the look-ahead then extrapolates no motion at
        t = 0, :func:`~reqiba_sb3.envs.lookahead.decision_velocities`).

        :param config: the configuration (grid geometry, heights, channel parameters).
        :param bs_xy: BS positions inside the area, shape (N, 2) (m); N >= n_candidates/2 (paper rule)
            or N >= n_candidates (``candidate_rule="predicted_sinr"`` or ``"lookahead"``, no duplicates).
        :param building_heights: heights (n, n) of the config's building grid, >= 0 (m).
        :param trajectory: UAV positions inside the area, shape (episode_steps, 2) (m).
        :param fading_gains: power gain of every link (step, BS), shape (episode_steps, N), finite and
            >= 0: required when ``config.fading == "nakagami"`` and refused otherwise.
        :param initial_heading_rad: the UAV's heading at t = 0 (rad, finite; None: unknown).
        """
        bs = np.asarray(bs_xy, dtype=np.float64)
        if bs.ndim != 2 or bs.shape[1] != 2 or not np.all(np.isfinite(bs)):
            raise ReqibaValueError(f"bs_xy must be a finite (N, 2) array of positions in m, got shape {bs.shape}")
        needed = needed_base_stations(config.candidate_rule, config.n_candidates)
        if bs.shape[0] < needed:
            what = "n_candidates" if config.candidate_rule.distinct else "n_candidates/2"
            raise ReqibaValueError(
                f"bs_xy has {bs.shape[0]} base stations: at least {what} = {needed} are needed to fill the "
                f"candidate slots of candidate_rule={config.candidate_rule!r}"
            )
        half = config.area_m / 2.0
        if np.any(np.abs(bs) > half):
            raise ReqibaValueError(
                f"bs_xy has positions outside the area: allowed coordinates in [-{half:g}, {half:g}] m"
            )
        traj = np.asarray(trajectory, dtype=np.float64)
        if traj.shape != (config.episode_steps, 2) or not np.all(np.isfinite(traj)):
            raise ReqibaValueError(
                f"trajectory must be a finite ({config.episode_steps}, 2) array (episode_steps rows of x, y "
                f"in m), got shape {traj.shape}"
            )
        if np.any(np.abs(traj) > half):
            raise ReqibaValueError(
                f"trajectory has positions outside the area: allowed coordinates in [-{half:g}, {half:g}] m"
            )
        heights = np.asarray(building_heights, dtype=np.float64)
        if heights.ndim != 2 or not np.all(np.isfinite(heights)) or np.any(heights < 0):
            raise ReqibaValueError(
                f"building_heights must be a finite (n, n) array of heights >= 0 m, got shape {heights.shape}"
            )
        fading = None
        if fading_gains is not None:
            gains = np.asarray(fading_gains, dtype=np.float64)
            if gains.shape != (traj.shape[0], bs.shape[0]) or not np.all(np.isfinite(gains)) or np.any(gains < 0):
                raise ReqibaValueError(
                    f"fading_gains must be a finite ({traj.shape[0]}, {bs.shape[0]}) array (episode_steps x BSs) "
                    f"of power gains >= 0, got shape {gains.shape}"
                )
            fading = FadingGains.of_links(gains)
        if initial_heading_rad is not None and not (
            isinstance(initial_heading_rad, int | float) and np.isfinite(initial_heading_rad)
        ):
            raise ReqibaValueError(
                f"initial_heading_rad={initial_heading_rad!r} is invalid: allowed a finite angle in rad, "
                "or None (unknown)"
            )
        grid = BuildingGrid.from_config(config, heights)
        return cls(config, bs, grid, traj, fading=fading, initial_heading_rad=initial_heading_rad)

    # ------------------------------------------------------------------ sizes
    @property
    def n_bs(self) -> int:
        """Number of base stations N."""
        return int(self.bs_xy.shape[0])

    @property
    def n_steps(self) -> int:
        """Number of steps T."""
        return int(self.trajectory.shape[0])

    # ------------------------------------------------------------------ geometry (T, N)
    @cached_property
    def offset_m(self) -> FloatArray:
        """BS position minus UAV position, shape (T, N, 2) (m)."""
        return _frozen(np.stack(self._offsets, axis=-1))

    @cached_property
    def _offsets(self) -> tuple[FloatArray, FloatArray]:
        """The x and the y of :attr:`offset_m`, each shape (T, N) (m): the same values as separate arrays
        (NumPy's loops run faster over them than over a last axis of length 2)."""
        x = self.bs_xy[:, 0] - self.trajectory[:, 0, None]
        return _frozen(x), _frozen(self.bs_xy[:, 1] - self.trajectory[:, 1, None])

    @cached_property
    def horizontal_m(self) -> FloatArray:
        """Horizontal distances r, shape (T, N) (m)."""
        return _frozen(np.hypot(*self._offsets))

    @cached_property
    def bearing_rad(self) -> FloatArray:
        """Bearing of each BS seen from the UAV, shape (T, N) (rad, in (-pi, pi])."""
        dx, dy = self._offsets
        return _frozen(np.arctan2(dy, dx))

    @cached_property
    def elevation_rad(self) -> FloatArray:
        """Elevation phi = arctan(dgamma / r), shape (T, N) (rad)."""
        return _frozen(channel.elevation_rad(self.horizontal_m, self.config.height_difference_m))

    @cached_property
    def los(self) -> BoolArray:
        """Exact line of sight of every BS-UAV link, shape (T, N)."""
        t, n = self.n_steps, self.n_bs
        cfg = self.config
        # A BS inside a building (about a sixth of them at the defaults) has no line of sight: its links are
        # left out of the traversal, which would find them all blocked (BuildingGrid.buried).
        kept = np.flatnonzero(~self.grid.buried(self.bs_xy, cfg.bs_height_m))
        a = np.broadcast_to(self.bs_xy[None, kept, :], (t, kept.size, 2)).reshape(-1, 2)
        b = np.broadcast_to(self.trajectory[:, None, :], (t, kept.size, 2)).reshape(-1, 2)
        out = np.zeros((t, n), dtype=bool)
        out[:, kept] = self.grid.los(a, cfg.bs_height_m, b, cfg.uav_height_m).reshape(t, kept.size)
        return _frozen(out)

    @cached_property
    def omni_power_w(self) -> FloatArray:
        """Power received by the omni antenna from every BS, shape (T, N) (W)."""
        return _frozen(channel.omni_power_w(self.horizontal_m, self.los, self.config, elevation=self.elevation_rad))

    @cached_property
    def link_power_w(self) -> FloatArray:
        """Received power of every link at every step as the SINR sees it, shape (T, N) (W): the omni
        power times the link's fading gain with ``config.fading == "nakagami"``, the omni power itself
        (the same array) without fading. The observations use :attr:`omni_power_w` (fade-free)."""
        if self.fading is None:
            return self.omni_power_w
        return _frozen(self.omni_power_w * self.fading.for_links(self.los))

    @cached_property
    def omni_sinr(self) -> FloatArray:
        """Omni-directional SINR of every BS (all other BSs interfere), shape (T, N) (linear)."""
        p = self.omni_power_w
        total = p.sum(axis=1, keepdims=True)
        return _frozen(p / (total - p + self.config.noise_w))

    # ------------------------------------------------------------------ candidates (T, zeta)
    @cached_property
    def distance_order(self) -> IntArray:
        """BS ids sorted by distance at each step (closest first, stable), shape (T, N)."""
        return _frozen(stable_argsort(self.horizontal_m))

    @cached_property
    def power_order(self) -> IntArray:
        """BS ids sorted by omni power at each step (strongest first, stable), shape (T, N)."""
        return _frozen(stable_argsort(-self.omni_power_w))

    @cached_property
    def closest_ids(self) -> IntArray:
        """The closest BS at each step, shape (T,) (the reference scheme of the normalised throughput)."""
        return _frozen(self.distance_order[:, 0])

    @cached_property
    def candidate_ids(self) -> IntArray:
        """Candidate BS of each slot, shape (T, zeta), by the config's ``candidate_rule``
        (:func:`reqiba_sb3.envs.candidates.candidate_ids`: the rules and their ties)."""
        return _frozen(candidate_ids(self))

    @cached_property
    def closest_sinr(self) -> FloatArray:
        """Directional SINR of the closest BS at each step, shape (T,) (linear)."""
        if not self.config.candidate_rule.distinct:
            return _frozen(self.candidate_sinr[:, 0])  # the paper's rule: slot 0 is the closest BS
        return _frozen(self.directional_sinr_at(np.arange(self.n_steps), self.closest_ids))

    def candidates(self, t: int) -> IntArray:
        """The zeta candidate BS ids at step ``t`` (slot order of :attr:`candidate_ids`)."""
        return self.candidate_ids[self._step(t)]

    # ------------------------------------------------------------------ illumination and SINR
    def illuminated(self, t: int, s: int) -> BoolArray:
        """Interferers of BS ``s`` at step ``t``: the BSs j != s in the ring sector W_s, shape (N,)."""
        t = self._step(t)
        s = self._bs(s)
        windows = self.__dict__.get("_sector_windows")  # the predicted rules' resets build it
        if windows is not None:
            return windows.illuminated(t, s)
        return channel.illuminated_mask(
            np.asarray(s),
            self.horizontal_m[t],
            self.bearing_rad[t],
            self.config.height_difference_m,
            self.config.beamwidth_rad,
        )

    @cached_property
    def candidate_illumination(self) -> BoolArray:
        """Illuminated set of every candidate slot, shape (T, zeta, N)."""
        windows = self.__dict__.get("_sector_windows")  # the predicted rules' resets build it
        if windows is not None:
            steps = np.broadcast_to(np.arange(self.n_steps)[:, None], self.candidate_ids.shape)
            return _frozen(windows.masks(steps, self.candidate_ids))
        return _frozen(
            channel.illuminated_mask(
                self.candidate_ids,
                self.horizontal_m[:, None, :],
                self.bearing_rad[:, None, :],
                self.config.height_difference_m,
                self.config.beamwidth_rad,
            )
        )

    @cached_property
    def candidate_interference_w(self) -> FloatArray:
        """True omni-equivalent interference power in W of each candidate slot, shape (T, zeta) (W);
        the UAV antenna gain eta is not included."""
        return _frozen(np.einsum("tkn,tn->tk", self.candidate_illumination, self.link_power_w))

    @cached_property
    def candidate_sinr(self) -> FloatArray:
        """Directional SINR of each candidate slot if chosen, shape (T, zeta) (linear)."""
        p_s = np.take_along_axis(self.link_power_w, self.candidate_ids, axis=1)
        return _frozen(channel.directional_sinr(p_s, self.candidate_interference_w, self.config))

    def directional_sinr(self) -> FloatArray:
        """Directional SINR of every BS if it were the serving one, shape (T, N) (linear)."""
        return self._directional_sinr

    @cached_property
    def _directional_sinr(self) -> FloatArray:
        return _frozen(channel.directional_sinr(self.link_power_w, self.interference_w, self.config))

    def directional_sinr_at(self, t: NDArray[np.integer], s: NDArray[np.integer]) -> FloatArray:
        """Entries ``directional_sinr()[t, s]``, the same values, without summing every BS's sector when
        :attr:`interference_w` is not computed yet (:meth:`~reqiba_sb3.envs.channel.SectorWindows.sums_at`).

        :param t: steps (0..T-1), any shape; ``s``: BS ids (0..N-1) of the same shape.
        :return: the directional SINRs (linear), shape of ``t``.
        """
        t_idx, s_idx = np.asarray(t, dtype=np.intp), np.asarray(s, dtype=np.intp)
        if "interference_w" in self.__dict__:
            interference = self.interference_w[t_idx, s_idx]
        else:
            interference = self._sector_windows.sums_at(self.link_power_w, t_idx, s_idx)
        return channel.directional_sinr(self.link_power_w[t_idx, s_idx], interference, self.config)

    @cached_property
    def interference_w(self) -> FloatArray:
        """True interference of every BS as the serving one: omni-equivalent power summed over its whole
        illuminated sector W_s, shape (T, N) (W; the UAV gain eta is not included)."""
        (total,), _ = self._sector_windows.sums([self.link_power_w], sizes=False)
        return _frozen(total)

    def served_sinr(self, bs_ids: NDArray[np.integer]) -> FloatArray:
        """Directional SINR of a given serving BS at each step, shape (T,) (linear).

        O(T*N): only the sector of the chosen BS is illuminated at each step.

        :param bs_ids: serving BS of each step, shape (T,), ids in 0..N-1.
        """
        s = self.checked_ids(bs_ids)
        cfg = self.config
        mask = channel.illuminated_mask(
            s, self.horizontal_m, self.bearing_rad, cfg.height_difference_m, cfg.beamwidth_rad
        )
        interference = np.einsum("tn,tn->t", mask, self.link_power_w)
        return channel.directional_sinr(self.link_power_w[np.arange(s.shape[0]), s], interference, cfg)

    # ------------------------------------------------------------------ predicted SINR (docs/model.md §11)
    @cached_property
    def predicted_power_w(self) -> FloatArray:
        """IPNN-predicted omni-equivalent received power of every BS, shape (T, N) (W): the network of
        ``config.ipnn_weights`` evaluated (with NumPy, on one BLAS thread: :mod:`~reqiba_sb3.envs.blas`) on
        (horizontal distance, LoS, UAV height)."""
        ipnn = load_numpy_ipnn(self.config.ipnn_weights, config=self.config)
        with one_blas_thread():
            return _frozen(ipnn.power_w(self.horizontal_m, self.los, self.config.uav_height_m))

    @cached_property
    def predicted_interference_w(self) -> FloatArray:
        """Predicted interference of every BS as the serving one, shape (T, N) (W): the predicted powers
        summed over the xi closest BSs of its illuminated sector (the rows of the observation's
        interferer matrices), i.e. the extractor's i_zeta computed for every BS."""
        (total,), dense = self._sector_windows.sums_and_overflow([self.predicted_power_w], self.config.n_interferers)
        return _frozen(self._truncated_predicted_sums() if dense else total)

    @cached_property
    def predicted_sinr(self) -> FloatArray:
        """Predicted directional SINR of every BS, ``eta*p_j / (eta*predicted interference + sigma^2)``,
        shape (T, N) (linear); ``p_j`` is the true omni power (what ``signal_power_dbm`` reports)."""
        return _frozen(channel.directional_sinr(self.omni_power_w, self.predicted_interference_w, self.config))

    @cached_property
    def _sector_windows(self) -> channel.SectorWindows:
        """The illuminated sector of every BS at every step, as windows of the bearing order: the sums of
        :attr:`interference_w` and :attr:`predicted_interference_w` (each the same whichever is summed first),
        and the single entries of :meth:`directional_sinr_at` (the predicted rules' env needs only those of
        the true interference)."""
        cfg = self.config
        return channel.SectorWindows(
            self.horizontal_m, self.bearing_rad, cfg.height_difference_m, cfg.beamwidth_rad, self.elevation_rad
        )

    def _truncated_predicted_sums(self) -> FloatArray:
        """Predicted powers summed over the xi closest BSs of each sector, for sectors of more than xi
        BSs (dense maps), in blocks of steps (T, N) (W)."""
        t_all, n, xi = self.n_steps, self.n_bs, self.config.n_interferers
        out = np.empty((t_all, n))
        ids = np.broadcast_to(np.arange(n), (min(SINR_BLOCK_STEPS, t_all), n))
        for t0 in range(0, t_all, SINR_BLOCK_STEPS):
            sl = slice(t0, min(t0 + SINR_BLOCK_STEPS, t_all))
            mask = channel.illuminated_mask(
                ids[: sl.stop - sl.start],
                self.horizontal_m[sl, None, :],
                self.bearing_rad[sl, None, :],
                self.config.height_difference_m,
                self.config.beamwidth_rad,
            )
            order = self.distance_order[sl]
            in_order = np.take_along_axis(mask, order[:, None, :], axis=2)
            kept = in_order & (np.cumsum(in_order, axis=2) <= xi)
            out[sl] = np.einsum("tsn,tn->ts", kept, np.take_along_axis(self.predicted_power_w[sl], order, axis=1))
        return out

    # ------------------------------------------------------------------ look-ahead (docs/lookahead.md)
    def lookahead_rates(self, steps: int | None = None) -> FloatArray:
        """IPNN-predicted rate of every BS at every decision's look-ahead points along the current velocity,
        shape (T, K, N) (bit/s/Hz; 0 past the episode's end), cached per horizon; row t depends on the
        trajectory up to t only (:func:`reqiba_sb3.envs.lookahead.predicted_rates`).

        :param steps: the horizon K >= 1; None: the config's ``lookahead_steps``.
        """
        k = self.config.lookahead_steps if steps is None else steps
        if k not in self._lookahead_rates:
            self._lookahead_rates[k] = _frozen(predicted_rates(self, k))
        return self._lookahead_rates[k]

    def at_points(self, points: FloatArray) -> Scenario:
        """The same BSs and buildings seen from other UAV positions: a scenario whose trajectory is
        ``points`` (its per-step arrays are the points'), without fading (fade-free, as every prediction
        and observation is). The look-ahead's extrapolated points are its trajectory
        (:func:`reqiba_sb3.envs.lookahead.point_rates`).

        :param points: UAV horizontal positions, shape (M, 2) (m), anywhere (off the area is fine).
        """
        config = self.config if self.config.fading == "none" else self.config.replace(fading="none")
        return Scenario(config, self.bs_xy, self.grid, points)

    # ------------------------------------------------------------------ interferer lists
    @cached_property
    def interferer_ids(self) -> tuple[IntArray, BoolArray]:
        """The xi closest interferers of each candidate slot, closest first.

        :return: (ids, mask), both shape (T, zeta, xi); ``mask`` is False on empty entries,
            whose id is 0.
        """
        steps, zeta, xi, n = self.n_steps, self.config.n_candidates, self.config.n_interferers, self.n_bs
        slot, link = self.interferer_entries
        ids = np.zeros(steps * zeta * xi, dtype=np.intp)
        valid = np.zeros(steps * zeta * xi, dtype=bool)
        ids[slot] = link % n
        valid[slot] = True
        return _frozen(ids.reshape(steps, zeta, xi)), _frozen(valid.reshape(steps, zeta, xi))

    @cached_property
    def interferer_entries(self) -> tuple[IntArray, IntArray]:
        """The non-empty entries of :attr:`interferer_ids` as flat indices: ``(slot, link)``, ``slot`` into the
        (T, zeta, xi) arrays (increasing) and ``link = t * N + id`` into the (T, N) arrays (e.g.
        :attr:`horizontal_m`) of the interferer there."""
        xi = self.config.n_interferers
        order = self.distance_order  # (T, N)
        mask = self.candidate_illumination  # (T, zeta, N)
        steps, zeta, n = mask.shape
        # The illuminated entries in distance order, (t, k, a) -> mask[t, k, order[t, a]], as flat indices
        # (t * zeta + k) * n + a in increasing order; an entry's rank is its place in its (t, k) row.
        in_order = np.take(mask, order[:, None, :] + (np.arange(steps * zeta) * n).reshape(steps, zeta, 1))
        row, at = np.divmod(np.flatnonzero(in_order), n)
        counts = np.bincount(row, minlength=steps * zeta)
        rank = np.arange(row.size) - np.repeat(np.cumsum(counts) - counts, counts)
        first = rank < xi  # the first xi of each row go to the front
        row, at, rank = row[first], at[first], rank[first]
        step_start = (row // zeta) * n
        return _frozen(row * xi + rank), _frozen(step_start + order.reshape(-1)[step_start + at])

    def interferer_row(self, t: int, s: int) -> tuple[IntArray, BoolArray]:
        """The xi closest interferers of BS ``s`` at step ``t``, closest first: one row of
        :attr:`interferer_ids` for any BS (the env's serving slot under ``"predicted_sinr"``).

        :return: (ids, mask), both shape (xi,); empty entries have id 0 and mask False.
        """
        xi = self.config.n_interferers
        t = self._step(t)
        order = self.distance_order[t]
        hits = order[self.illuminated(t, s)[order]][:xi]
        ids = np.zeros(xi, dtype=np.intp)
        ids[: hits.size] = hits
        return ids, np.arange(xi) < hits.size

    # ------------------------------------------------------------------ checks
    def checked_ids(self, bs_ids: NDArray[np.integer]) -> IntArray:
        """``bs_ids`` as an (T,) intp array of BS ids, or ``ValueError`` naming the problem."""
        s = np.asarray(bs_ids)
        if s.shape != (self.n_steps,):
            raise ReqibaValueError(f"bs_ids must have shape ({self.n_steps},) (one BS per step), got {s.shape}")
        if not np.issubdtype(s.dtype, np.integer):
            raise ReqibaValueError(f"bs_ids must be integer BS ids, got dtype {s.dtype}")
        if np.any(s < 0) or np.any(s >= self.n_bs):
            bad = np.unique(s[(s < 0) | (s >= self.n_bs)])
            raise ReqibaValueError(f"bs_ids has ids {bad.tolist()} outside the allowed 0..{self.n_bs - 1}")
        return s.astype(np.intp)

    # ------------------------------------------------------------------ helpers
    def _step(self, t: int) -> int:
        if not 0 <= t < self.n_steps:
            raise ReqibaValueError(f"step t={t!r} is out of range: allowed 0..{self.n_steps - 1}")
        return int(t)

    def _bs(self, s: int) -> int:
        if not 0 <= s < self.n_bs:
            raise ReqibaValueError(f"BS id s={s!r} is out of range: allowed 0..{self.n_bs - 1}")
        return int(s)


def _frozen(a: NDArray, copy: bool = False) -> NDArray:
    """Read-only array; ``copy=True`` for arrays that came from outside (callers keep theirs)."""
    out = np.array(a) if copy else np.asarray(a)
    out.setflags(write=False)
    return out


def _checked_fading(config: ReqibaConfig, fading: FadingGains | None, shape: tuple[int, int]) -> FadingGains | None:
    """``fading`` if it fits the config's fading option and the (T, N) links, else ``ReqibaValueError``."""
    if config.fading == "none":
        if fading is not None:
            raise ReqibaValueError("fading gains were given but config.fading='none': allowed None (no fading)")
        return None
    if fading is None:
        raise ReqibaValueError(
            f"config.fading={config.fading!r} needs the fading gains of every link: pass fading_gains (T, N)"
        )
    if fading.shape != shape:
        raise ReqibaValueError(f"fading gains have shape {fading.shape}, expected (T, N) = {shape} (steps, BSs)")
    return fading


def headings_from_moves(trajectory: FloatArray, initial_heading_rad: float | None = None) -> FloatArray:
    """Headings (T,) (rad) known from the past: ``headings[t]`` = direction of ``p_t - p_{t-1}`` for t >= 1,
    ``headings[0]`` = ``initial_heading_rad`` (NaN if None: unknown, not the first future move's)."""
    d = np.diff(trajectory, axis=0)
    first = math.nan if initial_heading_rad is None else float(initial_heading_rad)
    return np.concatenate([[first], np.arctan2(d[:, 1], d[:, 0])])
