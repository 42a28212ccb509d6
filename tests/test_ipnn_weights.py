"""IPNN weights files: round trip, and a clear error for each kind of bad file."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import torch
from safetensors.torch import save_file

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.ipnn.weights import PAPER_ACTIVATIONS, PAPER_HIDDEN_SIZES, WEIGHTS_VERSION
from reqiba_sb3.policies import IPNN, IPNNWeightsError, default_weights_path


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
    assert back.architecture == {
        "features": "elevation",
        "bs_height_m": 30.0,
        "hidden_sizes": [7, 5],
        "activations": ["relu", "tanh"],
    }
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
    tensors = {k: v.contiguous() for k, v in IPNN((12, 20, 20), PAPER_ACTIVATIONS, "paper").state_dict().items()}
    arch = {"features": "paper", "bs_height_m": None, "hidden_sizes": [10, 20, 20], "activations": PAPER_ACTIVATIONS}
    meta = {
        "format": "reqiba-ipnn-weights",
        "version": WEIGHTS_VERSION,
        "architecture": json.dumps(arch),
        "config": json.dumps(ReqibaConfig().to_dict()),
    }
    path = tmp_path / "mixed.safetensors"
    save_file(tensors, str(path), metadata=meta)
    with pytest.raises(IPNNWeightsError, match=r"mixed\.safetensors' does not match its architecture.*net\.0\.weight"):
        IPNN.load(path)


def test_other_config(tmp_path) -> None:
    path = IPNN(bs_height_m=25.0).save(tmp_path / "cfg.safetensors", ReqibaConfig(alpha_los=2.5, bs_height_m=25.0), {})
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


# ---------------------------------------------------------------------- reqiba_sb3.ipnn.weights
def _with_metadata(tmp_path, name: str, **changes: str):
    """The shipped file's tensors with some metadata entries replaced."""
    from safetensors import safe_open

    with safe_open(str(default_weights_path()), framework="pt") as fh:
        meta = dict(fh.metadata())
        tensors = {k: fh.get_tensor(k) for k in fh.keys()}
    meta.update(changes)
    path = tmp_path / name
    save_file(tensors, str(path), metadata=meta)
    return path


def _bad_files(tmp_path) -> dict[str, tuple[object, str]]:
    """name -> (path, regex of the problem) for every kind of bad file."""
    raw = default_weights_path().read_bytes()
    (tmp_path / "cut.safetensors").write_bytes(raw[: len(raw) // 2])
    (tmp_path / "junk.safetensors").write_bytes(b"not a tensor file" * 20)
    save_file({"q_net.weight": torch.zeros(4, 4)}, str(tmp_path / "other.safetensors"))
    nan = IPNN()
    with torch.no_grad():
        nan.net[2].bias[3] = float("inf")
    nan.save(tmp_path / "nan.safetensors", ReqibaConfig(), {})
    arch = json.dumps(
        {"features": "elevation", "bs_height_m": 30.0, "hidden_sizes": [10, 20], "activations": ["linear", "tanh"]}
    )
    return {
        "missing": (tmp_path / "missing.safetensors", "does not exist"),
        "directory": (tmp_path, "is a directory"),
        "truncated": (tmp_path / "cut.safetensors", "truncated or not a safetensors file"),
        "not_safetensors": (tmp_path / "junk.safetensors", "truncated or not a safetensors file"),
        "other_format": (tmp_path / "other.safetensors", "not an IPNN weights file.*'reqiba-ipnn-weights'"),
        "other_version": (_with_metadata(tmp_path, "v1.safetensors", version="1"), "version '1'.*reads version '2'"),
        "other_architecture": (_with_metadata(tmp_path, "arch.safetensors", architecture=arch), "does not match its"),
        "bad_metadata": (_with_metadata(tmp_path, "meta.safetensors", config="{oops"), "invalid 'config' metadata"),
        "non_finite": (tmp_path / "nan.safetensors", r"non-finite values in \['net\.2\.bias'\]"),
    }


@pytest.mark.parametrize(
    "kind",
    [
        "missing",
        "directory",
        "truncated",
        "not_safetensors",
        "other_format",
        "other_version",
        "other_architecture",
        "bad_metadata",
        "non_finite",
    ],
)
def test_check_weights_file_names_the_field_the_file_and_what_is_allowed(tmp_path, kind) -> None:
    from reqiba_sb3.ipnn.inference import load_numpy_ipnn
    from reqiba_sb3.ipnn.weights import check_weights_file

    path, problem = _bad_files(tmp_path)[kind]
    allowed = re.escape('allowed: None (the shipped file) or a file written by "reqiba ipnn-train"')
    for call in (lambda: check_weights_file(str(path)), lambda: load_numpy_ipnn(str(path))):
        with pytest.raises(IPNNWeightsError) as info:
            call()
        message = str(info.value)
        assert message.startswith(f"ipnn_weights='{path}': "), message
        assert re.search(problem, message), message
        assert re.search(allowed, message) or kind in ("non_finite", "other_architecture"), message
        assert message.count("allowed:") == 1 and "allowed: " in message and "reqiba ipnn-train" in message
    with pytest.raises(IPNNWeightsError, match=f"IPNN weights file '{re.escape(str(path))}'.*{problem}"):
        IPNN.load(path)  # the torch module reads through the same checks
    assert isinstance(info.value, ValueError)


def test_check_weights_file_names_the_differing_field_and_the_command_that_fixes_it(tmp_path) -> None:
    from reqiba_sb3.cli.ipnn_dataset import parse_overrides
    from reqiba_sb3.ipnn.weights import check_weights_file

    scenario = ReqibaConfig(alpha_los=3.0, beamwidth_deg=30.0)
    with pytest.raises(IPNNWeightsError) as info:
        check_weights_file(None, scenario)
    message = str(info.value)
    assert message.startswith(f"ipnn_weights=None (the shipped file '{default_weights_path()}'): trained for")
    assert "trained for alpha_los=2.1, the scenario has alpha_los=3.0: " in message
    command = '"reqiba ipnn-train --set alpha_los=3.0 --out ipnn_alpha_los3.safetensors"'
    assert f"train matching weights with {command}" in message
    assert message.endswith("and pass ipnn_weights=ipnn_alpha_los3.safetensors")
    # Two fields differ; the suggested --set flags give a config that passes the check.
    scenario = ReqibaConfig(alpha_nlos=3.5, bs_antenna_elements=4)
    trained = IPNN().save(tmp_path / "w.safetensors", ReqibaConfig(alpha_nlos=3.0), {})
    with pytest.raises(IPNNWeightsError) as info:
        check_weights_file(str(trained), scenario)
    message = str(info.value)
    assert message.startswith(f"ipnn_weights='{trained}': trained for bs_antenna_elements=8, alpha_nlos=3.0, ")
    assert "the scenario has bs_antenna_elements=4, alpha_nlos=3.5" in message
    command = re.search(r'"reqiba ipnn-train (.*) --out (\S+)"', message)
    assert command is not None and f"pass ipnn_weights={command.group(2)}" in message
    sets = re.findall(r"--set (\S+)", command.group(1))
    fixed = IPNN().save(tmp_path / command.group(2), parse_overrides(sets), {})
    assert check_weights_file(str(fixed), scenario).config["bs_antenna_elements"] == 4
    # A default-channel scenario with other weights is pointed at the shipped file.
    with pytest.raises(IPNNWeightsError, match=r"use the shipped file \(ipnn_weights=None"):
        check_weights_file(str(trained), ReqibaConfig())


def test_check_weights_file_returns_the_validated_arrays() -> None:
    from reqiba_sb3.ipnn.weights import check_weights_file, expected_shapes

    weights = check_weights_file(None, ReqibaConfig(uav_height_m=40.0, bs_density_per_km2=9.0))
    assert {k: v.shape for k, v in weights.tensors.items()} == expected_shapes(weights.architecture)
    assert all(v.dtype == np.float32 and not v.flags.writeable for v in weights.tensors.values())
    state = IPNN.pretrained().state_dict()
    assert all(np.array_equal(state[k].numpy(), v) for k, v in weights.tensors.items())
    assert weights.metadata["held_out"] == IPNN.pretrained().metadata["held_out"]


def test_write_weights_refuses_tensors_of_another_architecture(tmp_path) -> None:
    from reqiba_sb3.ipnn.weights import write_weights

    tensors = {k: v.numpy() for k, v in IPNN((4,), ("tanh",)).state_dict().items()}
    with pytest.raises(ValueError, match="do not match the architecture"):
        write_weights(tmp_path / "x.safetensors", tensors, IPNN((5,), ("tanh",)).architecture, ReqibaConfig(), {})
    assert not list(tmp_path.iterdir())


def test_one_owner_of_the_format_and_names() -> None:
    from reqiba_sb3.ipnn import network as ipnn
    from reqiba_sb3.ipnn import weights

    assert IPNNWeightsError is weights.IPNNWeightsError
    assert default_weights_path is weights.default_weights_path
    assert tuple(ipnn.ACTIVATIONS) == weights.ACTIVATION_NAMES
    assert not hasattr(ipnn, "CHANNEL_FIELDS") and not hasattr(ipnn, "PAPER_HIDDEN_SIZES")  # no re-exports
    assert not hasattr(ipnn, "_read_safetensors") and not hasattr(ipnn, "_check_config")


def test_old_version_and_inconsistent_files_are_refused(tmp_path) -> None:
    """Version-1 files (the paper-feature network shipped before the elevation features) and files whose
    elevation features use another BS height than their config are refused with a clear message."""
    old = {"hidden_sizes": [10, 20, 20], "activations": list(PAPER_ACTIVATIONS)}  # a version-1 architecture
    path = _with_metadata(tmp_path, "old.safetensors", version="1", architecture=json.dumps(old))
    with pytest.raises(
        IPNNWeightsError,
        match=r"old\.safetensors' has version '1', this code reads version '2' "
        r"\(retrain it with \"reqiba ipnn-train\"\)",
    ):
        IPNN.load(path)
    odd = _with_metadata(tmp_path, "odd.safetensors", config=json.dumps(ReqibaConfig(bs_height_m=20.0).to_dict()))
    with pytest.raises(IPNNWeightsError, match=r"odd\.safetensors' is inconsistent: .*bs_height_m=30\.0.*20\.0"):
        IPNN.load(odd)
    with pytest.raises(ValueError, match="build the network with the config's BS height"):
        IPNN().save(tmp_path / "x.safetensors", ReqibaConfig(bs_height_m=20.0), {})
    # The paper's features use no BS height: any config.
    paper = IPNN(PAPER_HIDDEN_SIZES, PAPER_ACTIVATIONS, "paper").save(
        tmp_path / "p.safetensors", ReqibaConfig(bs_height_m=20.0), {}
    )
    assert IPNN.load(paper).architecture == {
        "features": "paper",
        "bs_height_m": None,
        "hidden_sizes": [10, 20, 20],
        "activations": list(PAPER_ACTIVATIONS),
    }
