"""Hostile zips, JSON and safetensors: the bounded readers of ``reqiba_sb3.common.file_reading`` and the
network size measured on the meta device, each refused in one line within a small peak memory.

Each test is one failure class of an independent attack on the readers (zip end records that lie,
duplicate names, JSON bombs in a tensors header, JSON nested between the old parser's limit and
Python's, safetensors offsets that overlap, extractors the size estimate did not know).
"""

from __future__ import annotations

import json
import re
import struct
import tracemalloc
import zipfile
from pathlib import Path

import pytest
from safetensors.numpy import save as save_numpy

from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.common.file_reading import (
    MAX_JSON_DEPTH,
    MAX_SAFETENSORS_HEADER_BYTES,
    MAX_ZIP_DIRECTORY_BYTES,
    json_depth,
    open_zip,
    parse_json,
    read_bytes,
    safetensors_header,
)
from reqiba_sb3.model_files import INFO_ENTRY, TENSORS_ENTRY, load_model
from tests.model_file_crafting import info_of, rewrite

DEMO = Path(__file__).resolve().parents[1] / "reqiba_sb3" / "data" / "demo_reqiba.zip"


def _peak(fn, *args):
    """Run ``fn(*args)``; return (the exception it raised, the tracemalloc peak in bytes)."""
    tracemalloc.start()
    try:
        fn(*args)
    except Exception as err:
        return err, tracemalloc.get_traced_memory()[1]
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return None, peak


def _refused(fn, pattern: str, *args, peak_mb: float = 20.0) -> str:
    err, peak = _peak(fn, *args)
    assert isinstance(err, ReqibaFileError), repr(err)
    text = str(err)
    # under 300 characters besides the paths (the user's own, e.g. a long temporary directory)
    assert "\n" not in text and len(re.sub(r"/[^\s:']+", "P", text)) < 300, text
    assert re.search(pattern, text), text
    assert peak < peak_mb * 2**20, f"peak {peak / 2**20:.1f} MB"
    return text


# ----------------------------------------------------------------------------------- F1: lying end record
def _zip_with(path: Path, names: list[str]) -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        for name in names:
            archive.writestr(name, b"")
    return path


def _patch_end_count(path: Path, count: int) -> None:
    blob = bytearray(path.read_bytes())
    at = blob.rfind(b"PK\x05\x06")
    struct.pack_into("<HH", blob, at + 8, count, count)
    path.write_bytes(bytes(blob))


def test_an_end_record_that_lies_about_its_count_is_refused_from_the_directory_itself(tmp_path: Path) -> None:
    path = _zip_with(tmp_path / "liar.zip", [f"junk/{i}" for i in range(200)])
    _patch_end_count(path, 3)  # the 16-bit count says 3
    assert zipfile.ZipFile(path).namelist()[:1] == ["junk/0"]  # zipfile itself reads all 200
    _refused(open_zip, r"lists more than 64 entries: allowed <= 64", path, "model file", 64)
    _refused(load_model, r"lists more than 64 entries", path)


def test_a_central_directory_over_its_byte_limit_is_refused_before_it_is_parsed(tmp_path: Path) -> None:
    n = MAX_ZIP_DIRECTORY_BYTES // 60_000 + 2
    path = _zip_with(tmp_path / "big.zip", [f"{i:02d}" + "x" * 60_000 for i in range(n)])
    _patch_end_count(path, 1)
    _refused(open_zip, rf"central directory of \d+ bytes: allowed <= {MAX_ZIP_DIRECTORY_BYTES}", path, "m", 64)


def test_zip64_records_and_undecodable_names_are_one_line(tmp_path: Path) -> None:
    path = _zip_with(tmp_path / "names.zip", ["a"])
    blob = bytearray(path.read_bytes())
    at = blob.find(b"PK\x01\x02")
    struct.pack_into("<H", blob, at + 8, 0x800)  # the name is declared UTF-8
    name_at = at + 46
    blob[name_at] = 0xFF  # not UTF-8
    path.write_bytes(bytes(blob))
    _refused(open_zip, r"entry name that is not UTF-8", path, "m", 64)
    _refused(open_zip, r"is not a zip archive", _write(tmp_path / "junk.zip", b"PK\x05\x06" + b"\0" * 3), "m", 64)


def _write(path: Path, blob: bytes) -> Path:
    path.write_bytes(blob)
    return path


# ----------------------------------------------------------------------------------- F2: duplicate names
@pytest.mark.parametrize("second", ["reqiba.json", "reqiba.json\x00hidden"])
def test_two_entries_of_one_name_are_refused(tmp_path: Path, second: str) -> None:
    path = tmp_path / "dup.zip"
    with pytest.warns(UserWarning, match="Duplicate name") if "\x00" not in second else _nothing():
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr(INFO_ENTRY, b"{}")
            archive.writestr(second, json.dumps(info_of(DEMO)))
    # zipfile cuts a name at NUL, so both spellings collide: the last one would silently win
    assert zipfile.ZipFile(path).namelist() == [INFO_ENTRY, INFO_ENTRY]
    _refused(load_model, r"holds two entries named 'reqiba.json': allowed one per name", path)


class _nothing:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None


# ----------------------------------------------------------------------------------- F4: tensors header bomb
def test_a_json_bomb_in_the_tensors_header_is_refused_after_eight_bytes(tmp_path: Path) -> None:
    n = MAX_SAFETENSORS_HEADER_BYTES + 1
    bomb = struct.pack("<Q", n) + b"{" + b" " * (n - 2) + b"}"  # 16 MiB of header, deflated to ~16 KB
    path = rewrite(DEMO, tmp_path / "bomb.zip", entries={TENSORS_ENTRY: bomb})
    assert path.stat().st_size < 200_000
    _refused(load_model, rf"safetensors header of {n} bytes: allowed <= {MAX_SAFETENSORS_HEADER_BYTES}", path)
    # the same bound for every safetensors blob (weights files, prior classifier)
    _refused(safetensors_header, r"safetensors header of", bomb, "w.safetensors", peak_mb=40)


# ----------------------------------------------------------------------------------- F5: deep JSON
def test_json_depth_is_counted_before_parsing_and_bounded_well_under_the_recursion_limit() -> None:
    assert json_depth(b'{"a": [1, {"b": "[[[[{{{"}], "c": "\\"]]]"}') == 3  # brackets inside strings ignored
    assert json_depth(b"17") == 0
    ok = "[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH
    assert parse_json(ok, "x") == eval(ok)
    for depth in (MAX_JSON_DEPTH + 1, 300, 990, 200_000):  # 300-990: the old parser read them, then code recursed
        with pytest.raises(ReqibaFileError, match=rf"nested deeper than can be read \(allowed <= {MAX_JSON_DEPTH}"):
            parse_json("[" * depth + "]" * depth, "f.json")
    with pytest.raises(ReqibaFileError, match="is not a finite number"):
        parse_json("[1e999]", "f.json")  # a float literal that overflows is not a JSON number
    with pytest.raises(ReqibaFileError, match="holds 11 bytes: allowed <= 10"):
        parse_json(b"[1,2,3,4,5]", "f.json", limit=10)


def test_a_model_file_of_300_deep_settings_is_refused_in_one_line(tmp_path: Path) -> None:
    info = info_of(DEMO)
    deep: object = 1
    for _ in range(300):
        deep = [deep]
    info["policy"]["kwargs"]["optimizer_kwargs"] = {"deep": deep}
    path = rewrite(DEMO, tmp_path / "deep.zip", entries={INFO_ENTRY: json.dumps(info).encode()})
    _refused(load_model, r"reqiba.json is not valid JSON: nested deeper than can be read", path)


# ----------------------------------------------------------------------------------- F9: safetensors offsets
def _blob(header: dict, data: bytes) -> bytes:
    text = json.dumps(header).encode()
    return struct.pack("<Q", len(text)) + text + data


@pytest.mark.parametrize(
    ("offsets", "problem"),
    [([[0, 8], [4, 12]], "overlaps the previous tensor"), ([[0, 8], [12, 20]], "leaves a gap before it")],
)
def test_safetensors_offsets_must_tile_the_data(tmp_path: Path, offsets: list, problem: str) -> None:
    header = {f"t{i}": {"dtype": "F32", "shape": [2], "data_offsets": o} for i, o in enumerate(offsets)}
    blob = _blob(header, bytes(offsets[-1][1]))
    with pytest.raises(ReqibaFileError, match=problem):
        safetensors_header(blob, "w.safetensors")
    from reqiba_sb3.baselines.prior.model import PriorClassifier

    good = save_numpy({"a": __import__("numpy").zeros(2, "float32")}, metadata={"reqiba": "{}"})
    entries, _ = safetensors_header(good, "ok")
    assert entries == {"a": ("F32", (2,))}
    path = _write(tmp_path / "prior.safetensors", _blob({**header, "__metadata__": {"reqiba": "{}"}}, blob[-20:]))
    with pytest.raises(ReqibaFileError, match=r"prior.safetensors"):
        PriorClassifier.load(path)


# ----------------------------------------------------------------------------------- F13 (reader side)
def test_only_regular_files_are_read_and_errors_name_the_file(tmp_path: Path) -> None:
    import os

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(ReqibaFileError, match=r"fifo is not a regular file"):
        read_bytes(fifo, 100, "IPNN weights file")  # would block forever if opened
    with pytest.raises(ReqibaFileError, match=r"/proc/self/pagemap is a file of proc"):
        read_bytes("/proc/self/pagemap", 100, "IPNN weights file")
    with pytest.raises(ReqibaFileError, match=r"is a directory"):
        read_bytes(tmp_path, 100, "IPNN weights file")
    big = _write(tmp_path / "big.bin", bytes(1001))
    with pytest.raises(ReqibaFileError, match=r"big.bin is larger than 1000 bytes"):
        read_bytes(big, 1000, "IPNN weights file")


# ----------------------------------------------------------------------------------- F3: size of what is built
@pytest.mark.parametrize(
    ("edit", "pattern"),
    [
        ({"features_extractor_class": {"class": "FlattenExtractor"}, "net_arch": [60000, 60000]}, r"\d+ bytes"),
        ({"features_extractor_class": {"class": "CombinedExtractor"}, "net_arch": [40000, 40000]}, r"\d+ bytes"),
        ({"architecture": "authors", "net_arch": None, "stream_arch": None}, r"bytes|build"),
        ({"net_arch": [16000, 16000]}, r"\d+ bytes"),
    ],
)
def test_the_size_is_that_of_the_classes_built_whatever_the_extractor(tmp_path: Path, edit: dict, pattern: str) -> None:
    info = info_of(DEMO)
    kwargs = info["policy"]["kwargs"]
    kwargs.update(edit)
    if "features_extractor_class" in edit:
        kwargs["features_extractor_kwargs"] = {}
    if edit.get("architecture") == "authors":
        for key in ("net_arch", "stream_arch", "dueling", "activation_fn"):
            kwargs.pop(key, None)
    path = rewrite(DEMO, tmp_path / "big.zip", entries={INFO_ENTRY: json.dumps(info).encode()})
    text = _refused(load_model, pattern, path, peak_mb=150)
    assert "model file" in text
