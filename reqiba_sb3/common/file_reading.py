"""Reading the files a user hands us, within limits, without running anything they hold.

Every reader here takes a limit and reads at most ``limit + 1`` bytes, whatever a header or a zip
directory declares, so a file over its limit is refused before it is held in memory. Each failure
is one :class:`~reqiba_sb3.common.errors.ReqibaFileError` naming the file (``where``) and what is wrong;
values from the file are cut by :func:`~reqiba_sb3.common.errors.shorten`. Nothing is unpickled:

- :func:`read_bytes`: a file's bytes;
- :func:`parse_json` / :func:`json_object`: the one JSON reader of the project: a document of at
  most :data:`MAX_JSON_BYTES` (unless the caller gives a smaller limit), nested at most
  :data:`MAX_JSON_DEPTH` deep (counted before parsing, so no reader or writer downstream can
  recurse too deep), integers that fit in 64 bits, no ``NaN``/``Infinity`` (nor a float literal
  that overflows to one) unless allowed;
- :func:`open_zip` / :func:`read_member`: a zip whose central directory is parsed by this module
  first, within its own limits (:data:`MAX_ZIP_DIRECTORY_BYTES`, ``max_members`` entries counted
  in the directory itself, never taken from the end record's 16-bit count; no ZIP64 records; no
  two entries of one name), members stored or deflated (the decompressor's output is bounded per
  call; bzip2 and LZMA are refused: one call may expand a few kilobytes into gigabytes);
- :func:`safetensors_header`: the tensor names, dtypes and shapes of a safetensors blob, its header
  at most :data:`MAX_SAFETENSORS_HEADER_BYTES`, its tensors' offsets tiling the data exactly (no
  gap, no overlap), checked before any tensor is allocated;
- :func:`read_csv`: the rows of a results table (``reqiba evaluate``'s, ``reqiba sweep``'s), within
  :data:`MAX_CSV_BYTES`, fields of at most :data:`MAX_CSV_FIELD_CHARS`, the columns asked for present
  in every row and the numeric ones numbers (a FIFO is refused, never opened);
- :func:`read_npz`: the plain arrays of an ``.npz`` (each array's header checked against the bytes
  it has; object arrays refused).

The limits are ours (sizes far above what reqiba-sb3 writes, far below what would exhaust memory).
This module imports neither torch nor the rest of the package (only :mod:`reqiba_sb3.common.errors` and
:mod:`reqiba_sb3.common.text`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import stat
import struct
import zipfile
import zlib
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from reqiba_sb3.common.errors import ReqibaFileError, cut, shorten
from reqiba_sb3.common.text import printable

__all__ = [
    "MAX_CSV_BYTES",
    "MAX_CSV_FIELD_CHARS",
    "MAX_JSON_BYTES",
    "MAX_JSON_DEPTH",
    "MAX_JSON_INT",
    "MAX_METADATA_DEPTH",
    "MAX_SAFETENSORS_HEADER_BYTES",
    "MAX_ZIP_DIRECTORY_BYTES",
    "check_regular_file",
    "json_object",
    "open_zip",
    "parse_json",
    "read_bytes",
    "read_csv",
    "read_member",
    "read_npz",
    "safetensors_header",
]

#: Largest magnitude of a JSON integer (64-bit); larger ones are refused before any arithmetic.
MAX_JSON_INT = 2**63 - 1
#: Largest JSON document read (bytes), unless a caller gives a smaller limit (sweep point files are the largest).
MAX_JSON_BYTES = 64 * 2**20
#: Deepest nesting of a JSON document (arrays and objects); what the project writes nests at most 8 deep, and
#: Python's own recursion limit (1000) is far above it, so no reader or writer of the value can recurse too deep.
MAX_JSON_DEPTH = 64
#: Largest results table read (bytes): an ``episodes.csv`` of 100 000 episodes of 20 schemes takes about 200 MB;
#: a sweep CSV about 100 KB.
MAX_CSV_BYTES = 256 * 2**20
#: Longest CSV field (characters; the csv module's own limit is 131 072, raised as an error of its own).
MAX_CSV_FIELD_CHARS = 4096
#: Deepest nesting of JSON metadata inside a weights file or dataset (a model file records it a few levels down).
MAX_METADATA_DEPTH = 32
#: Largest zip central directory read (bytes): 64 entries of SB3's names take about 4 KB.
MAX_ZIP_DIRECTORY_BYTES = 2**20
#: Largest safetensors header (bytes): a model's takes a few KB (safetensors itself refuses headers over 100 MB).
MAX_SAFETENSORS_HEADER_BYTES = 16 * 2**20
#: Most dimensions of an ``.npy`` array (NumPy's own limit is 64; what the project writes has at most 2).
_MAX_NDIM = 8
#: Read granularity of zip members (bytes).
_CHUNK = 1 << 20
#: Compression methods read: stored and deflate (what SB3 and numpy write).
_COMPRESSIONS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate"}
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
    size = check_regular_file(p, what).st_size
    if size > limit:
        raise ReqibaFileError(f"{what} {shown_path(p)} is larger than {limit} bytes: allowed <= {limit}")
    try:
        with open(p, "rb") as fh:  # a read of n bytes allocates n first: read what the file holds (and 1 more)
            blob = fh.read(size + 1)
            if len(blob) > size:  # it grew since: read on, still within the limit
                blob += fh.read(limit + 1 - len(blob))
    except OSError as err:
        raise ReqibaFileError(f"{what} {shown_path(p)} cannot be read: {err.strerror or err}") from None
    if len(blob) > limit:
        raise ReqibaFileError(f"{what} {shown_path(p)} is larger than {limit} bytes: allowed <= {limit}")
    return blob


def shown_path(path: str | os.PathLike[str]) -> str:
    """A path as shown in a message: control characters escaped, cut to 200 characters."""
    text = os.fspath(path)
    clean = printable(text if isinstance(text, str) else os.fsdecode(text))
    return clean if len(clean) <= 200 else f"{clean[:200]}... ({len(clean)} characters)"


def check_regular_file(path: str | os.PathLike[str], what: str) -> os.stat_result:
    """``os.stat`` of ``path``, refused unless it is a regular file (a directory, a FIFO, a device or a
    missing path: one line naming it). Files of ``/proc`` and ``/sys``, which claim a size they do not
    have or fail to read, are refused too.

    :param path: the file.
    :param what: how messages call it.
    """
    p = Path(path)
    try:
        st = p.stat()
    except (OSError, ValueError) as err:  # ValueError: a NUL byte in the path
        problem = "does not exist" if isinstance(err, FileNotFoundError) else f"cannot be read: {_reason(err)}"
        raise ReqibaFileError(f"{what} {shown_path(p)} {problem}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ReqibaFileError(f"{what} {shown_path(p)} is a directory: allowed a regular file")
    if not stat.S_ISREG(st.st_mode):
        raise ReqibaFileError(f"{what} {shown_path(p)} is not a regular file (a FIFO, socket or device)")
    resolved = os.path.realpath(p)
    if resolved.startswith(("/proc/", "/sys/", "/dev/")):
        raise ReqibaFileError(f"{what} {shown_path(p)} is a file of {resolved.split('/')[1]}: allowed a regular file")
    return st


def _reason(err: BaseException) -> str:
    return str(getattr(err, "strerror", None) or err)


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > 19 or abs(int(text)) > MAX_JSON_INT:
        raise ValueError(f"integer {shorten(text)} does not fit in 64 bits")
    return int(text)


def _no_constant(text: str) -> float:
    raise ValueError(f"{text} is not a number JSON allows")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{shorten(text)} is not a finite number")
    return value


#: A JSON string literal (escapes included), removed before the nesting is counted.
_JSON_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"', re.S)
_OPEN, _CLOSE = np.zeros(256, np.int8), np.zeros(256, np.int8)
_OPEN[[ord("["), ord("{")]] = 1
_CLOSE[[ord("]"), ord("}")]] = 1


def json_depth(blob: bytes) -> int:
    """The deepest nesting of arrays and objects in a JSON document (0 for a scalar), counted without
    parsing it (strings removed, then a running sum of brackets, vectorised, in blocks of 1 MiB).

    :param blob: the document's UTF-8 bytes.
    """
    bare = _JSON_STRING.sub(b'""', blob)
    depth, deepest = 0, 0
    for start in range(0, len(bare), _CHUNK):
        codes = np.frombuffer(bare, np.uint8, count=min(_CHUNK, len(bare) - start), offset=start)
        running = np.cumsum(_OPEN[codes].astype(np.int32) - _CLOSE[codes], dtype=np.int64) + depth
        if running.size:
            deepest, depth = max(deepest, int(running.max())), int(running[-1])
    return deepest


def parse_json(
    blob: bytes | str, where: str, allow_nan: bool = False, limit: int = MAX_JSON_BYTES, depth: int = MAX_JSON_DEPTH
) -> Any:
    """The value of a JSON document (the one JSON reader of the project; bounds: module docstring).

    :param blob: the document (UTF-8 bytes or text).
    :param where: the file (and entry) for messages.
    :param allow_nan: accept ``NaN``/``Infinity`` (Python's ``json`` writes them for non-finite floats).
    :param limit: most bytes of the document (at most :data:`MAX_JSON_BYTES`).
    :param depth: deepest nesting allowed (at most :data:`MAX_JSON_DEPTH`; metadata that a model file
        embeds further down is held to :data:`MAX_METADATA_DEPTH`).
    """
    try:
        raw = blob.encode("utf-8") if isinstance(blob, str) else bytes(blob)
    except UnicodeEncodeError as err:  # a str holding lone surrogates
        raise ReqibaFileError(f"{where} is not UTF-8 text ({err.reason} at character {err.start})") from None
    limit = min(limit, MAX_JSON_BYTES)
    if len(raw) > limit:
        raise ReqibaFileError(f"{where} is not valid JSON: it holds {len(raw)} bytes: allowed <= {limit}")
    depth = min(depth, MAX_JSON_DEPTH)
    if json_depth(raw) > depth:
        raise ReqibaFileError(f"{where} is not valid JSON: nested deeper than can be read (allowed <= {depth} levels)")
    try:
        text = raw.decode("utf-8")
        constant = float if allow_nan else _no_constant
        return json.loads(
            text, parse_int=_bounded_int, parse_constant=constant, parse_float=float if allow_nan else _finite_float
        )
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


def json_object(
    blob: bytes | str, where: str, allow_nan: bool = False, limit: int = MAX_JSON_BYTES, depth: int = MAX_JSON_DEPTH
) -> dict[str, Any]:
    """:func:`parse_json` of a document that must hold an object."""
    value = parse_json(blob, where, allow_nan, limit, depth)
    if not isinstance(value, dict):
        raise ReqibaFileError(f"{where} must hold a JSON object, got {type(value).__name__}")
    return value


# ------------------------------------------------------------------------------------------- zip
#: Central directory entry: signature and fixed size (then name, extra field and comment).
_CENTRAL = b"PK\x01\x02"
_CENTRAL_SIZE = 46


def _directory(fh: Any, where: str, max_members: int) -> None:
    """Check the zip's central directory before :mod:`zipfile` parses it: at most
    :data:`MAX_ZIP_DIRECTORY_BYTES` long, at most ``max_members`` entries counted in the directory
    itself (the end record's 16-bit count may lie), no ZIP64 records, names readable.

    The end record is found by ``zipfile._EndRecData``, the very function :class:`zipfile.ZipFile`
    uses, so the directory checked here is the one it then reads.
    """
    # zipfile's private names have no stubs: the end record it will itself use, and the fields of that record
    private: Any = zipfile
    try:
        end = private._EndRecData(fh)
    except OSError:
        end = None
    if not end:
        raise ReqibaFileError(f"{where} is not a zip archive")
    if end[private._ECD_SIGNATURE] == private.stringEndArchive64:
        raise ReqibaFileError(f"{where} has ZIP64 records: allowed a zip without them (what SB3 and numpy write)")
    size, location = int(end[private._ECD_SIZE]), int(end[private._ECD_LOCATION])
    if size > MAX_ZIP_DIRECTORY_BYTES:
        raise ReqibaFileError(f"{where} has a central directory of {size} bytes: allowed <= {MAX_ZIP_DIRECTORY_BYTES}")
    if size > location:
        raise ReqibaFileError(f"{where} is not a readable zip archive (its directory starts before the file)")
    fh.seek(location - size)
    data = fh.read(size)
    at, count = 0, 0
    while at < size:
        count += 1
        if count > max_members:
            raise ReqibaFileError(f"{where} lists more than {max_members} entries: allowed <= {max_members}")
        head = data[at : at + _CENTRAL_SIZE]
        if len(head) != _CENTRAL_SIZE or head[:4] != _CENTRAL:
            raise ReqibaFileError(f"{where} is not a readable zip archive (damaged central directory)")
        (flags,) = struct.unpack_from("<H", head, 8)
        n, m, k = struct.unpack_from("<HHH", head, 28)
        name = data[at + _CENTRAL_SIZE : at + _CENTRAL_SIZE + n]
        try:
            name.decode("utf-8" if flags & 0x800 else "cp437")
        except UnicodeDecodeError:
            raise ReqibaFileError(f"{where} has an entry name that is not UTF-8: {shorten(name)}") from None
        at += _CENTRAL_SIZE + n + m + k
    fh.seek(0)


def open_zip(path: str | os.PathLike[str], what: str, max_members: int) -> zipfile.ZipFile:
    """The zip archive ``path``, its central directory checked first (:func:`_directory`: size, entries
    counted in the directory, names), then refused if two entries have one name (the last would win
    in :mod:`zipfile`, so what a reviewer reads would not be what loads).

    :param path: the file.
    :param what: how messages call it.
    :param max_members: most entries allowed.
    """
    p = Path(path)
    if not os.path.lexists(p):
        raise ReqibaFileError(f"{what} not found: {shown_path(p)}")
    check_regular_file(p, what)
    where = f"{what} {shown_path(p)}"
    try:
        fh = open(p, "rb")
    except OSError as err:
        raise ReqibaFileError(f"{where} cannot be read: {_reason(err)}") from None
    try:
        _directory(fh, where, max_members)
        archive = zipfile.ZipFile(fh)
        names = archive.namelist()
        if len(set(names)) != len(names):
            twice = sorted({n for n in names if names.count(n) > 1})
            archive.close()
            raise ReqibaFileError(f"{where} holds two entries named {shorten(twice[0])}: allowed one per name")
        return archive
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, ValueError, struct.error) as err:
        fh.close()
        if isinstance(err, ReqibaFileError):
            raise
        problem = f"{type(err).__name__}: {cut(str(err), 120)}"
        raise ReqibaFileError(f"{where} is not a readable zip archive ({problem})") from None
    except BaseException:
        fh.close()
        raise


def read_member(
    archive: zipfile.ZipFile,
    name: str,
    limit: int,
    where: str,
    head: tuple[int, Callable[[bytes], None]] | None = None,
) -> bytes:
    """The bytes of the entry ``name``: at most ``limit`` (decompressed), checked against its CRC.

    The entry is read in chunks into one growing buffer that becomes the result without a copy, so an
    entry of n bytes peaks at about n bytes.

    :param archive: the zip.
    :param name: the entry.
    :param limit: most bytes allowed once decompressed (counted as read, not as declared).
    :param where: the file, for messages.
    :param head: ``(n, check)``: ``check(first n bytes)`` runs before the rest is read (e.g. the
        length of a safetensors header), so a crafted entry is refused before it is held in memory.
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
    out = io.BytesIO()
    try:
        with archive.open(info) as fh:
            if head is not None:
                first = fh.read(head[0])
                head[1](first)
                out.write(first)
            while out.tell() <= limit:
                chunk = fh.read(min(_CHUNK, limit + 1 - out.tell()))
                if not chunk:
                    break
                out.write(chunk)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, RuntimeError, NotImplementedError, ValueError) as err:
        if isinstance(err, ReqibaFileError):
            raise
        problem = cut(str(err), 120)
        raise ReqibaFileError(f"{where}: entry {name!r} is damaged ({type(err).__name__}: {problem})") from None
    if out.tell() > limit:
        raise ReqibaFileError(f"{where}: entry {name!r} holds more than {limit} bytes: allowed <= {limit}")
    return out.getvalue()


def safetensors_head(where: str) -> tuple[int, Callable[[bytes], None]]:
    """The ``head`` argument of :func:`read_member` for a safetensors entry: its header length checked
    against :data:`MAX_SAFETENSORS_HEADER_BYTES` before the entry is read whole.

    :param where: the entry, for messages.
    """

    def check(first: bytes) -> None:
        if len(first) == 8:
            _header_length(first, where)

    return 8, check


def _header_length(blob: bytes, where: str) -> int:
    (n,) = struct.unpack_from("<Q", blob)
    if n > MAX_SAFETENSORS_HEADER_BYTES:
        raise ReqibaFileError(
            f"{where} has a safetensors header of {n} bytes: allowed <= {MAX_SAFETENSORS_HEADER_BYTES}"
        )
    return int(n)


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
    n = _header_length(blob, where)
    if n > len(blob) - 8:
        raise ReqibaFileError(f"{where} is truncated or not a safetensors file (header of {n} bytes)")
    header = json_object(blob[8 : 8 + n], f"{where} (safetensors header)")
    metadata = header.pop("__metadata__", None) or {}
    if not isinstance(metadata, dict) or not all(isinstance(v, str) for v in metadata.values()):
        raise ReqibaFileError(f"{where}: safetensors metadata must map names to strings")
    data_len, entries, spans = len(blob) - 8 - n, {}, []
    for name, entry in header.items():
        ok = isinstance(entry, dict) and entry.get("dtype") in SAFETENSORS_DTYPES
        shape, offsets = (entry.get("shape"), entry.get("data_offsets")) if ok else (None, None)
        if not (ok and _ints(shape) and _ints(offsets) and len(offsets) == 2 and offsets[0] <= offsets[1] <= data_len):
            raise ReqibaFileError(f"{where} is truncated or not a safetensors file (tensor {shorten(name)})")
        if offsets[1] - offsets[0] != math.prod(shape) * SAFETENSORS_DTYPES[entry["dtype"]]:
            raise ReqibaFileError(f"{where}: tensor {shorten(name)} has {offsets[1] - offsets[0]} bytes for its shape")
        entries[name] = (entry["dtype"], tuple(shape))
        spans.append((offsets[0], offsets[1], name))
    spans.sort()
    end = 0
    for first, last, name in spans:  # safetensors' own rule: the tensors tile the data, no gap, no overlap
        if first != end:
            problem = "overlaps the previous tensor" if first < end else "leaves a gap before it"
            raise ReqibaFileError(f"{where}: tensor {shorten(name)} {problem}: allowed tensors that tile the data")
        end = last
    if end != data_len:
        raise ReqibaFileError(
            f"{where}: {data_len - end} bytes follow the last tensor: allowed tensors that tile the data"
        )
    return entries, metadata


def _ints(value: Any) -> TypeGuard[list[int]]:
    """A list of integers >= 0."""
    return isinstance(value, list) and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in value)


# ------------------------------------------------------------------------------------------- csv
def read_csv(
    path: str | os.PathLike[str],
    what: str,
    required: Iterable[str] = (),
    numeric: Iterable[str] = (),
    limit: int = MAX_CSV_BYTES,
) -> list[dict[str, Any]]:
    """The rows of a CSV file with a header line, as ``{column: text}`` with the ``numeric`` columns as floats.

    :param path: the file.
    :param what: how messages call it, e.g. ``"episodes file"``.
    :param required: columns every row must have.
    :param numeric: columns read as numbers (an empty or non-numeric cell is an error naming its line).
    :param limit: most bytes of the file.
    :raises ReqibaFileError: one line naming the file (and the line and column).
    """
    where = f"{what} {shown_path(path)}"
    blob = read_bytes(path, limit, what)
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ReqibaFileError(f"{where} is not UTF-8 text ({err.reason} at byte {err.start})") from None
    required, numeric = list(required), list(numeric)
    reader = csv.reader(io.StringIO(text, newline=""))
    rows: list[dict[str, Any]] = []
    try:
        header = next(reader, None)
        if header is None:
            raise ReqibaFileError(f"{where} is empty: expected a header line and rows")
        missing = [c for c in (*required, *numeric) if c not in header]
        if missing:
            raise ReqibaFileError(f"{where} lacks the column(s) {shorten(missing)}: found {shorten(header)}")
        for fields in reader:
            line = reader.line_num
            if not fields:
                continue
            if len(fields) != len(header):
                raise ReqibaFileError(f"{where}: line {line} has {len(fields)} fields, the header {len(header)}")
            if max(map(len, fields)) > MAX_CSV_FIELD_CHARS:
                raise ReqibaFileError(f"{where}: line {line} has a field over {MAX_CSV_FIELD_CHARS} characters")
            row: dict[str, Any] = dict(zip(header, fields, strict=True))
            for column in numeric:
                try:
                    row[column] = float(row[column])
                except ValueError:
                    raise ReqibaFileError(
                        f"{where}: line {line}: {column}={shorten(row[column], 60)} is not a number"
                    ) from None
            rows.append(row)
    except csv.Error as err:
        raise ReqibaFileError(f"{where}: line {reader.line_num} is not valid CSV ({cut(str(err), 100)})") from None
    return rows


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
    except Exception as err:  # NumPy parses the header with ast/tokenize: any of their errors (TokenError, ...)
        raise ReqibaFileError(f"{where} is not a plain .npy array ({shorten(str(err))})") from None
    if dtype.hasobject:
        raise ReqibaFileError(f"{where} is not a file of plain arrays (pickled data is never loaded): it holds objects")
    if len(shape) > _MAX_NDIM or not all(isinstance(d, int) and d >= 0 for d in shape):
        raise ReqibaFileError(
            f"{where} has the shape {shorten(shape, 60)}: allowed at most {_MAX_NDIM} dimensions, each >= 0"
        )
    count, offset = math.prod(shape), fh.tell()
    if (len(blob) - offset) != count * dtype.itemsize:
        raise ReqibaFileError(f"{where} has {len(blob) - offset} bytes of data for its shape {shorten(shape)}")
    array = np.frombuffer(blob, dtype=dtype, count=count, offset=offset)
    return array.reshape(shape, order="F" if fortran else "C")
