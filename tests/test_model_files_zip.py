"""Crafted model zips: bounded reads, refused compressions, damaged streams, payloads in entries never read."""

from __future__ import annotations

import base64
import json
import pickle
import struct
import zipfile
from pathlib import Path

import cloudpickle
import numpy as np
import pytest
from model_file_crafting import CFG, Payload, info_of, observations, q_values, rewrite, torch_payload, trained_model

import reqiba_sb3.model_files.archive as mf
from reqiba_sb3 import DoubleDQN
from reqiba_sb3.baselines import make_env
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.model_files import INFO_ENTRY, TENSORS_ENTRY, load_model, save_model


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[DoubleDQN, Path]:
    model = trained_model(episodes=2)
    return model, save_model(model, tmp_path_factory.mktemp("zip") / "m.zip")


def patch_member(path: Path, name: str, **fields: int) -> Path:
    """Overwrite header fields of ``name`` in both its local header and its central-directory entry:
    ``method`` (compression) and ``size`` (declared uncompressed size)."""
    blob = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as archive:
        local = archive.getinfo(name).header_offset
    central = blob.index(b"PK\x01\x02")
    while blob[central + 46 : central + 46 + struct.unpack_from("<H", blob, central + 28)[0]] != name.encode():
        central = blob.index(b"PK\x01\x02", central + 4)
    for offset, (method_at, size_at) in ((local, (8, 22)), (central, (10, 24))):
        if "method" in fields:
            struct.pack_into("<H", blob, offset + method_at, fields["method"])
        if "size" in fields:
            struct.pack_into("<I", blob, offset + size_at, fields["size"])
    path.write_bytes(bytes(blob))
    return path


def refused(path: Path, match: str) -> str:
    with pytest.raises(ReqibaFileError, match=match) as err:
        load_model(path)
    text = str(err.value)
    assert str(path) in text and "\n" not in text and len(text) < 700, text
    return text


def test_bzip2_entries_are_refused_before_decompressing(saved, tmp_path: Path) -> None:
    """One bzip2 call may expand kilobytes into gigabytes: the method is refused, whatever the sizes say."""
    _, path = saved
    crafted = rewrite(path, tmp_path / "bz.zip", compression=zipfile.ZIP_BZIP2)
    refused(crafted, r"entry 'reqiba.json' uses compression method 12: allowed stored or deflate")
    crafted = rewrite(path, tmp_path / "lzma.zip", compression=zipfile.ZIP_LZMA)
    refused(crafted, r"uses compression method 14")


def test_unsupported_compression_method_is_one_line(saved, tmp_path: Path) -> None:
    _, path = saved
    crafted = patch_member(rewrite(path, tmp_path / "m9.zip"), INFO_ENTRY, method=9)
    refused(crafted, r"entry 'reqiba.json' uses compression method 9: allowed stored or deflate")


def test_an_entry_over_its_limit_is_refused_whatever_its_header_says(
    saved, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _, path = saved
    info = info_of(path)
    info["padding"] = " " * 300_000  # deflates to a few hundred bytes
    big = rewrite(path, tmp_path / "big.zip", entries={INFO_ENTRY: json.dumps(info).encode()})
    monkeypatch.setattr(mf, "MAX_INFO_BYTES", 100_000)
    refused(big, r"entry 'reqiba.json' declares \d+ bytes: allowed <= 100000")
    # the header lies (declares 50 000 bytes): reading stops, the stream is refused as damaged
    liar = patch_member(rewrite(big, tmp_path / "liar.zip"), INFO_ENTRY, size=50_000)
    refused(liar, r"entry 'reqiba.json' is damaged \(BadZipFile: Bad CRC-32")
    # the tensors have their own limit
    monkeypatch.setattr(mf, "MAX_TENSORS_BYTES", 1000)
    refused(path, rf"entry '{TENSORS_ENTRY}' declares \d+ bytes: allowed <= 1000")


def test_a_corrupt_deflate_stream_is_one_line(saved, tmp_path: Path) -> None:
    _, path = saved
    crafted = rewrite(path, tmp_path / "corrupt.zip")
    blob = bytearray(crafted.read_bytes())
    with zipfile.ZipFile(crafted) as archive:
        member = archive.getinfo(TENSORS_ENTRY)
    start = member.header_offset + 30 + len(TENSORS_ENTRY)
    blob[start : start + 64] = bytes(64)  # zeros over the start of the deflate stream
    crafted.write_bytes(bytes(blob))
    refused(crafted, rf"entry '{TENSORS_ENTRY}' is damaged \((error|BadZipFile)")


def test_too_many_entries_are_refused_before_the_directory_is_read(saved, tmp_path: Path) -> None:
    _, path = saved
    crafted = rewrite(path, tmp_path / "many.zip", entries={f"junk/{i}": b"" for i in range(100)})
    with pytest.raises(ReqibaFileError, match=r"lists more than 64 entries: allowed <= 64"):
        load_model(crafted)


def test_files_that_are_not_reqiba_model_files(saved, tmp_path: Path) -> None:
    model, path = saved
    with pytest.raises(ReqibaFileError, match=r"model file not found: .*missing.zip"):
        load_model(tmp_path / "missing.zip")
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(ReqibaFileError, match=r"junk.zip is not a zip archive"):
        load_model(tmp_path / "junk.zip")
    # plain model.save (or rl-zoo3): one line pointing to DoubleDQN.load for trusted files
    model.save(tmp_path / "plain.zip")
    text = refused(tmp_path / "plain.zip", r"has no reqiba.json: it was not written by .*save_model")
    assert "DoubleDQN.load(path)" in text and "runs code" in text
    # a file of an earlier reqiba-sb3 (format 1: reqiba.json without the settings)
    old = rewrite(path, tmp_path / "v1.zip", info=lambda i: i.update(format_version=1))
    text = refused(old, r"format_version=1: this reqiba-sb3 reads format 'reqiba-sb3 model' version 2")
    assert "DoubleDQN.load(path)" in text and "save it again" in text


def test_payloads_in_sb3_entries_are_never_read(saved, tmp_path: Path) -> None:
    """SB3's data and .pth entries may hold anything: load_model does not open them."""
    model, path = saved
    marker = tmp_path / "pwned"
    entries = {
        "policy.pth": torch_payload(marker),
        "policy.optimizer.pth": torch_payload(marker),
        "pytorch_variables.pth": pickle.dumps(Payload(marker)),
        "extra/thing.pth": torch_payload(marker),
        "data": json.dumps({"lr_schedule": {":serialized:": "gAR9lC4="}, "policy_kwargs": [1, "x"]}).encode(),
    }
    crafted = rewrite(path, tmp_path / "payload.zip", entries=entries)
    obs = observations()
    np.testing.assert_array_equal(q_values(load_model(crafted), obs), q_values(model, obs))
    assert not marker.exists()
    # pytorch_variables.pth as SB3 reads it, with attribute paths that would write anywhere: not read either
    for variables in ([1, 2], "text", {"__class__.__init__": 1}):
        crafted = rewrite(path, tmp_path / "vars.zip", entries={"pytorch_variables.pth": pickle.dumps(variables)})
        np.testing.assert_array_equal(q_values(load_model(crafted), obs), q_values(model, obs))
    # the payload is real: SB3's trusting loader runs one in data's lr_schedule; load_model does not
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    payload = base64.b64encode(cloudpickle.dumps(Payload(marker))).decode()
    data["lr_schedule"] = {":type:": "<class 'evil'>", ":serialized:": payload}
    crafted = rewrite(path, tmp_path / "real.zip", entries={"data": json.dumps(data).encode()})
    load_model(crafted)
    assert not marker.exists()
    DoubleDQN.load(crafted, env=make_env(CFG))
    assert marker.exists()
