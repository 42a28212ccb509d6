"""IPNN weights files: round trip, and a clear error for each kind of bad file."""

from __future__ import annotations

import json

import pytest
import torch
from safetensors.torch import save_file

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.policies import IPNN, IPNNWeightsError, default_weights_path
from reqiba_sb3.policies.ipnn import PAPER_ACTIVATIONS, PAPER_HIDDEN_SIZES


def test_shipped_file_is_a_small_safetensors_file_without_pickle() -> None:
    path = default_weights_path()
    raw = path.read_bytes()
    assert len(raw) < 20_000
    header_len = int.from_bytes(raw[:8], "little")
    header = json.loads(raw[8 : 8 + header_len])
    assert header["__metadata__"]["format"] == "reqiba-ipnn-weights"
    assert b"\x80\x04" not in raw[:2] and b"pickle" not in raw  # no pickle protocol header
    assert path.with_suffix(".json").is_file()


def test_save_load_roundtrip_is_exact(tmp_path) -> None:
    torch.manual_seed(1)
    net = IPNN((7, 5), ("relu", "tanh"))
    with torch.no_grad():
        net.output_shift.fill_(-91.5)
    path = net.save(tmp_path / "w" / "net.safetensors", ReqibaConfig(), {"seed": 5, "note": "x"})
    back = IPNN.load(path)
    assert back.architecture == {"hidden_sizes": [7, 5], "activations": ["relu", "tanh"]}
    for (k, a), (k2, b) in zip(net.state_dict().items(), back.state_dict().items(), strict=True):
        assert k == k2 and torch.equal(a, b)
    assert back.metadata["seed"] == 5 and back.metadata["config"]["alpha_nlos"] == 4.0
    assert not list(path.parent.glob("*.tmp"))
    x = torch.tensor([10.0, 900.0])
    assert torch.equal(net(x, torch.ones(2), torch.tensor(50.0)), back(x, torch.ones(2), torch.tensor(50.0)))


def test_missing_file(tmp_path) -> None:
    path = tmp_path / "nope.safetensors"
    with pytest.raises(IPNNWeightsError, match=r"nope\.safetensors' does not exist"):
        IPNN.load(path)


@pytest.mark.parametrize("keep", [0.95, 0.5, 0.002])
def test_truncated_file(tmp_path, keep) -> None:
    raw = default_weights_path().read_bytes()
    path = tmp_path / "cut.safetensors"
    path.write_bytes(raw[: int(len(raw) * keep)])
    with pytest.raises(IPNNWeightsError, match=r"cut\.safetensors.*truncated"):
        IPNN.load(path)


def test_garbage_file(tmp_path) -> None:
    path = tmp_path / "junk.safetensors"
    path.write_bytes(b"this is not a tensor file at all" * 10)
    with pytest.raises(IPNNWeightsError, match=r"junk\.safetensors.*truncated or not a safetensors"):
        IPNN.load(path)


def test_safetensors_file_of_another_model(tmp_path) -> None:
    path = tmp_path / "other.safetensors"
    save_file({"q_net.weight": torch.zeros(4, 4)}, str(path))
    with pytest.raises(IPNNWeightsError, match=r"other\.safetensors.*not an IPNN weights file"):
        IPNN.load(path)


def test_other_architecture_than_requested(tmp_path) -> None:
    path = IPNN((16, 16), ("tanh", "tanh")).save(tmp_path / "wide.safetensors", ReqibaConfig(), {})
    paper = {"hidden_sizes": PAPER_HIDDEN_SIZES, "activations": PAPER_ACTIVATIONS}
    with pytest.raises(IPNNWeightsError, match=r"wide\.safetensors' has another architecture.*16, 16"):
        IPNN.load(path, architecture=paper)
    assert IPNN.load(path).hidden_sizes == (16, 16)  # without a requirement it loads as what it is


def test_tensors_not_matching_the_declared_architecture(tmp_path) -> None:
    """Metadata says the paper network but the tensors are of another one."""
    tensors = {k: v.contiguous() for k, v in IPNN((12, 20, 20)).state_dict().items()}
    meta = {
        "format": "reqiba-ipnn-weights",
        "version": "1",
        "architecture": json.dumps({"hidden_sizes": [10, 20, 20], "activations": list(PAPER_ACTIVATIONS)}),
        "config": json.dumps(ReqibaConfig().to_dict()),
    }
    path = tmp_path / "mixed.safetensors"
    save_file(tensors, str(path), metadata=meta)
    with pytest.raises(IPNNWeightsError, match=r"mixed\.safetensors' does not match its architecture.*net\.0\.weight"):
        IPNN.load(path)


def test_other_config(tmp_path) -> None:
    path = IPNN().save(tmp_path / "cfg.safetensors", ReqibaConfig(alpha_los=2.5, bs_height_m=25.0), {})
    with pytest.raises(IPNNWeightsError, match=r"cfg\.safetensors' was trained for another config.*alpha_los=2\.5"):
        IPNN.load(path, config=ReqibaConfig())
    with pytest.raises(IPNNWeightsError, match="bs_height_m"):
        IPNN.pretrained(path, config=ReqibaConfig().to_dict())
    # Fields that do not define the per-link power (densities, beamwidth, height) are not compared.
    IPNN.load(path, config=ReqibaConfig(alpha_los=2.5, bs_height_m=25.0, beamwidth_deg=60, uav_height_m=50))
    IPNN.pretrained(config=ReqibaConfig(bs_density_per_km2=9.0, building_density_per_km2=900.0))


def test_non_finite_weights(tmp_path) -> None:
    net = IPNN()
    with torch.no_grad():
        net.net[0].weight[0, 0] = float("nan")
    path = net.save(tmp_path / "nan.safetensors", ReqibaConfig(), {})
    with pytest.raises(IPNNWeightsError, match=r"nan\.safetensors' has non-finite values in \['net\.0\.weight'\]"):
        IPNN.load(path)
