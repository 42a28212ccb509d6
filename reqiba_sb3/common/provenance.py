"""Provenance of a results file (ours): which package version and commit wrote it, and a hash of the
settings that determine its numbers.

Every results file the code writes carries it: a CSV as its last :data:`PROVENANCE_COLUMNS` (the same
value on every row, so ``csv.DictReader`` and pandas read the file as before), a JSON record as its
``provenance`` field, a Markdown table as a last line (:func:`provenance_line`). Beside them a
``provenance.json`` (:func:`write_provenance_record`) keeps the settings themselves, the columns of
every file written and the hash, so that a test can recompute the hash of the committed settings with
today's code and compare the columns with those the code writes today (tests/test_results_provenance.py).

The settings hash covers settings and behaviour, not module paths: the JSON of the settings (sorted
keys) with a ``behaviour`` mapping each writer supplies (e.g. the summary rule: its statistic names,
bootstrap replicates, level and generator seed; a results format number bumped when the numbers a
writer computes change). A pure refactor leaves it unchanged; a changed default or rule changes it.
"""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
from collections.abc import Mapping, Sequence
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

from reqiba_sb3.common.files import write_text_atomic

#: Columns every results CSV ends with.
PROVENANCE_COLUMNS: tuple[str, ...] = ("package_version", "commit", "settings_hash")
#: Name of the record beside the files of one run.
RECORD_NAME = "provenance.json"
#: Format of :func:`provenance_record` (bumped when its fields change).
RECORD_FORMAT = "reqiba-sb3 results provenance 1"

_ROOT = Path(__file__).resolve().parents[2]


def package_version() -> str:
    """The installed reqiba-sb3 version (``unknown`` when the package is not installed)."""
    try:
        return metadata.version("reqiba-sb3")
    except metadata.PackageNotFoundError:
        return "unknown"


@cache
def code_commit() -> str:
    """The git commit of the source tree, with ``+changes`` when the code (the package and
    pyproject.toml) differs from it; results files being written are not code (``unknown`` outside a git
    checkout). Cached: one process writes from one tree."""

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", *args], cwd=_ROOT, capture_output=True, text=True, timeout=30, check=True)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip()

    commit = git("rev-parse", "HEAD")
    if not commit:
        return "unknown"
    dirty = git("status", "--porcelain", "--untracked-files=no", "--", "reqiba_sb3", "pyproject.toml")
    return commit + ("+changes" if dirty else "")


def _plain(value: Any) -> Any:
    """JSON-ready copy: tuples as lists, non-finite floats as strings (so the hash is defined)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    return value


def settings_hash(settings: Mapping[str, Any], behaviour: Mapping[str, Any]) -> str:
    """First 12 hex digits of the SHA-256 of ``{"settings": ..., "behaviour": ...}`` as sorted JSON.

    :param settings: what the run was given (scenario fields, seeds, schemes, budgets), JSON values.
    :param behaviour: what the code does with them (rule names, constants, a results format number).
    """
    text = json.dumps({"settings": _plain(settings), "behaviour": _plain(behaviour)}, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def provenance_fields(settings: Mapping[str, Any], behaviour: Mapping[str, Any]) -> dict[str, str]:
    """The :data:`PROVENANCE_COLUMNS` values of a run."""
    return {
        "package_version": package_version(),
        "commit": code_commit(),
        "settings_hash": settings_hash(settings, behaviour),
    }


def with_provenance(rows: Sequence[Mapping[str, Any]], fields: Mapping[str, str]) -> list[dict[str, Any]]:
    """Copies of CSV rows with the provenance columns appended."""
    return [{**r, **fields} for r in rows]


def provenance_line(fields: Mapping[str, str]) -> str:
    """The last line of a Markdown results file."""
    return (
        f"Provenance: reqiba-sb3 {fields['package_version']}, commit {fields['commit']}, "
        f"settings hash {fields['settings_hash']}."
    )


def provenance_record(
    kind: str,
    settings: Mapping[str, Any],
    behaviour: Mapping[str, Any],
    files: Mapping[str, Sequence[str]],
    inputs: Sequence[str | Path] = (),
) -> dict[str, Any]:
    """The ``provenance.json`` of one run: :func:`provenance_fields`, the kind of writer, the settings and
    behaviour hashed, the columns of every file written (Markdown and JSON files: an empty list) and, for
    tables rebuilt from committed per-episode files, the SHA-256 of each input (its name, relative to the
    record's directory, as given).
    """
    out = {
        "format": RECORD_FORMAT,
        "kind": kind,
        **provenance_fields(settings, behaviour),
        "settings": _plain(settings),
        "behaviour": _plain(behaviour),
        "files": {name: list(cols) for name, cols in files.items()},
    }
    if inputs:
        out["inputs"] = {Path(p).name: file_sha256(p) for p in inputs}
    return out


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_provenance_record(out_dir: str | Path, record: Mapping[str, Any], stem: str | None = None) -> Path:
    """Write ``record`` to ``<out_dir>/provenance.json`` (or ``<stem>.provenance.json``, when several runs
    share the folder), atomically."""
    name = RECORD_NAME if stem is None else f"{stem}.{RECORD_NAME}"
    return write_text_atomic(Path(out_dir) / name, json.dumps(record, indent=1, sort_keys=True) + "\n")
