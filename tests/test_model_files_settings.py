"""Crafted reqiba.json: every bad setting is one line naming the file, refused before anything large is built."""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from model_file_crafting import CFG, info_of, rewrite, trained_model

from reqiba_sb3 import DoubleDQN
from reqiba_sb3.common.errors import ReqibaFileError
from reqiba_sb3.model_files import INFO_ENTRY, load_model, save_model
from reqiba_sb3.policies import default_weights_path


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[DoubleDQN, Path]:
    model = trained_model(episodes=2)
    return model, save_model(model, tmp_path_factory.mktemp("settings") / "m.zip")


def algo(**changes: Any) -> Callable[[dict[str, Any]], None]:
    return lambda info: info["algorithm"]["kwargs"].update(changes)


def policy(**changes: Any) -> Callable[[dict[str, Any]], None]:
    return lambda info: info["policy"]["kwargs"].update(changes)


def extractor(**changes: Any) -> Callable[[dict[str, Any]], None]:
    return lambda info: info["policy"]["kwargs"]["features_extractor_kwargs"].update(changes)


def ipnn_record(**changes: Any) -> Callable[[dict[str, Any]], None]:
    return lambda info: info["policy"]["kwargs"]["features_extractor_kwargs"]["saved_ipnn"]["architecture"].update(
        changes
    )


def one_line(path: Path, match: str) -> str:
    with pytest.raises(ReqibaFileError, match=match) as err:
        load_model(path)
    text = str(err.value)
    assert str(path) in text and "\n" not in text and len(text) < 800, text
    return text


CASES: dict[str, tuple[Callable[[dict[str, Any]], None], str]] = {
    "seed abc": (algo(seed="abc"), r"algorithm seed='abc' is invalid"),
    "device": (algo(device="cuda:7"), r"unknown algorithm keyword\(s\) \['device'\]"),
    "n_envs": (algo(n_envs=0), r"unknown algorithm keyword\(s\) \['n_envs'\]"),
    "gamma": (algo(gamma=5), r"algorithm settings: hyperparameter gamma=5 is invalid"),
    "train_freq": (algo(train_freq=[1, "fortnight"]), r"hyperparameter train_freq=\[1, 'fortnight'\] is invalid"),
    "buffer kwargs": (algo(replay_buffer_kwargs="junk"), r"replay_buffer_kwargs='junk' is invalid"),
    "buffer kwargs keys": (algo(replay_buffer_kwargs={"evil": 1}), r"the settings do not build a model: .*evil"),
    "huge buffer": (algo(buffer_size=10**12), r"the settings do not build a model: .*budget"),
    "policy class": (lambda i: i["policy"].update({"class": "MlpPolicy"}), r"policy=.* is invalid: expected"),
    "algorithm class": (lambda i: i["algorithm"].update({"class": "PPO"}), r"algorithm=.* is invalid: expected"),
    "unknown policy key": (policy(evil=1), r"unknown policy keyword\(s\) \['evil'\]"),
    "unknown extractor key": (extractor(evil=1), r"unknown features extractor keyword\(s\) \['evil'\]"),
    "class not allowed": (policy(activation_fn={"class": "system"}), r"activation_fn=\{'class': 'system'\} is not"),
    "class of another kind": (policy(activation_fn={"class": "ReqibaExtractor"}), r"is not allowed: a class"),
    "class elsewhere": (algo(learning_rate={"class": "ReLU"}), r"learning_rate=\{'class': 'ReLU'\} is not allowed"),
    "class not a name": (policy(activation_fn={"class": [1]}), r"activation_fn=\{'class': \[1\]\} is not allowed"),
    "net_arch type": (policy(net_arch=["wide"]), r"policy_kwargs net_arch=\['wide'\] is invalid"),
    "interference": (extractor(interference="psychic"), r"reqiba.json: interference='psychic' is invalid"),
    "top interference": (lambda i: i.update(interference="psychic"), r"interference='psychic' is invalid"),
    "saved_ipnn junk": (extractor(saved_ipnn="x"), r"saved_ipnn='x' is invalid"),
    "ipnn features": (ipnn_record(features="telepathy"), r"features='telepathy' is invalid"),
    "config type": (lambda i: i.update(config=[1]), r"config=\[1\] is invalid"),
    "config value": (lambda i: i["config"].update(uav_height_m="high"), r"stored scenario is invalid: uav_height_m"),
    "config key": (lambda i: i["config"].update(evil=1), r"stored scenario is invalid: .*evil"),
    "format": (lambda i: i.update(format="other"), r"format='other' format_version=2"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_bad_settings_are_one_line(saved, tmp_path: Path, name: str) -> None:
    edit, match = CASES[name]
    one_line(rewrite(saved[1], tmp_path / "bad.zip", info=edit), match)


def raw_info(path: Path, out: Path, text: str | bytes) -> Path:
    return rewrite(path, out, entries={INFO_ENTRY: text if isinstance(text, bytes) else text.encode()})


def test_json_that_python_cannot_read_is_one_line(saved, tmp_path: Path) -> None:
    _, path = saved
    one_line(raw_info(path, tmp_path / "deep.zip", "[" * 200_000 + "]" * 200_000), r"nested deeper than can be read")
    text = json.dumps(info_of(path)).replace('"uav_height_m": 50.0', '"uav_height_m": 1' + "0" * 400)
    one_line(raw_info(path, tmp_path / "big_int.zip", text), r"integer '10000.* does not fit in 64 bits")
    one_line(raw_info(path, tmp_path / "nan.zip", "[NaN"), r"not valid JSON")
    one_line(raw_info(path, tmp_path / "list.zip", "[1, 2]"), r"reqiba.json must hold a JSON object, got list")
    one_line(raw_info(path, tmp_path / "bin.zip", b"\xff\xfe{}"), r"reqiba.json is not UTF-8 text")


def test_huge_networks_are_refused_before_they_are_built(saved, tmp_path: Path) -> None:
    """Each would allocate gigabytes; the size is estimated from the JSON and refused first."""
    _, path = saved
    before = "refused before building them"  # by the memory budget, or by the file's tensors
    one_line(rewrite(path, tmp_path / "wide.zip", info=policy(net_arch=[16000, 16000])), before)
    one_line(rewrite(path, tmp_path / "streams.zip", info=policy(stream_arch=[50000])), before)
    one_line(rewrite(path, tmp_path / "ipnn.zip", info=ipnn_record(hidden_sizes=[12000, 12000])), before)
    # a scenario whose observation spaces alone would take gigabytes: refused by the config's bounds
    huge = {"n_candidates": 20000, "n_interferers": 20000}
    one_line(rewrite(path, tmp_path / "space.zip", info=lambda i: i["config"].update(huge)), r"stored scenario")


def test_a_path_named_in_the_file_is_never_opened(saved, tmp_path: Path) -> None:
    """The error says nothing of the path (exists or not, its size), and a valid file there is not used."""
    _, path = saved
    weights = tmp_path / "valid.safetensors"
    shutil.copyfile(default_weights_path(), weights)
    texts = set()
    for named in ("/etc/passwd", "/nonexistent/x", "../../../../etc/shadow", str(weights)):
        crafted = rewrite(path, tmp_path / "named.zip", info=lambda i, n=named: i["config"].update(ipnn_weights=n))
        texts.add(
            one_line(crafted, r"config.ipnn_weights=.* names a file the model does not embed").replace(named, "X")
        )
    assert len(texts) == 1, texts
    # the extractor's own ipnn_weights / config are replaced by the scenario's, never read
    crafted = rewrite(
        path,
        tmp_path / "extractor.zip",
        info=extractor(ipnn_weights="/etc/passwd", config={**CFG.to_dict(), "ipnn_weights": "/etc/passwd"}),
    )
    kwargs = load_model(crafted).policy_kwargs["features_extractor_kwargs"]
    assert kwargs["ipnn_weights"] is None and kwargs["config"] == CFG.to_dict()


def test_embedded_files_are_bounded_and_checked(tmp_path: Path) -> None:
    weights = tmp_path / "w.safetensors"
    shutil.copyfile(default_weights_path(), weights)
    model = trained_model(CFG.replace(ipnn_weights=str(weights)), episodes=1)
    path = save_model(model, tmp_path / "w.zip")
    record = info_of(path)["embedded_files"][0]
    entry = f"reqiba/ipnn_weights/{record['sha256']}.safetensors"
    many = [dict(record, sha256=hashlib.sha256(str(i).encode()).hexdigest()) for i in range(5000)]
    one_line(rewrite(path, tmp_path / "many.zip", info=lambda i: i.update(embedded_files=many)), r"at most 1")
    one_line(rewrite(path, tmp_path / "bad.zip", entries={entry: b"xx"}), r"does not match its sha256")
    junk = b"junk"
    junk_record = dict(record, sha256=hashlib.sha256(junk).hexdigest())
    crafted = rewrite(
        path,
        tmp_path / "junk.zip",
        info=lambda i: i.update(embedded_files=[junk_record]),
        entries={f"reqiba/ipnn_weights/{junk_record['sha256']}.safetensors": junk},
    )
    one_line(crafted, r"entry reqiba/ipnn_weights/.* \(4 bytes\) is truncated or not a safetensors file")
    field = dict(record, field="policy.anything")
    one_line(rewrite(path, tmp_path / "field.zip", info=lambda i: i.update(embedded_files=[field])), r"invalid")
