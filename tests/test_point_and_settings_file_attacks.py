"""Crafted sweep point files and settings files: one ReqibaFileError line each, bounded before anything is built."""

from __future__ import annotations

import json
import resource
from pathlib import Path

import pytest

import reqiba_sb3.experiments.sweep.store as store_module
from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.common.yaml_loader import MAX_EXPANDED_NODES, read_mapping_file, safe_load, scalar
from reqiba_sb3.experiments import DamagedPointError, PointStore, SweepSettings, plan_points

SETTINGS = SweepSettings(base=ReqibaConfig(episode_steps=6, n_interferers=10), preset="fast", episodes=4)


def damaged(tmp_path: Path, text: str, match: str) -> str:
    store = PointStore(tmp_path)
    spec = plan_points(SETTINGS.base, SETTINGS)[0]
    path = store.path(spec)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.replace("SPEC", json.dumps(spec.identity())))
    with pytest.raises(DamagedPointError, match=match) as err:
        store.load(spec)
    message = str(err.value)
    assert isinstance(err.value, ReqibaFileError) and str(path) in message and len(message) < 600, message
    return message


def test_point_file_attacks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    deep = r"unreadable \(it is not valid JSON: nested deeper than can be read \(allowed <= 64 levels\)\)"
    damaged(tmp_path, "[" * 200_000, deep)
    big = '{"spec": SPEC, "seconds": 1' + "0" * 400 + ', "files": [], "records": []}'
    damaged(tmp_path, big, r"does not fit in 64 bits")
    nan = '{"spec": SPEC, "seconds": NaN, "files": [], "records": []}'
    damaged(tmp_path, nan, r"seconds=nan is not a finite number")
    for outside in ("../../etc/passwd", "/etc/passwd", "x" * 5000):
        text = '{"spec": SPEC, "seconds": 1.0, "files": [' + json.dumps(outside) + '], "records": []}'
        damaged(tmp_path, text, r"files must be a list of relative paths inside the output directory")
    record = {"scheme": "x" * 10**5}
    text = '{"spec": SPEC, "seconds": 1.0, "files": [], "records": [' + json.dumps(record) + "]}"
    damaged(tmp_path, text, r"record 0: fields \['scheme'\] differ")
    monkeypatch.setattr(store_module, "MAX_POINT_BYTES", 100)
    damaged(tmp_path, '{"spec": SPEC, "padding": "' + " " * 200 + '"}', r"is larger than 100 bytes")


def billion_laughs(levels: int = 10) -> str:
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def test_a_billion_laughs_file_is_refused_before_it_expands(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.yml"
    bomb.write_text(billion_laughs())
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ReqibaFileError, match=rf"aliases expand to more than {MAX_EXPANDED_NODES} values") as err:
        read_mapping_file(bomb, "settings file")
    assert len(str(err.value)) < 300 and str(bomb) in str(err.value)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 50_000  # KiB: nothing expanded
    # small documents with aliases still load; a CLI value that is a bomb stays the text it is
    assert safe_load("a: &x [1, 2]\nb: *x") == {"a": [1, 2], "b": [1, 2]}
    assert scalar(billion_laughs(8)) == billion_laughs(8)


@pytest.mark.parametrize(
    ("name", "text", "match"),
    [
        ("self.yml", "a: &a [*a]\n", r"refers to itself through an alias"),
        ("deep.yml", "[" * 100_000, r"nested deeper than can be read|not valid YAML"),
        ("deep.json", "[" * 200_000, r"nested deeper than can be read"),
        ("int.json", '{"seed": 1' + "0" * 400 + "}", r"does not fit in 64 bits"),
        ("list.yml", "- a\n- b\n", r"must hold a mapping"),
        ("binary.yml", "\udcff", r"not UTF-8 text"),
    ],
)
def test_settings_file_attacks(tmp_path: Path, name: str, text: str, match: str) -> None:
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    with pytest.raises(ReqibaFileError, match=match) as err:
        read_mapping_file(path, "settings file")
    assert str(path) in str(err.value) and len(str(err.value)) < 400


def test_settings_files_are_read_within_a_limit(tmp_path: Path) -> None:
    path = tmp_path / "huge.yml"
    path.write_text("a: 1\n" + "#" * (2**20 + 10))
    with pytest.raises(ReqibaFileError, match=r"is larger than 1048576 bytes"):
        read_mapping_file(path, "settings file")
    with pytest.raises(ReqibaFileError, match=r"settings file .*missing.yml does not exist"):
        read_mapping_file(tmp_path / "missing.yml", "settings file")
