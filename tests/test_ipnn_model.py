"""The IPNN module: shapes, masked aggregation, shipped weights accuracy and metadata."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from reqiba_sb3.ipnn.weights import ARCHITECTURE_PRESETS, PAPER_ACTIVATIONS, PAPER_HIDDEN_SIZES
from reqiba_sb3.policies import IPNN
from reqiba_sb3.training.ipnn import evaluate
from reqiba_sb3.training.ipnn_dataset import generate_dataset


@pytest.fixture(scope="module")
def shipped() -> IPNN:
    return IPNN.pretrained()


def test_paper_architecture_is_selectable_and_ours_is_the_default() -> None:
    net = IPNN(PAPER_HIDDEN_SIZES, PAPER_ACTIVATIONS, "paper")
    linears = [m for m in net.net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(3, 10), (10, 20), (20, 20), (20, 1)]
    assert [type(m).__name__ for m in net.net if not isinstance(m, torch.nn.Linear)] == ["Identity", "Identity", "Tanh"]
    paper = {"features": "paper", "bs_height_m": None, "hidden_sizes": [10, 20, 20]}
    paper["activations"] = ["linear", "linear", "tanh"]
    assert net.architecture == paper
    assert IPNN(**ARCHITECTURE_PRESETS["paper"]).architecture == paper  # the --architecture paper preset
    ours = IPNN()
    assert [(m.in_features, m.out_features) for m in ours.net if isinstance(m, torch.nn.Linear)] == [
        (3, 32),
        (32, 32),
        (32, 1),
    ]
    assert ours.features == "elevation" and ours.bs_height_m == 30.0
    custom = IPNN((32, 16), ("relu", "tanh"))
    assert [m.out_features for m in custom.net if isinstance(m, torch.nn.Linear)] == [32, 16, 1]


def test_feature_transforms_hand_computed() -> None:
    """paper: [log10(1 + r), los, h]; elevation: [log10(1 + d), los, atan2(|h - h_bs|, r)]."""
    r = torch.tensor([0.0, 40.0, 300.0])
    h = torch.tensor([30.0, 0.0, 330.0])
    paper = IPNN(features="paper").raw_features(r, torch.tensor([1.0, 0.0, 1.0]), h)
    torch.testing.assert_close(paper[:, 0], torch.log10(1 + r))
    torch.testing.assert_close(paper[:, 2], h)
    elev = IPNN(bs_height_m=30.0).raw_features(r, torch.tensor([1.0, 0.0, 1.0]), h)
    # (0 m, 30 m): d = 0, elevation 0 (atan2(0, 0)); (40 m, 0 m): d = 50 m, atan(30/40); (300, 330): d = 300 sqrt 2
    expected = [[0.0, 1.0, 0.0], [np.log10(51.0), 0.0, np.arctan(0.75)]]
    expected.append([np.log10(1 + 300 * np.sqrt(2)), 1.0, np.pi / 4])
    torch.testing.assert_close(elev, torch.tensor(expected, dtype=torch.float32))


@pytest.mark.parametrize(
    ("sizes", "acts"), [((), ()), ((10, 0), ("tanh", "tanh")), ((10,), ("tanh", "tanh")), ((10,), ("gelu",))]
)
def test_bad_architecture_raises(sizes, acts) -> None:
    with pytest.raises(ValueError, match="hidden_sizes|activations"):
        IPNN(sizes, acts)


def test_forward_broadcasts_any_leading_dims(shipped: IPNN) -> None:
    d = torch.tensor([[[50.0, 400.0, 2500.0], [900.0, 10.0, 3000.0]]])  # (1, 2, 3)
    los = torch.tensor([[[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]]])
    out = shipped(d, los, torch.tensor(120.0))
    assert out.shape == (1, 2, 3)
    flat = shipped(d.reshape(-1), los.reshape(-1), torch.full((6,), 120.0))
    torch.testing.assert_close(out.reshape(-1), flat, rtol=0, atol=1e-5)
    per_row = shipped(d[0], los[0], torch.tensor([[120.0], [120.0]]))  # (2, 1) height broadcasts
    torch.testing.assert_close(per_row, out[0], rtol=0, atol=1e-5)


@pytest.mark.parametrize(
    ("distance", "height", "field"),
    [(-5.0, 100.0, "distance_m"), (float("nan"), 100.0, "distance_m"), (10.0, float("inf"), "height_m")],
)
def test_bad_inputs_raise(shipped: IPNN, distance, height, field) -> None:
    with pytest.raises(ValueError, match=field):
        shipped(torch.tensor([100.0, distance]), torch.ones(2), torch.tensor(height))


def test_prediction_is_physical(shipped: IPNN) -> None:
    """In the main lobe of the BS array (elevation below ~5 deg) power falls with distance and LoS
    beats NLoS (alpha 2.1 vs 4). (Closer in, the array pattern makes power non-monotone.)"""
    d = torch.tensor([1500.0, 2500.0, 3500.0])
    for h in (20.0, 100.0, 150.0):
        los = shipped(d, torch.ones(3), torch.tensor(h))
        nlos = shipped(d, torch.zeros(3), torch.tensor(h))
        assert torch.all(los[:-1] > los[1:]) and torch.all(nlos[:-1] > nlos[1:])
        assert torch.all(los - nlos > 20.0)  # 10*(4-2.1)*log10(1000) = 57 dB at 1 km


def test_interference_w_sums_masked_entries_and_runs_only_on_real_ones(shipped: IPNN) -> None:
    g = torch.Generator().manual_seed(0)
    shape = (4, 10, 125)
    mask = (torch.rand(shape, generator=g) < 0.1).float()
    mask[1, 3] = 0.0  # an empty row
    mask[2] = 0.0  # an empty observation
    dist = torch.rand(shape, generator=g) * 3000.0 * mask
    los = (torch.rand(shape, generator=g) < 0.4).float() * mask
    height = torch.tensor([20.0, 80.0, 150.0, 290.0]).reshape(4, 1, 1)
    rows: list[int] = []
    hook = shipped.net[0].register_forward_hook(lambda m, i, o: rows.append(i[0].shape[0]))
    try:
        agg = shipped.interference_w(dist, los, mask, height)
    finally:
        hook.remove()
    assert agg.shape == (4, 10)
    assert rows == [int(mask.sum())]  # the network saw only the real entries
    assert torch.all(agg[1, 3] == 0.0) and torch.all(agg[2] == 0.0)
    dbm = shipped(dist, los, height)
    manual = torch.where(mask > 0.5, 10.0 ** ((dbm - 30.0) / 10.0), torch.zeros(())).sum(-1)
    torch.testing.assert_close(agg, manual, rtol=1e-5, atol=0.0)
    assert torch.all(agg[mask.sum(-1) > 0] > 0)


def test_interference_w_rejects_non_broadcastable_shapes(shipped: IPNN) -> None:
    with pytest.raises(ValueError, match="height_m"):
        shipped.interference_w(torch.ones(2, 10, 5), torch.ones(2, 10, 5), torch.ones(2, 10, 5), torch.ones(2, 1))


def test_pretrained_is_frozen_with_metadata(shipped: IPNN) -> None:
    assert not shipped.training
    assert all(not p.requires_grad for p in shipped.parameters())
    meta = shipped.metadata
    assert meta["architecture"] == {
        "features": "elevation",
        "bs_height_m": 30.0,
        "hidden_sizes": [32, 32],
        "activations": ["tanh", "tanh"],
    }
    assert meta["config"]["alpha_los"] == 2.1 and meta["config"]["bs_height_m"] == 30.0
    assert meta["seed"] == 0 and meta["dataset_size"] >= 100_000
    assert {"rmse_db", "mae_db", "p95_db", "by_distance_band", "by_los"} <= set(meta["held_out"])
    assert meta["held_out_set"]["distance_range_m"] == [5.0, 3500.0]
    assert IPNN.pretrained() is not shipped  # every call gives an independent module


def test_shipped_weights_meet_the_accuracy_target_on_fresh_trials(shipped: IPNN) -> None:
    """Per-interferer error on new trials (other seeds than training and its held-out set), heights
    U[0, 300] m, both LoS states: BS distance uniform in [5, 3500] m for the overall target
    (RMSE <= 1 dB), and uniform in [5, 300] m for the bands near the UAV (RMSE <= 1.5 dB in each
    band below 300 m, per LoS state)."""
    fresh = generate_dataset(12_000, seed=20_240_601, distance_range_m=(5.0, 3500.0))
    stats = evaluate(shipped, fresh)
    near = evaluate(shipped, generate_dataset(6_000, seed=20_240_602, distance_range_m=(5.0, 300.0)))
    print(f"\nshipped IPNN on fresh trials: RMSE {stats['rmse_db']:.3f} dB, by LoS {stats['by_los']}")
    for row in near["by_distance_band"]:
        print(f"  {row['distance_m']} m, LoS {row['los']}: RMSE {row['rmse_db']:.3f} dB (n={row['n']})")
    assert stats["rmse_db"] <= 1.0
    assert all(v["rmse_db"] <= 1.0 for v in stats["by_los"].values())
    assert all(v <= 1.5 for v in stats["rmse_db_by_height_m"].values())
    bands = [row for row in near["by_distance_band"] if row["distance_m"][1] <= 300.0]
    assert len(bands) == 8 and all(row["n"] >= 150 for row in bands)  # 4 bands x 2 LoS states, enough samples
    assert all(row["rmse_db"] <= 1.5 for row in bands), bands
    # The stored held-out error describes the same network: the fresh RMSE is close to it.
    assert abs(stats["rmse_db"] - shipped.metadata["held_out"]["rmse_db"]) < 0.2
    # Against the true (unfloored) power where the floor does not apply, the error is as small.
    assert stats["unfloored"]["rmse_db"] <= 1.0


def test_untrained_network_is_far_from_the_target() -> None:
    """The accuracy test above can fail: a fresh network misses by tens of dB."""
    torch.manual_seed(0)
    stats = evaluate(IPNN(), generate_dataset(2000, seed=1))
    assert stats["rmse_db"] > 10.0


def test_predictions_track_the_channel_formula(shipped: IPNN) -> None:
    """Far-field LoS predictions versus the analytic power at a few points (main lobe)."""
    from reqiba_sb3.config import ReqibaConfig
    from reqiba_sb3.training.ipnn_dataset import target_dbm

    d = np.array([600.0, 1200.0, 2400.0, 3400.0])
    for h in (50.0, 150.0):
        for flag in (True, False):
            truth = target_dbm(d, np.full(4, flag), np.full(4, h), ReqibaConfig())
            pred = shipped(torch.tensor(d), torch.full((4,), float(flag)), torch.tensor(h)).double().numpy()
            assert np.max(np.abs(pred - truth)) < 2.0
