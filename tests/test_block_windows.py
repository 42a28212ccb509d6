"""The look-ahead's batched computations equal the block-by-block ones, bit for bit: the sector sums of
many blocks at once (``BlockSectorWindows``) against one ``SectorWindows`` per block, the look-ahead rates
(``point_rates``) against the block-by-block reference below, and one BLAS thread restored after use."""

from __future__ import annotations

import numpy as np
import pytest

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import Scenario, channel
from reqiba_sb3.envs.blas import one_blas_thread
from reqiba_sb3.envs.block_windows import BlockSectorWindows
from reqiba_sb3.envs.lookahead import BLOCK_POINTS, extrapolated_points, lookahead_points, point_rates, predicted_rates
from reqiba_sb3.ipnn.inference import load_numpy_ipnn


def bits(x: np.ndarray) -> bytes:
    return np.ascontiguousarray(x, dtype=np.float64).tobytes()


def reference_point_rates(scenario: Scenario, points: np.ndarray) -> np.ndarray:
    """The look-ahead rates computed block by block: every block of 8 points its own world, IPNN call and
    ``SectorWindows`` (how the rates were computed before the blocks were batched)."""
    cfg = scenario.config
    ipnn = load_numpy_ipnn(cfg.ipnn_weights, config=cfg)
    out = np.empty((points.shape[0], scenario.n_bs))
    chunk = -(-scenario.n_steps // BLOCK_POINTS) * BLOCK_POINTS
    for c0 in range(0, points.shape[0], chunk):
        world = scenario.at_points(points[c0 : c0 + chunk])
        for b0 in range(0, world.n_steps, BLOCK_POINTS):
            rows = slice(b0, b0 + BLOCK_POINTS)
            r, bearing, los = world.horizontal_m[rows], world.bearing_rad[rows], world.los[rows]
            with one_blas_thread():
                power = ipnn.power_w(r, los, cfg.uav_height_m)
            windows = channel.SectorWindows(r, bearing, cfg.height_difference_m, cfg.beamwidth_rad)
            (interference,), dense = windows.sums_and_overflow([power], cfg.n_interferers)
            if dense:
                interference = scenario.at_points(points[c0 + b0 : c0 + b0 + BLOCK_POINTS]).predicted_interference_w
            out[c0 + b0 : c0 + b0 + BLOCK_POINTS] = channel.rate(channel.directional_sinr(power, interference, cfg))
    return out


def random_geometry(rng: np.random.Generator, steps: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    r = rng.uniform(0.0, 3000.0, size=(steps, n))
    b = rng.uniform(-np.pi, np.pi, size=(steps, n))
    # ties and the edges of the bearing range: equal bearings, +-pi, and bearings w/2 apart
    b[:, :3] = b[:, :1]
    b[::3, 3] = np.pi
    b[1::3, 4] = -np.pi
    b[:, 5] = b[:, 6] + np.pi / 8
    r[:, 7] = r[:, 8]
    return r, b


@pytest.mark.parametrize(
    ("n", "beam_deg", "xi", "blocks"),
    [(40, 45.0, 125, 5), (120, 45.0, 125, 13), (300, 90.0, 20, 4), (60, 10.0, 3, 7), (10, 45.0, 125, 1)],
)
def test_block_sums_equal_one_sector_windows_per_block(n: int, beam_deg: float, xi: int, blocks: int) -> None:
    rng = np.random.default_rng(n + blocks)
    steps = blocks * BLOCK_POINTS
    r, b = random_geometry(rng, steps, n)
    values = [rng.exponential(1e-9, size=(steps, n)), rng.uniform(0.0, 1.0, size=(steps, n))]
    dg, beam = 70.0, np.deg2rad(beam_deg)
    batched = BlockSectorWindows(r, b, dg, beam, BLOCK_POINTS)
    sums, dense = batched.sums_and_overflow(values, xi)
    all_sums, sizes = batched.sums(values, sizes=True)
    for i in range(blocks):
        rows = slice(i * BLOCK_POINTS, (i + 1) * BLOCK_POINTS)
        own = channel.SectorWindows(r[rows], b[rows], dg, beam)
        want, want_dense = own.sums_and_overflow([v[rows] for v in values], xi)
        want_all, want_sizes = own.sums([v[rows] for v in values], sizes=True)
        assert batched.widths[i] == own.width
        assert bool(dense[i]) == want_dense
        for got, ref in zip(sums, want, strict=True):
            assert bits(got[rows]) == bits(ref)
        for got, ref in zip(all_sums, want_all, strict=True):
            assert bits(got[rows]) == bits(ref)
        assert np.array_equal(sizes[rows], want_sizes)
    assert dense.any() == (xi < 125 and n >= 60)  # the dense cases are dense, the others not


def test_block_windows_need_whole_blocks() -> None:
    r = np.ones((12, 5))
    with pytest.raises(ValueError, match="whole blocks"):
        BlockSectorWindows(r, r, 70.0, 0.5, BLOCK_POINTS)


@pytest.mark.parametrize(
    "fields",
    [
        {},
        {"turn_probability": 0.5},
        {"bs_density_per_km2": 20.0, "n_interferers": 20},  # dense: some blocks fall back to the xi closest
        {"uav_height_m": 20.0, "beamwidth_deg": 90.0, "turn_probability": 0.3},
    ],
)
def test_point_rates_equal_the_block_by_block_reference(fields: dict[str, float]) -> None:
    cfg = ReqibaConfig(episode_steps=40, area_m=3000.0, lookahead_steps=8, candidate_rule="lookahead", **fields)
    rng = np.random.default_rng(3)
    for _ in range(2):
        sc = Scenario.generate(cfg, rng)
        pts = lookahead_points(sc, 8).points
        assert bits(point_rates(sc, pts)) == bits(reference_point_rates(sc, pts))
        odd = pts[: pts.shape[0] - 3]  # a partial last block (points not from lookahead_points)
        assert bits(point_rates(sc, odd)) == bits(reference_point_rates(sc, odd))


@pytest.mark.parametrize("turns", [0.0, 0.3, 1.0])
def test_the_rates_decisions_read_equal_the_reference_at_every_points_row(turns: float) -> None:
    """The episode's look-ahead rates (points shared along straight lines, only the points read get a line of
    sight) equal the block-by-block reference at every point of every line, and a turn starts a new line:
    every point read lies on the current velocity's extrapolation."""
    cfg = ReqibaConfig(
        episode_steps=40, area_m=3000.0, lookahead_steps=8, candidate_rule="lookahead", turn_probability=turns
    )
    rng = np.random.default_rng(7)
    for _ in range(2):
        sc = Scenario.generate(cfg, rng)
        shared = lookahead_points(sc, 8)
        reference = reference_point_rates(sc, shared.points)
        rates = predicted_rates(sc, 8)
        read = shared.index >= 0
        assert bits(rates[read]) == bits(reference[shared.index[read]])
        assert not np.isnan(rates).any()
        direct = extrapolated_points(sc, 8)
        np.testing.assert_allclose(shared.points[shared.index[read]], direct[read], rtol=0, atol=1e-6)
        if turns == 1.0:  # every decision turns: each starts its own line, its own block of points
            assert shared.points.shape[0] == BLOCK_POINTS * (sc.n_steps - 1)


def test_one_blas_thread_restores_the_process_setting_and_nests() -> None:
    threadpoolctl = pytest.importorskip("threadpoolctl")

    def blas_threads() -> list[int]:
        return [i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]

    before = blas_threads()
    if not before:
        pytest.skip("no BLAS library found by threadpoolctl")
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        outer = blas_threads()
        with one_blas_thread():
            assert blas_threads() == [1] * len(before)
            with one_blas_thread():
                assert blas_threads() == [1] * len(before)
            assert blas_threads() == [1] * len(before)  # still inside the outer block
        assert blas_threads() == outer
    assert blas_threads() == before
