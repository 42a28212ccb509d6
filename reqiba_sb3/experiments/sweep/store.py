"""The point files of a sweep (:class:`PointStore`): each finished point is one JSON file under
``<out_dir>/points/<config>/<kind>..._<hash>.json``, written atomically after the files it produced,
so a rerun loads finished points instead of redoing them.

A point file that cannot be trusted (unreadable, over :data:`MAX_POINT_BYTES`, not JSON or nested
deeper than can be read, integers beyond 64 bits, not the point it is named after, records missing,
of the wrong count or malformed, or a file it lists gone) raises :class:`DamagedPointError` naming
the file and the problem (values cut by :func:`~reqiba_sb3.common.errors.shorten`);
:func:`~reqiba_sb3.experiments.sweep.runner.run_sweeps` reports it in one line and recomputes the point.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from reqiba_sb3.common.errors import ReqibaFileError, shorten
from reqiba_sb3.common.file_reading import parse_json, read_bytes
from reqiba_sb3.common.files import refuse_symlinks, write_bytes_atomic, write_text_atomic
from reqiba_sb3.experiments.sweep.definitions import PROTOCOLS
from reqiba_sb3.experiments.sweep.points import POINT_RECORD_FIELDS, PointOutput, PointSpec

#: Largest point file read (bytes; ours: a point of 100 held-out episodes x 20 schemes is ~1 MB).
MAX_POINT_BYTES = 64 * 2**20

_INT_FIELDS = ("episode",)
_TEXT_FIELDS = ("scheme", "protocol", "candidate_rule")


class DamagedPointError(ReqibaFileError):
    """A point file exists but cannot be used (the message names the file and the problem)."""


class PointStore:
    """Point files under ``<out_dir>/points``; a point is finished when its file exists and is sound.

    :param out_dir: the sweep output directory.
    """

    def __init__(self, out_dir: str | os.PathLike[str]) -> None:
        self.out_dir = Path(out_dir)

    def path(self, spec: PointSpec) -> Path:
        """The point's result file."""
        return self.out_dir / "points" / spec.group / f"{spec.stem}.json"

    def load(self, spec: PointSpec) -> PointOutput | None:
        """The finished point, or None if it has no file yet.

        :raises DamagedPointError: if the file exists but is damaged (see the module docstring).
        """
        path = self.path(spec)
        if not path.is_file():
            return None
        try:
            blob = read_bytes(path, MAX_POINT_BYTES, "point file")
        except ReqibaFileError as err:
            raise DamagedPointError(str(err)) from None
        try:
            data = parse_json(blob, "it", allow_nan=True)
        except ReqibaFileError as err:
            raise DamagedPointError(f"point file {path} is unreadable ({err})") from None
        problem = _problem(spec, data, self.out_dir)
        if problem:
            raise DamagedPointError(f"point file {path} is damaged: {problem}")
        return PointOutput(spec, data["records"], {}, float(data["seconds"]))

    def state(self, spec: PointSpec) -> tuple[str, str]:
        """``("finished", "")``, ``("to run", "")`` or ``("to run", <why the file is damaged>)``."""
        try:
            return ("finished", "") if self.load(spec) is not None else ("to run", "")
        except DamagedPointError as err:
            return "to run", str(err)

    def save(self, output: PointOutput) -> Path:
        """Write the point's files, then its result file (each atomically; the result file last, so a
        point counts as finished only once everything it produced is in place)."""
        for rel, blob in output.files.items():
            target = refuse_symlinks(self.out_dir, self.out_dir / rel)
            write_bytes_atomic(target, blob)
        refuse_symlinks(self.out_dir, self.path(output.spec))
        records = ",\n".join("  " + json.dumps(r) for r in output.records)
        text = (
            f'{{\n "spec": {json.dumps(output.spec.identity())},\n "seconds": {output.seconds!r},\n'
            f' "files": {json.dumps(sorted(output.files))},\n "records": [\n{records}\n ]\n}}\n'
        )
        return write_text_atomic(self.path(output.spec), text)


def _problem(spec: PointSpec, data: Any, out_dir: Path) -> str:
    """What is wrong with a point file's content ("" if nothing)."""
    if not isinstance(data, dict):
        return f"expected a JSON object, got {type(data).__name__}"
    missing = sorted({"spec", "seconds", "files", "records"} - set(data))
    if missing:
        return f"missing key(s) {missing}"
    if data["spec"] != spec.identity():
        return "it does not hold the point it is named after (another point, or edited)"
    if not _is_number(data["seconds"]) or not math.isfinite(data["seconds"]):
        return f"seconds={shorten(data['seconds'])} is not a finite number"
    files, records = data["files"], data["records"]
    if not isinstance(files, list) or not all(_is_inside(f) for f in files):
        return "files must be a list of relative paths inside the output directory"
    gone = [f for f in files if not (out_dir / f).is_file()]
    if gone:
        return f"{len(gone)} file(s) it produced are missing, e.g. {gone[0]}"
    if not isinstance(records, list):
        return f"records must be a list, got {type(records).__name__}"
    for i, r in enumerate(records):
        bad = _record_problem(r)
        if bad:
            return f"record {i}: {bad}"
    counts = {p: sum(r["protocol"] == p for r in records) for p in PROTOCOLS}
    expected = spec.expected_records()
    if counts != expected:
        return f"it holds {counts} records per protocol, expected {expected}"
    return ""


def _record_problem(record: Any) -> str:
    if not isinstance(record, Mapping):
        return f"expected an object, got {type(record).__name__}"
    if set(record) != set(POINT_RECORD_FIELDS):
        return f"fields {shorten(sorted(record))} differ from {list(POINT_RECORD_FIELDS)}"
    if record["protocol"] not in PROTOCOLS:
        return f"protocol={shorten(record['protocol'])} is not one of {list(PROTOCOLS)}"
    for key in POINT_RECORD_FIELDS:
        value = record[key]
        if key in _TEXT_FIELDS:
            ok = isinstance(value, str)
        elif key == "train_seed":
            ok = value is None or (isinstance(value, int) and not isinstance(value, bool))
        elif key in _INT_FIELDS:
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            ok = _is_number(value)
        if not ok:
            return f"{key}={shorten(value)} has the wrong type"
    return ""


def _is_inside(path: Any) -> bool:
    """A path a point file may list: relative, without ``..``, of a length the file system takes."""
    return (
        isinstance(path, str)
        and 0 < len(path) <= 1024
        and not Path(path).is_absolute()
        and ".." not in Path(path).parts
    )


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
