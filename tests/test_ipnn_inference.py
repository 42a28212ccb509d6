"""Torch-free IPNN inference: equal to the torch module, input checks, memoisation, no torch import."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.ipnn.inference import NumpyIPNN, load_numpy_ipnn
from reqiba_sb3.ipnn.weights import read_weights
from reqiba_sb3.policies import IPNN, IPNNWeightsError, default_weights_path

#: Largest allowed |numpy - torch| (dB): float32 rounding of a ~-100 dBm output is ~1e-5 dB.
TOLERANCE_DB = 1e-3


def _random_inputs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    distance = np.concatenate([[0.0, 5000.0], rng.uniform(0.0, 5000.0, n), 10 ** rng.uniform(-2, 3.7, n)])
    los = rng.random(distance.size) < 0.5
    height = np.concatenate([[0.0, 300.0], rng.uniform(0.0, 300.0, distance.size - 2)])
    return distance, los, height


def _torch_dbm(net: IPNN, d: np.ndarray, los: np.ndarray, h: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return net(torch.as_tensor(d), torch.as_tensor(los.astype(np.float64)), torch.as_tensor(h)).double().numpy()


def test_shipped_numpy_network_equals_the_torch_module() -> None:
    d, los, h = _random_inputs(50_000, seed=3)
    numpy_net = load_numpy_ipnn()
    got = numpy_net.power_dbm(d, los, h)
    want = _torch_dbm(IPNN.pretrained(), d, los, h)
    assert got.dtype == np.float64 and got.shape == d.shape
    diff = np.max(np.abs(got - want))
    print(f"\nshipped IPNN, numpy vs torch over {d.size} inputs: max |difference| {diff:.2e} dB")
    assert diff <= TOLERANCE_DB
    assert np.ptp(want) > 50.0  # the inputs span the network's range (tens of dB), not one point
    np.testing.assert_allclose(numpy_net.power_w(d, los, h), 10 ** ((got - 30) / 10), rtol=1e-12)


@pytest.mark.parametrize(
    ("sizes", "acts", "features", "bs_height"),
    [
        ((10, 20, 20), ("linear", "linear", "tanh"), "paper", None),  # the paper's network
        ((10, 20, 20), ("linear", "linear", "tanh"), "elevation", 30.0),
        ((32, 32), ("tanh", "tanh"), "elevation", 25.0),  # the default, another BS height
        ((7,), ("relu",), "paper", None),
        ((16, 8, 12), ("tanh", "linear", "relu"), "elevation", 30.0),
        ((5, 6), ("linear", "linear"), "elevation", 40.0),  # purely affine (every layer composed into one)
        ((64, 64), ("tanh", "tanh"), "paper", None),
    ],
)
def test_numpy_network_equals_torch_for_every_architecture(tmp_path, sizes, acts, features, bs_height) -> None:
    torch.manual_seed(sum(sizes))
    net = IPNN(sizes, acts, features, bs_height)
    with torch.no_grad():  # non-trivial scaling, as after training
        scale = [2.5, 0.5, 140.0] if features == "paper" else [2.8, 0.5, 0.4]
        net.input_shift.copy_(torch.tensor(scale))
        net.input_scale.copy_(torch.tensor([0.6, 0.5, 90.0] if features == "paper" else [0.5, 0.5, 0.3]))
        net.output_shift.fill_(-95.0)
        net.output_scale.fill_(25.0)
    config = ReqibaConfig() if bs_height is None else ReqibaConfig(bs_height_m=bs_height)
    path = net.save(tmp_path / "net.safetensors", config, {})
    d, los, h = _random_inputs(5000, seed=len(sizes))
    got = NumpyIPNN(read_weights(path)).power_dbm(d, los, h)
    assert np.max(np.abs(got - _torch_dbm(net.eval(), d, los, h))) <= TOLERANCE_DB


def test_broadcasting_like_the_torch_module() -> None:
    net = load_numpy_ipnn()
    d = np.array([[50.0, 400.0, 2500.0], [900.0, 10.0, 3000.0]])
    los = np.array([[1, 0, 1], [0, 1, 0]])
    out = net.power_dbm(d, los, 120.0)
    assert out.shape == (2, 3) and out.dtype == np.float64
    np.testing.assert_array_equal(out.reshape(-1), net.power_dbm(d.reshape(-1), los.reshape(-1), np.full(6, 120.0)))
    np.testing.assert_array_equal(net.power_dbm(d, los.astype(bool), [[120.0], [120.0]]), out)
    assert net.power_w(1000.0, True, 50.0).shape == ()
    with pytest.raises(ValueError, match="broadcast"):
        net.power_dbm(np.ones(3), np.ones(4), 10.0)


@pytest.mark.parametrize(
    ("distance", "height", "field"),
    [
        (-5.0, 100.0, "distance_m"),
        (float("nan"), 100.0, "distance_m"),
        (np.inf, 1.0, "distance_m"),
        (10.0, float("inf"), "height_m"),
        (10.0, float("nan"), "height_m"),
    ],
)
def test_bad_inputs_raise_like_the_torch_module(distance, height, field) -> None:
    with pytest.raises(ValueError, match=field):
        load_numpy_ipnn().power_dbm(np.array([100.0, distance]), np.ones(2), height)
    with pytest.raises(ValueError, match=field):
        IPNN.pretrained()(torch.tensor([100.0, distance]), torch.ones(2), torch.tensor(height))


def test_metadata_and_architecture_are_the_files() -> None:
    net = load_numpy_ipnn()
    torch_meta = IPNN.pretrained().metadata
    assert net.architecture == torch_meta["architecture"]
    assert net.metadata["held_out"] == torch_meta["held_out"] and net.metadata["config"] == torch_meta["config"]
    assert net.path == default_weights_path()


def test_memoised_per_file_version(tmp_path) -> None:
    path = tmp_path / "w.safetensors"
    shutil.copyfile(default_weights_path(), path)
    first = load_numpy_ipnn(path)
    assert load_numpy_ipnn(str(path)) is first
    assert load_numpy_ipnn(os.path.relpath(path)) is first  # same resolved file
    assert load_numpy_ipnn() is load_numpy_ipnn(default_weights_path())
    d = np.array([100.0, 2000.0])
    before = first.power_dbm(d, [1, 0], 80.0)
    torch.manual_seed(0)
    IPNN((4,), ("tanh",)).save(path, ReqibaConfig(), {"note": "rewritten"})
    second = load_numpy_ipnn(path)
    assert second is not first and second.architecture["hidden_sizes"] == [4]
    assert second.metadata["note"] == "rewritten"
    assert not np.allclose(second.power_dbm(d, [1, 0], 80.0), before)
    assert load_numpy_ipnn(path) is second


def test_load_checks_the_config_at_every_call(tmp_path) -> None:
    net = load_numpy_ipnn(config=ReqibaConfig(uav_height_m=30.0))  # non-channel fields may differ
    with pytest.raises(IPNNWeightsError, match=r"^ipnn_weights=None \(the shipped file .*alpha_nlos=3\.0"):
        load_numpy_ipnn(config=ReqibaConfig(alpha_nlos=3.0))
    assert load_numpy_ipnn(config=ReqibaConfig()) is net
    with pytest.raises(ValueError, match=r"^ipnn_weights='.*gone\.safetensors': does not exist; allowed: None"):
        load_numpy_ipnn(tmp_path / "gone.safetensors")


def test_torch_free_import_and_evaluation() -> None:
    code = (
        "import sys, numpy as np\n"
        "import reqiba_sb3.ipnn.weights\n"
        "import reqiba_sb3.ipnn\n"
        "assert 'reqiba_sb3.training.ipnn_dataset' not in sys.modules\n"
        "assert 'reqiba_sb3.ipnn.inference' not in sys.modules\n"
        "net = reqiba_sb3.ipnn.load_numpy_ipnn()\n"
        "p = net.power_w(np.linspace(0, 3000, 50), np.ones(50), 100.0)\n"
        "assert p.shape == (50,) and np.all(p > 0)\n"
        "reqiba_sb3.ipnn.check_weights_file(None)\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
        "assert 'reqiba_sb3.policies' not in sys.modules\n"
        "print('ok')\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"


@pytest.mark.parametrize(("m", "k"), [(12_500, 32), (4095, 32), (7, 32), (1000, 1), (300, 5000), (0, 32)])
def test_bias_added_on_long_rows_is_the_plain_addition(m: int, k: int) -> None:
    from reqiba_sb3.ipnn.inference import _add_bias

    rng = np.random.default_rng(m + k)
    x = rng.standard_normal((m, k)).astype(np.float32)
    c = rng.standard_normal(k).astype(np.float32)
    expected = x + c
    _add_bias(x, c)
    assert x.tobytes() == expected.tobytes()
    y = rng.standard_normal((k, m)).astype(np.float32).T  # not C-contiguous: added in place all the same
    expected = y + c
    _add_bias(y, c)
    assert y.tobytes() == expected.tobytes()


@pytest.mark.parametrize(("m", "n", "rows"), [(104, 126, 8), (13, 77, 8), (40, 1, 3), (7, 300, 16), (5, 9, 1)])
def test_power_in_blocks_equals_one_call_per_block_bit_for_bit(m: int, n: int, rows: int) -> None:
    """The look-ahead's points: the products of each block of rows as in a call of its own (their rounding
    depends on the batch), the elementwise operations over all blocks together; a last, shorter block too."""
    rng = np.random.default_rng(m * n + rows)
    distance = rng.uniform(0.0, 5000.0, size=(m, n))
    if m % 2:
        distance[:, : n // 3] = 0.0  # zero distances (a BS right below the UAV)
    los = rng.random((m, n)) < 0.3
    net = load_numpy_ipnn()
    for height in (100.0, rng.uniform(10.0, 300.0, size=(m, 1))):
        want = np.concatenate(
            [
                net.power_w(distance[i : i + rows], los[i : i + rows], np.broadcast_to(height, (m, 1))[i : i + rows])
                for i in range(0, m, rows)
            ]
        )
        got = net.power_w_in_blocks(distance, los, height, rows)
        assert got.shape == (m, n) and got.tobytes() == want.tobytes()
    whole = net.power_w(distance, los, 100.0)  # one call of all rows: the same values to float32 rounding
    np.testing.assert_allclose(net.power_w_in_blocks(distance, los, 100.0, rows), whole, rtol=1e-5)


@pytest.mark.parametrize("rows", [0, -1, 2.0, True])
def test_power_in_blocks_names_a_bad_block_size(rows: object) -> None:
    with pytest.raises(ValueError, match=r"rows=.* is invalid: allowed an integer >= 1"):
        load_numpy_ipnn().power_w_in_blocks(np.ones((4, 3)), np.ones((4, 3)), 100.0, rows)  # type: ignore[arg-type]
