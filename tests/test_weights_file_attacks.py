"""Crafted IPNN and prior-classifier weights files: one ReqibaFileError line each, checked before building."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from safetensors.numpy import save_file

import reqiba_sb3.ipnn.weights as weights_module
from reqiba_sb3.baselines.prior.model import PriorClassifier
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.ipnn.weights import IPNNWeightsError, read_weights
from reqiba_sb3.policies import IPNN


def shipped_parts() -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The tensors and metadata of the shipped IPNN weights."""
    from safetensors import safe_open

    from reqiba_sb3.policies import default_weights_path

    with safe_open(str(default_weights_path()), framework="np") as fh:
        return {k: fh.get_tensor(k) for k in fh.keys()}, dict(fh.metadata())


def crafted(path: Path, tensors: dict[str, np.ndarray] | None = None, **metadata: str) -> Path:
    base_tensors, base_meta = shipped_parts()
    save_file(base_tensors if tensors is None else tensors, str(path), metadata={**base_meta, **metadata})
    return path


def refused(path: Path, match: str) -> str:
    with pytest.raises(IPNNWeightsError, match=match) as err:
        read_weights(path)
    text = str(err.value)
    assert isinstance(err.value, ReqibaFileError) and str(path) in text and "\n" not in text and len(text) < 900
    return text


def test_ipnn_metadata_attacks_are_one_line(tmp_path: Path) -> None:
    arch = json.loads(shipped_parts()[1]["architecture"])
    big = json.dumps(arch).replace(f'"bs_height_m": {arch["bs_height_m"]}', '"bs_height_m": 1' + "0" * 400)
    refused(crafted(tmp_path / "big.safetensors", architecture=big), r"does not fit in 64 bits")
    refused(crafted(tmp_path / "deep.safetensors", training="[" * 200_000), r"nested deeper than can be read")
    refused(crafted(tmp_path / "list.safetensors", architecture="[1]"), r"invalid architecture metadata")
    wide = json.dumps({**arch, "hidden_sizes": [12000, 12000]})
    refused(crafted(tmp_path / "wide.safetensors", architecture=wide), r"does not match its architecture .*12000")
    # a training record cannot stand in for the file's own keys
    fake = json.dumps({"config": {"alpha_los": 9.0}, "path": "/elsewhere"})
    path = crafted(tmp_path / "fake.safetensors", training=fake)
    assert read_weights(path).metadata["config"]["alpha_los"] == 2.1
    assert IPNN.load(path).metadata["path"] == str(path)


def test_ipnn_files_are_read_within_a_limit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = crafted(tmp_path / "w.safetensors")
    monkeypatch.setattr(weights_module, "MAX_WEIGHTS_BYTES", 1000)
    refused(path, r"is larger than 1000 bytes")


def test_a_lying_safetensors_header_is_refused(tmp_path: Path) -> None:
    header = json.dumps({"net.0.weight": {"dtype": "F32", "shape": [10**9], "data_offsets": [0, 4 * 10**9]}})
    path = tmp_path / "lying.safetensors"
    path.write_bytes(len(header).to_bytes(8, "little") + header.encode() + bytes(64))
    refused(path, r"truncated or not a safetensors file")


def prior_file(path: Path, record: dict[str, Any] | None = None, **changes: Any) -> Path:
    model = PriorClassifier(n_candidates=4, n_nearest=2, hidden=8)
    model.save(path)
    if record is None:
        from safetensors import safe_open

        with safe_open(str(path), framework="pt") as fh:
            record = {**json.loads(fh.metadata()["reqiba"]), **changes}
    tensors = {k: v.numpy() for k, v in model.state_dict().items()}
    save_file(tensors, str(path), metadata={"reqiba": json.dumps(record) if isinstance(record, dict) else record})
    return path


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"hidden": None}, r"metadata .*'hidden': None.* is invalid: expected integers >= 1"),
        ({"hidden": 10**9}, r"does not match the classifier layout|tensor 'net.0.weight' has shape"),
        ({"n_candidates": "x"}, r"is invalid: expected integers"),
        ({"n_nearest": True}, r"is invalid: expected integers"),
        ({"format": "other"}, r"holds format='other'"),
    ],
)
def test_prior_metadata_attacks_are_one_line(tmp_path: Path, changes: dict[str, Any], match: str) -> None:
    path = prior_file(tmp_path / "p.safetensors", **changes)
    with pytest.raises(ReqibaFileError, match=match) as err:
        PriorClassifier.load(path)
    assert str(path) in str(err.value) and len(str(err.value)) < 600


def test_prior_deep_metadata_and_nan_weights(tmp_path: Path) -> None:
    path = prior_file(tmp_path / "deep.safetensors", record="[" * 200_000)
    with pytest.raises(ReqibaFileError, match="nested deeper than can be read"):
        PriorClassifier.load(path)
    model = PriorClassifier(n_candidates=4, n_nearest=2, hidden=8)
    with torch.no_grad():
        model.net[0].weight.fill_(float("nan"))
    model.save(tmp_path / "nan.safetensors")
    with pytest.raises(ReqibaFileError, match=r"tensors \['net.0.weight'\] have non-finite values"):
        PriorClassifier.load(tmp_path / "nan.safetensors")
