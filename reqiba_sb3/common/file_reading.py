"""Reading the files a user hands us, within limits, without running anything they hold.

Every reader here takes a limit and reads at most ``limit + 1`` bytes, whatever a header or a zip
directory declares, so a file over its limit is refused before it is held in memory. Each failure
is one :class:`~reqiba_sb3.common.errors.ReqibaFileError` naming the file (``where``) and what is wrong;
values from the file are cut by :func:`~reqiba_sb3.common.errors.shorten`. Nothing is unpickled:

- :func:`read_bytes`: a file's bytes;
- :func:`parse_json` / :func:`json_object`: JSON whose integers fit in 64 bits, nesting that Python
  can read (``RecursionError`` becomes the error), no ``NaN``/``Infinity`` unless allowed;
- :func:`open_zip` / :func:`read_member`: a zip whose directory has at most ``max_members``
  entries, members stored or deflated (the decompressor's output is bounded per call; bzip2 and
  LZMA are refused: one call may expand a few kilobytes into gigabytes);
- :func:`safetensors_header`: the tensor names, dtypes and shapes of a safetensors blob, checked
  against its length before any tensor is allocated;
- :func:`read_npz`: the plain arrays of an ``.npz`` (each array's header checked against the bytes
  it has; object arrays refused).

The limits are ours (sizes far above what reqiba-sb3 writes, far below what would exhaust memory).
This module imports neither torch nor the rest of the package (only :mod:`reqiba_sb3.common.errors`).
"""

from __future__ import annotations

import io
import json
import math
import os
import struct
import zipfile
import zlib
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from reqiba_sb3.common.errors import ReqibaFileError, shorten

__all__ = [
    "MAX_JSON_INT",
    "json_object",
    "open_zip",
    "parse_json",
    "read_bytes",
    "read_member",
    "read_npz",
    "safetensors_header",
]

#: Largest magnitude of a JSON integer (64-bit); larger ones are refused before any arithmetic.
MAX_JSON_INT = 2**63 - 1
#: Read granularity of zip members (bytes).
_CHUNK = 1 << 20
#: Compression methods read: stored and deflate (what SB3 and numpy write).
_COMPRESSIONS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate"}
#: End-of-central-directory record: signature, and the offset and format of its entry count.
_EOCD = b"PK\x05\x06"
_EOCD_MAX_SEARCH = 22 + 65535
#: safetensors dtypes and their sizes (bytes).
SAFETENSORS_DTYPES = {
    "F64": 8,
    "F32": 4,
    "F16": 2,
    "BF16": 2,
    "I64": 8,
    "I32": 4,
    "I16": 2,
    "I8": 1,
    "U8": 1,
    "BOOL": 1,
}


def read_bytes(path: str | os.PathLike[str], limit: int, what: str) -> bytes:
    """The bytes of the file ``path``, refused when it does not exist or holds more than ``limit``.

    :param path: the file.
    :param limit: most bytes allowed.
    :param what: how messages call it, e.g. ``"model file"``.
    """
    p = Path(path)
    if not p.is_file():
        raise ReqibaFileError(f"{what} {p} {'is a directory' if p.is_dir() else 'does not exist'}")
    try:
        with open(p, "rb") as fh:
            blob = fh.read(limit + 1)
    except OSError as err:
        raise ReqibaFileError(f"{what} {p} cannot be read: {err.strerror or err}") from None
    if len(blob) > limit:
        raise ReqibaFileError(f"{what} {p} is larger than {limit} bytes: allowed <= {limit}")
    return blob


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > 19 or abs(int(text)) > MAX_JSON_INT:
        raise ValueError(f"integer {shorten(text)} does not fit in 64 bits")
    return int(text)


def _no_constant(text: str) -> float:
    raise ValueError(f"{text} is not a number JSON allows")


def parse_json(blob: bytes | str, where: str, allow_nan: bool = False) -> Any:
    """The value of a JSON document.

    :param blob: the document (UTF-8 bytes or text).
    :param where: the file (and entry) for messages.
    :param allow_nan: accept ``NaN``/``Infinity`` (Python's ``json`` writes them for non-finite floats).
    """
    try:
        text = blob.decode("utf-8") if isinstance(blob, bytes) else blob
        constant = float if allow_nan else _no_constant
        return json.loads(text, parse_int=_bounded_int, parse_constant=constant)
    except UnicodeDecodeError as err:
        raise ReqibaFileError(f"{where} is not UTF-8 text ({err.reason} at byte {err.start})") from None
    except RecursionError:
        raise ReqibaFileError(f"{where} is not valid JSON: nested deeper than can be read") from None
    except json.JSONDecodeError as err:
        raise ReqibaFileError(
            f"{where} is not valid JSON: {err.msg} at line {err.lineno}, column {err.colno}"
        ) from None
    except ValueError as err:  # from the hooks
        raise ReqibaFileError(f"{where} is not valid JSON: {err}") from None


def json_object(blob: bytes | str, where: str, allow_nan: bool = False) -> dict[str, Any]:
    """:func:`parse_json` of a document that must hold an object."""
    value = parse_json(blob, where, allow_nan)
    if not isinstance(value, dict):
        raise ReqibaFileError(f"{where} must hold a JSON object, got {type(value).__name__}")
    return value


# ------------------------------------------------------------------------------------------- zip
def _member_count(fh: Any) -> int | None:
    """Entries declared by the zip's end-of-central-directory record (None: no record found)."""
    fh.seek(0, os.SEEK_END)
    size = fh.tell()
    fh.seek(max(0, size - _EOCD_MAX_SEARCH))
    tail = fh.read()
    at = tail.rfind(_EOCD)
    if at < 0 or len(tail) - at < 22:
        return None
    fh.seek(0)
    return int(struct.unpack_from("<H", tail, at + 10)[0])


def open_zip(path: str | os.PathLike[str], what: str, max_members: int) -> zipfile.ZipFile:
    """The zip archive ``path``, refused when it is not one or lists more than ``max_members`` entries.

    :param path: the file.
    :param what: how messages call it.
    :param max_members: most entries allowed (the count is read before the directory is parsed).
    """
    p = Path(path)
    if not p.is_file():
        raise ReqibaFileError(f"{what} {p} is a directory" if p.is_dir() else f"{what} not found: {p}")
    fh = open(p, "rb")
    try:
        count = _member_count(fh)
        if count is None:
            raise ReqibaFileError(f"{what} {p} is not a zip archive")
        if count > max_members:
            raise ReqibaFileError(f"{what} {p} lists {count} entries: allowed <= {max_members}")
        return zipfile.ZipFile(fh)
    except zipfile.BadZipFile as err:
        fh.close()
        raise ReqibaFileError(f"{what} {p} is not a readable zip archive ({err})") from None
    except BaseException:
        fh.close()
        raise


def read_member(archive: zipfile.ZipFile, name: str, limit: int, where: str) -> bytes:
    """The bytes of the entry ``name``: at most ``limit`` (decompressed), checked against its CRC.

    :param archive: the zip.
    :param name: the entry.
    :param limit: most bytes allowed once decompressed (counted as read, not as declared).
    :param where: the file, for messages.
    """
    try:
        info = archive.getinfo(name)
    except KeyError:
        raise ReqibaFileError(f"{where} has no entry {name!r}") from None
    if info.compress_type not in _COMPRESSIONS:
        raise ReqibaFileError(
            f"{where}: entry {name!r} uses compression method {info.compress_type}: allowed "
            f"{' or '.join(_COMPRESSIONS.values())}"
        )
    if info.file_size > limit:
        raise ReqibaFileError(f"{where}: entry {name!r} declares {info.file_size} bytes: allowed <= {limit}")
    out = bytearray()
    try:
        with archive.open(info) as fh:
            while len(out) <= limit:
                chunk = fh.read(min(_CHUNK, limit + 1 - len(out)))
                if not chunk:
                    break
                out += chunk
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, RuntimeError, NotImplementedError) as err:
        raise ReqibaFileError(f"{where}: entry {name!r} is damaged ({type(err).__name__}: {err})") from None
    if len(out) > limit:
        raise ReqibaFileError(f"{where}: entry {name!r} holds more than {limit} bytes: allowed <= {limit}")
    return bytes(out)


# ------------------------------------------------------------------------------------------- tensors
def safetensors_header(blob: bytes, where: str) -> tuple[dict[str, tuple[str, tuple[int, ...]]], dict[str, str]]:
    """``({name: (dtype, shape)}, metadata)`` of a safetensors blob, its offsets checked against its length.

    What this accepts, ``safetensors.{numpy,torch}.load(blob)`` then reads without allocating more
    than the blob holds.

    :param blob: the file's bytes.
    :param where: the file, for messages.
    """
    if len(blob) < 8:
        raise ReqibaFileError(f"{where} is truncated or not a safetensors file ({len(blob)} bytes)")
    (n,) = struct.unpack_from("<Q", blob)
    if n > len(blob) - 8:
        raise ReqibaFileError(f"{where} is truncated or not a safetensors file (header of {n} bytes)")
    header = json_object(blob[8 : 8 + n], f"{where} (safetensors header)")
    metadata = header.pop("__metadata__", None) or {}
    if not isinstance(metadata, dict) or not all(isinstance(v, str) for v in metadata.values()):
        raise ReqibaFileError(f"{where}: safetensors metadata must map names to strings")
    data_len, entries = len(blob) - 8 - n, {}
    for name, entry in header.items():
        ok = isinstance(entry, dict) and entry.get("dtype") in SAFETENSORS_DTYPES
        shape, offsets = (entry.get("shape"), entry.get("data_offsets")) if ok else (None, None)
        if not (ok and _ints(shape) and _ints(offsets) and len(offsets) == 2 and offsets[0] <= offsets[1] <= data_len):
            raise ReqibaFileError(f"{where} is truncated or not a safetensors file (tensor {shorten(name)})")
        if offsets[1] - offsets[0] != math.prod(shape) * SAFETENSORS_DTYPES[entry["dtype"]]:
            raise ReqibaFileError(f"{where}: tensor {shorten(name)} has {offsets[1] - offsets[0]} bytes for its shape")
        entries[name] = (entry["dtype"], tuple(shape))
    return entries, metadata


def _ints(value: Any) -> TypeGuard[list[int]]:
    """A list of integers >= 0."""
    return isinstance(value, list) and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in value)


# ------------------------------------------------------------------------------------------- npz
def read_npz(path: str | os.PathLike[str], names: Iterable[str], limit: int, what: str) -> dict[str, np.ndarray]:
    """The arrays ``names`` of an ``.npz`` file (``np.savez``), none pickled, at most ``limit`` bytes in all.

    :param path: the file.
    :param names: the arrays to read (a missing one is an error naming it).
    :param limit: most bytes of the file, and of its arrays once decompressed.
    :param what: how messages call it, e.g. ``"IPNN dataset file"``.
    """
    where = f"{what} {path}"
    arrays, budget = {}, limit
    with open_zip(path, what, max_members=64) as archive:
        for name in names:
            if f"{name}.npy" not in archive.namelist():
                raise ReqibaFileError(f"{where} lacks the array {name!r}")
            blob = read_member(archive, f"{name}.npy", budget, where)
            budget -= len(blob)
            arrays[name] = _npy_array(blob, f"{where}: array {name!r}")
    return arrays


def _npy_array(blob: bytes, where: str) -> np.ndarray:
    fh = io.BytesIO(blob)
    try:
        version = np.lib.format.read_magic(fh)
        read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, fortran, dtype = read_header(fh)
    except (ValueError, SyntaxError, TypeError) as err:
        raise ReqibaFileError(f"{where} is not a plain .npy array ({shorten(str(err))})") from None
    if dtype.hasobject:
        raise ReqibaFileError(f"{where} is not a file of plain arrays (pickled data is never loaded): it holds objects")
    count, offset = math.prod(shape), fh.tell()
    if (len(blob) - offset) != count * dtype.itemsize:
        raise ReqibaFileError(f"{where} has {len(blob) - offset} bytes of data for its shape {shorten(shape)}")
    array = np.frombuffer(blob, dtype=dtype, count=count, offset=offset)
    return array.reshape(shape, order="F" if fortran else "C")
