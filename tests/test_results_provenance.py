"""No stale results: every committed results table under docs/results/ carries the provenance the code
writes today (package version, commit, settings hash), its columns are those the code writes today, and its
settings hash is today's hash of its recorded settings and of today's behaviour (the summary rule, the
columns, the format numbers). Tables made by older code are listed in :data:`AWAITING` with the run that
will replace them; the list can only shrink (an entry whose file is gone or carries provenance fails).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import pytest

from reqiba_sb3.common.provenance import PROVENANCE_COLUMNS, file_sha256, settings_hash
from reqiba_sb3.evaluation.runner import EPISODE_FILE_COLUMNS, EVALUATION_BEHAVIOUR, SUMMARY_FILE_COLUMNS
from reqiba_sb3.experiments.lookahead_report import REPORT_BEHAVIOUR, TABLE_COLUMNS
from reqiba_sb3.experiments.sweep.runner import PER_SEED_FILE_COLUMNS, SWEEP_BEHAVIOUR, SWEEP_FILE_COLUMNS

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"

#: Per kind of writer: today's behaviour and the columns of each file it writes (by name pattern).
WRITERS: dict[str, tuple[dict[str, Any], dict[str, tuple[str, ...]]]] = {
    "evaluate": (EVALUATION_BEHAVIOUR, {"summary.csv": SUMMARY_FILE_COLUMNS, "episodes.csv": EPISODE_FILE_COLUMNS}),
    "lookahead_report": (REPORT_BEHAVIOUR, {"table.csv": (*TABLE_COLUMNS, *PROVENANCE_COLUMNS)}),
    "sweep": (SWEEP_BEHAVIOUR, {"_per_seed.csv": PER_SEED_FILE_COLUMNS, ".csv": SWEEP_FILE_COLUMNS}),
}

_SWEEPS = "scripts/seed_sweeps.sh (stage {stage}), then the sweep's CSV, Markdown and plots copied here"
#: Committed tables of older code (no provenance, old columns), each with the run that replaces it.
AWAITING: dict[str, str] = {
    "height.csv": _SWEEPS.format(stage="height"),
    "height_vs_prior_supervised.csv": _SWEEPS.format(stage="height") + " (--reference prior_supervised)",
    "bs_density.csv": _SWEEPS.format(stage="others"),
    "building_density.csv": _SWEEPS.format(stage="others"),
    "beamwidth.csv": _SWEEPS.format(stage="others"),
    "handover_penalty.csv": _SWEEPS.format(stage="others"),
    "turn_probability.csv": _SWEEPS.format(stage="others"),
    "fleet/quality.csv": "scripts/fleet_quality.py, once it writes the provenance columns (it writes none yet)",
    "fleet/fleet_size.csv": "scripts/fleet_sweep.py, once the fleet sweep writes the provenance columns (none yet)",
    "sinr_cdf_sweeps/fading/height.csv": "the fading height sweep of docs/reproduction/appendix.md (Commands)",
    "sinr_cdf_sweeps/no_fading/height.csv": "the no-fading height sweep of docs/reproduction/appendix.md (Commands)",
}


def _records() -> list[Path]:
    return sorted([*RESULTS.rglob("provenance.json"), *RESULTS.rglob("*.provenance.json")])


def _header(path: Path) -> list[str]:
    with path.open(newline="") as f:
        return next(csv.reader(f))


def _expected_columns(kind: str, name: str) -> tuple[str, ...]:
    for suffix, columns in WRITERS[kind][1].items():
        if name.endswith(suffix):
            return columns
    raise AssertionError(f"a {kind} record lists {name}, a file its writer does not write")


@pytest.mark.parametrize("record_path", _records(), ids=lambda p: p.relative_to(RESULTS).as_posix())
def test_committed_results_match_what_the_code_writes(record_path: Path) -> None:
    record = json.loads(record_path.read_text())
    where = record_path.relative_to(RESULTS).as_posix()
    assert record["kind"] in WRITERS, f"{where}: unknown writer {record['kind']!r}"
    behaviour, _ = WRITERS[record["kind"]]
    # the rule and the columns the numbers were made with are today's ...
    assert record["behaviour"] == json.loads(json.dumps(behaviour)), (
        f"{where}: made by another summary rule or table format than today's: regenerate it"
    )
    # ... and the hash is today's hash of the recorded settings
    digest = settings_hash(record["settings"], behaviour)
    assert record["settings_hash"] == digest, f"{where}: settings hash {record['settings_hash']} != today's {digest}"
    for name, columns in record["files"].items():
        path = record_path.parent / name
        assert path.is_file(), f"{where} lists {name}, which is not committed"
        if name.endswith(".csv"):
            assert tuple(columns) == _expected_columns(record["kind"], name), f"{where}: {name}'s recorded columns"
            assert tuple(_header(path)) == tuple(columns), f"{name}: its columns are not those the code writes today"
            with path.open(newline="") as f:
                hashes = {row["settings_hash"] for row in csv.DictReader(f)}
            assert hashes == {digest}, f"{name}: rows of another run ({sorted(hashes)})"
        elif name.endswith(".md"):
            assert f"settings hash {digest}." in path.read_text(), f"{name}: no provenance line of this run"
    for name, sha in record.get("inputs", {}).items():
        assert file_sha256(record_path.parent / name) == sha, f"{where}: its input {name} changed since"


def test_every_committed_results_csv_has_provenance_or_awaits_a_named_run() -> None:
    covered = set()
    for record_path in _records():
        files = json.loads(record_path.read_text())
        covered |= {(record_path.parent / n).resolve() for n in [*files["files"], *files.get("inputs", {})]}
    uncovered = sorted(p.relative_to(RESULTS).as_posix() for p in RESULTS.rglob("*.csv") if p.resolve() not in covered)
    assert uncovered == sorted(AWAITING), (
        "results CSVs without provenance that AWAITING does not list, or listed ones that have it now: "
        f"{sorted(set(uncovered) ^ set(AWAITING))}"
    )


def test_a_changed_rule_or_setting_changes_the_hash() -> None:
    settings = {"config": {"uav_height_m": 100.0}, "seeds": {"first": 0, "last": 9, "count": 10}}
    base = settings_hash(settings, EVALUATION_BEHAVIOUR)
    assert settings_hash(json.loads(json.dumps(settings)), EVALUATION_BEHAVIOUR) == base  # JSON round trip
    other_rule = {**EVALUATION_BEHAVIOUR, "summary": {**EVALUATION_BEHAVIOUR["summary"], "resamples": 1000}}
    assert settings_hash(settings, other_rule) != base
    assert settings_hash({**settings, "config": {"uav_height_m": 50.0}}, EVALUATION_BEHAVIOUR) != base
