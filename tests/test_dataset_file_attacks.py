"""Crafted dataset files (IPNN and prior .npz): plain arrays only, headers checked against their bytes,
metadata checked; one ReqibaFileError line each."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.baselines.prior.dataset import PriorDataset
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.training.ipnn_dataset import DATASET_FORMAT, DATASET_VERSION, load_dataset

N = 4


def npz(path: Path, **arrays: np.ndarray | bytes) -> Path:
    """An .npz of these arrays (bytes: written as the member's raw content)."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, value in arrays.items():
            if isinstance(value, bytes):
                archive.writestr(f"{name}.npy", value)
            else:
                buf = io.BytesIO()
                np.save(buf, value, allow_pickle=True)
                archive.writestr(f"{name}.npy", buf.getvalue())
    return path


def metadata(**changes: object) -> np.ndarray:
    meta = {
        "format": DATASET_FORMAT,
        "version": DATASET_VERSION,
        "seed": 0,
        "height_range_m": [0.0, 300.0],
        "gain_floor_db": -30.0,
        "log_fraction": 0.5,
        "distance_range_m": None,
        "config": ReqibaConfig().to_dict(),
    }
    return np.array(json.dumps({**meta, **changes}))


def ipnn_arrays(**changes: object) -> dict[str, object]:
    arrays: dict[str, object] = {k: np.zeros(N) for k in ("distance_m", "height_m", "power_dbm", "target_dbm")}
    return {"metadata": metadata(), "los": np.zeros(N, dtype=bool), **arrays, **changes}


def refused(path: Path, match: str, loader=load_dataset) -> None:
    with pytest.raises(ReqibaFileError, match=match) as err:
        loader(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value) and len(str(err.value)) < 700


def lying_header(shape: tuple[int, ...]) -> bytes:
    """A .npy whose header declares ``shape`` float64 but which holds 8 bytes."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return buf.getvalue() + bytes(8)


def test_the_crafted_ipnn_dataset_is_valid(tmp_path: Path) -> None:
    assert len(load_dataset(npz(tmp_path / "ok.npz", **ipnn_arrays()))) == N


@pytest.mark.parametrize(
    ("name", "changes", "match"),
    [
        (
            "pickle",
            {"distance_m": np.array([object()] * N)},
            r"not a file of plain arrays \(pickled data is never loaded\)",
        ),
        ("lying header", {"height_m": lying_header((10**12,))}, r"has 8 bytes of data for its shape"),
        ("garbage npy", {"height_m": b"not an npy"}, r"is not a plain .npy array"),
        ("strings", {"power_dbm": np.array(["a"] * N)}, r"arrays \['power_dbm'\] are not numbers"),
        (
            "lengths",
            {"target_dbm": np.zeros(N + 1)},
            r"invalid metadata or arrays: dataset array 'target_dbm' has shape",
        ),
        ("deep", {"metadata": np.array("[" * 200_000)}, r"nested deeper than can be read"),
        ("big int", {"metadata": metadata(seed=10**400)}, r"does not fit in 64 bits"),
        ("seed type", {"metadata": metadata(seed="abc")}, r"expected an integer, got 'abc'"),
        ("range type", {"metadata": metadata(height_range_m=5)}, r"expected two numbers, got 5"),
        ("config", {"metadata": metadata(config={"uav_height_m": -1})}, r"invalid metadata or arrays: uav_height_m=-1"),
        ("config type", {"metadata": metadata(config=[1])}, r"invalid metadata or arrays"),
        ("no metadata keys", {"metadata": np.array("{}")}, r"has format None version None"),
    ],
)
def test_ipnn_dataset_attacks(tmp_path: Path, name: str, changes: dict, match: str) -> None:
    refused(npz(tmp_path / "bad.npz", **ipnn_arrays(**changes)), match)


def test_a_missing_array_and_junk_files(tmp_path: Path) -> None:
    arrays = ipnn_arrays()
    del arrays["los"]
    refused(npz(tmp_path / "missing.npz", **arrays), r"lacks the array 'los'")
    (tmp_path / "junk.npz").write_bytes(b"junk")
    refused(tmp_path / "junk.npz", r"is not a zip archive \(unreadable")


def test_prior_dataset_attacks(tmp_path: Path) -> None:
    good = {
        "features": np.zeros((N, 3), dtype=np.float32),
        "labels": np.zeros(N, dtype=np.int64),
        "candidate_sinr": np.zeros((N, 2)),
        "trial": np.zeros(N, dtype=np.int64),
        "height_m": np.zeros(N),
    }
    assert len(PriorDataset.load(npz(tmp_path / "ok.npz", **good))) == N
    load = PriorDataset.load
    refused(
        npz(tmp_path / "p.npz", **{**good, "labels": np.array([object()] * N)}), r"pickled data is never loaded", load
    )
    refused(npz(tmp_path / "l.npz", **{**good, "trial": lying_header((10**12,))}), r"bytes of data for its shape", load)
    refused(npz(tmp_path / "n.npz", **{**good, "height_m": np.zeros(N + 2)}), r"different numbers of samples", load)
    refused(
        npz(tmp_path / "s.npz", **{**good, "labels": np.array(5)}),
        r"array .labels. has dtype int64 and shape \(\): allowed numbers of 1 dimension",
        load,
    )


def npy_of_shape(shape: tuple[int, ...]) -> bytes:
    """A .npy whose header declares ``shape`` (any integers, e.g. negative ones) float64, and no data."""
    header = repr({"descr": "<f8", "fortran_order": False, "shape": shape}).encode()
    header += b" " * (-(len(header) + 11) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header


# F14: arrays and metadata of the wrong shape or range were tracebacks (ValueError, IndexError) before
def test_ipnn_dataset_metadata_and_shapes_of_the_wrong_kind(tmp_path: Path) -> None:
    two = np.array([json.dumps({"format": DATASET_FORMAT}), "x"])
    refused(npz(tmp_path / "m.npz", **ipnn_arrays(metadata=two)), r"metadata is an array of shape \(2,\).*allowed one")
    refused(npz(tmp_path / "f.npz", **ipnn_arrays(metadata=np.array(3.0))), r"dtype float64: allowed one JSON string")
    for shape in ((-1, -1), (-4,), (2,) * 9):
        refused(
            npz(tmp_path / "s.npz", **ipnn_arrays(height_m=npy_of_shape(shape))), r"has the shape .*allowed at most"
        )


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        (
            {"features": np.zeros(N, np.float32)},
            r"array 'features' has dtype float32 and shape \(4,\): allowed numbers of 2",
        ),
        ({"candidate_sinr": np.zeros(N)}, r"array 'candidate_sinr' .* allowed numbers of 2"),
        ({"labels": np.full(N, 2)}, r"labels must be integers in 0..1 \(a slot of candidate_sinr\)"),
        ({"labels": np.full(N, -1)}, r"labels must be integers in 0..1"),
        ({"labels": np.zeros(N)}, r"labels must be integers"),
        ({"features": np.full((N, 3), np.nan, np.float32)}, r"'features' has non-finite values"),
        ({"trial": npy_of_shape((-1, -1))}, r"has the shape \(-1, -1\)"),
    ],
)
def test_prior_dataset_content_is_checked_on_load(tmp_path: Path, changes: dict, match: str) -> None:
    good = {
        "features": np.zeros((N, 3), dtype=np.float32),
        "labels": np.zeros(N, dtype=np.int64),
        "candidate_sinr": np.zeros((N, 2)),
        "trial": np.zeros(N, dtype=np.int64),
        "height_m": np.zeros(N),
    }
    refused(npz(tmp_path / "bad.npz", **{**good, **changes}), match, PriorDataset.load)
