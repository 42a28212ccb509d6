"""Property-based fuzz of every reader of the project: for arbitrary bytes, JSON, YAML and zip mutations each
reader loads or raises one of the project's user errors (:class:`~reqiba_sb3.common.errors.ReqibaError`),
never another exception; the message is one line of at most ``MAX_MESSAGE_CHARS`` characters with no word
over ``MAX_WORD_CHARS`` (what an input controls is cut); the cheap readers stay within a bounded peak memory.

The default suite runs a few examples per reader (a few seconds in all); ``--runslow`` runs many more
(``REQIBA_FUZZ_EXAMPLES``, set by ``tests/conftest.py``). Examples are derandomised, so a run is
reproducible; Hypothesis prints the failing input when one is found.
"""

from __future__ import annotations

import io
import json
import os
import tracemalloc
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reqiba_sb3 import ReqibaConfig
from reqiba_sb3.common.errors import MAX_MESSAGE_CHARS, MAX_WORD_CHARS, ReqibaError

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "reqiba_sb3" / "data" / "demo_reqiba.zip"
#: Examples per reader: a handful by default, many under --runslow (conftest.py sets the variable).
EXAMPLES = int(os.environ.get("REQIBA_FUZZ_EXAMPLES", "12"))
#: Model-file loads build an env and a network: fewer of them.
MODEL_EXAMPLES = max(4, EXAMPLES // 3)
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture],
)
#: Peak memory (tracemalloc, bytes) a cheap reader may take on an input of at most a few KB.
CHEAP_PEAK = 32 * 2**20

JSON_SCALARS = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=40)
)
JSON = st.recursive(
    JSON_SCALARS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner, max_size=4),
    max_leaves=20,
)


def outcome(fn: Callable[[], Any], peak: int | None = None) -> None:
    """Run ``fn``: success, or a ReqibaError whose message is one bounded line; within ``peak`` bytes."""
    if peak is not None:
        tracemalloc.start()
    try:
        fn()
    except ReqibaError as err:
        text = str(err)
        assert "\n" not in text and len(text) <= MAX_MESSAGE_CHARS, text[:2000]
        assert max(map(len, text.split()), default=0) <= MAX_WORD_CHARS, text[:2000]
    finally:
        if peak is not None:
            used = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            assert used < peak, f"peak {used / 2**20:.1f} MiB"


def mutate(blob: bytes, data: st.DataObject) -> bytes:
    """``blob`` with a few bytes overwritten, a slice deleted or repeated, or cut short."""
    out = bytearray(blob)
    for _ in range(data.draw(st.integers(1, 4), label="edits")):
        kind = data.draw(st.sampled_from(["set", "delete", "repeat", "truncate"]), label="kind")
        at = data.draw(st.integers(0, max(len(out) - 1, 0)), label="at")
        if kind == "set" and out:
            out[at] = data.draw(st.integers(0, 255), label="byte")
        elif kind == "delete":
            del out[at : at + data.draw(st.integers(1, 64), label="n")]
        elif kind == "repeat":
            out[at:at] = out[at : at + data.draw(st.integers(1, 64), label="n")] * 3
        else:
            out = out[:at]
    return bytes(out)


def rezip(blob: bytes, data: st.DataObject) -> bytes:
    """The zip ``blob`` with one member's content mutated, renamed to another's name, or added twice."""
    with zipfile.ZipFile(io.BytesIO(blob)) as archive:
        members = {i.filename: archive.read(i) for i in archive.infolist()}
    names = sorted(members)
    name = data.draw(st.sampled_from(names), label="member")
    kind = data.draw(st.sampled_from(["mutate", "json", "duplicate", "drop"]), label="zip edit")
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for n, content in members.items():
            if n == name and kind == "drop":
                continue
            if n == name and kind == "mutate":
                content = mutate(content, data)
            if n == name and kind == "json":
                content = json.dumps(data.draw(JSON, label="json")).encode()
            archive.writestr(n, content)
        if kind == "duplicate":
            with pytest.warns(UserWarning):
                archive.writestr(name, members[name])
    return out.getvalue()


# ------------------------------------------------------------------- JSON and YAML
@FUZZ
@given(st.binary(max_size=400) | st.text(max_size=400).map(str.encode))
def test_the_json_reader_on_any_bytes(blob: bytes) -> None:
    from reqiba_sb3.common.file_reading import json_object, parse_json

    outcome(lambda: parse_json(blob, "f.json"), CHEAP_PEAK)
    outcome(lambda: json_object(blob, "f.json", allow_nan=True), CHEAP_PEAK)


@FUZZ
@given(st.integers(0, 2000), st.sampled_from(["[", '{"a":', "[1,"]))
def test_the_json_reader_on_any_nesting(depth: int, opener: str) -> None:
    from reqiba_sb3.common.file_reading import parse_json

    closer = {"[": "]", '{"a":': "}", "[1,": "]"}[opener]
    outcome(lambda: parse_json(opener * depth + "0" + closer * depth, "f.json"), CHEAP_PEAK)


YAML_TOKENS = [*"abc:-[]{},!&*|>'\"\n #%@?0123456789.eE+", "!!float ", "!!int ", "!!timestamp ", "2020-13-45", "\t"]
YAML_TEXT = st.lists(st.sampled_from(YAML_TOKENS), max_size=80).map("".join)


@FUZZ
@given(text=YAML_TEXT | st.text(max_size=200))
def test_the_yaml_reader_on_any_text(text: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    from reqiba_sb3.cli.train import load_settings_file
    from reqiba_sb3.common.yaml_loader import read_mapping_file, scalar

    path = tmp_path_factory.mktemp("yaml") / "s.yml"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    outcome(lambda: read_mapping_file(path, "settings file"), CHEAP_PEAK)
    outcome(lambda: load_settings_file(path))
    outcome(lambda: scalar(text), CHEAP_PEAK)


# ------------------------------------------------------------------- settings values
FIELDS = sorted(ReqibaConfig().to_dict())


@FUZZ
@given(st.dictionaries(st.sampled_from([*FIELDS, "no_such_field"]), JSON, max_size=4))
def test_config_fields_of_any_json_value(values: dict[str, Any]) -> None:
    outcome(lambda: ReqibaConfig.from_dict({**ReqibaConfig().to_dict(), **values}))


@FUZZ
@given(st.sampled_from([*FIELDS, "gamma", "batch_size", "device", "train_freq"]), YAML_TEXT | st.text(max_size=60))
def test_env_and_hyperparams_assignments_of_any_text(name: str, text: str) -> None:
    from reqiba_sb3.algorithms.hyperparams import check_hyperparams
    from reqiba_sb3.cli.args import parse_assignments

    def env() -> None:
        ReqibaConfig.from_dict({**ReqibaConfig().to_dict(), **parse_assignments([f"{name}={text}"], "--env")})

    def hyper() -> None:
        check_hyperparams(parse_assignments([f"{name}={text}"], "--hyperparams"))

    outcome(env)
    outcome(hyper)


POLICY_KEYS = [
    "net_arch",
    "stream_arch",
    "dueling",
    "optimizer_kwargs",
    "features_extractor_kwargs",
    "activation_fn",
    "architecture",
    "normalize_images",
]


@FUZZ
@given(
    st.dictionaries(st.sampled_from(POLICY_KEYS), JSON, max_size=3),
    st.dictionaries(st.text(max_size=8), JSON, max_size=2),
)
def test_hyperparams_and_policy_kwargs_of_any_json(policy: dict[str, Any], algorithm: dict[str, Any]) -> None:
    from reqiba_sb3.algorithms.hyperparams import check_hyperparams, check_policy_kwargs

    outcome(lambda: check_policy_kwargs(policy))
    outcome(lambda: check_hyperparams(algorithm))


# ------------------------------------------------------------------- model files
@settings(FUZZ, max_examples=MODEL_EXAMPLES)
@given(data=st.data())
def test_model_files_of_any_zip_mutation(data: st.DataObject, tmp_path_factory: pytest.TempPathFactory) -> None:
    from reqiba_sb3.model_files import load_model

    blob = DEMO.read_bytes()
    crafted = rezip(blob, data) if data.draw(st.booleans(), label="member edit") else mutate(blob, data)
    path = tmp_path_factory.mktemp("model") / "m.zip"
    path.write_bytes(crafted)
    outcome(lambda: load_model(path))


@settings(FUZZ, max_examples=MODEL_EXAMPLES)
@given(data=st.data())
def test_every_field_of_reqiba_json(data: st.DataObject, tmp_path_factory: pytest.TempPathFactory) -> None:
    from reqiba_sb3.model_files import INFO_ENTRY, load_model
    from tests.model_file_crafting import info_of, rewrite

    info = info_of(DEMO)
    paths: list[tuple[dict[str, Any], str]] = []

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                paths.append((node, key))
                walk(value)

    walk(info)
    node, key = data.draw(st.sampled_from(paths), label="field")
    node[key] = data.draw(JSON, label="value")
    path = rewrite(DEMO, tmp_path_factory.mktemp("info") / "m.zip", entries={INFO_ENTRY: json.dumps(info).encode()})
    outcome(lambda: load_model(path))


# ------------------------------------------------------------------- weights and datasets
@FUZZ
@given(data=st.data())
def test_weights_files_of_any_mutation(data: st.DataObject, tmp_path_factory: pytest.TempPathFactory) -> None:
    from reqiba_sb3.baselines.prior.model import PriorClassifier, default_prior_weights_path
    from reqiba_sb3.ipnn.weights import default_weights_path, read_weights

    folder = tmp_path_factory.mktemp("weights")
    ipnn = folder / "w.safetensors"
    ipnn.write_bytes(mutate(default_weights_path().read_bytes(), data))
    outcome(lambda: read_weights(ipnn), 3 * ipnn.stat().st_size + CHEAP_PEAK)
    prior = folder / "p.safetensors"
    prior.write_bytes(mutate(default_prior_weights_path().read_bytes(), data))
    outcome(lambda: PriorClassifier.load(prior))


def _npz(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


@FUZZ
@given(data=st.data())
def test_dataset_files_of_any_mutation(data: st.DataObject, tmp_path_factory: pytest.TempPathFactory) -> None:
    from reqiba_sb3.baselines.prior.dataset import PriorDataset
    from reqiba_sb3.training.ipnn_dataset import load_dataset

    folder = tmp_path_factory.mktemp("datasets")
    n = data.draw(st.integers(0, 5), label="n")
    prior = _npz(
        {
            "features": np.zeros((n, 3), np.float32),
            "labels": np.zeros(n, np.int64),
            "candidate_sinr": np.ones((n, 2)),
            "trial": np.zeros(n, np.int64),
            "height_m": np.full(n, 50.0),
        }
    )
    path = folder / "prior.npz"
    path.write_bytes(rezip(prior, data) if data.draw(st.booleans(), label="member edit") else mutate(prior, data))
    outcome(lambda: PriorDataset.load(path), CHEAP_PEAK)
    meta = json.dumps({"format": "x", "config": data.draw(JSON, label="config")})
    ipnn = _npz({"metadata": np.array(meta), **{k: np.zeros(n) for k in ("distance_m", "height_m")}})
    path = folder / "ipnn.npz"
    path.write_bytes(rezip(ipnn, data))
    outcome(lambda: load_dataset(path), CHEAP_PEAK)


# ------------------------------------------------------------------- result readers
CSV_TOKENS = [*'ab,"\n\r1.5-e', "protocol", "scheme", "value", "seed", "throughput", "label", "episodes"]
CSV_TEXT = st.lists(st.sampled_from(CSV_TOKENS), max_size=120).map("".join)


@FUZZ
@given(text=CSV_TEXT | st.text(max_size=300), value=st.floats(allow_nan=False, allow_infinity=False))
def test_result_csv_readers_of_any_text(text: str, value: float, tmp_path_factory: pytest.TempPathFactory) -> None:
    from reqiba_sb3.experiments.appendix.compute import read_sweep_rows
    from reqiba_sb3.experiments.paired_table import read_episodes
    from reqiba_sb3.experiments.sweep.claim_metrics import read_sweep_csv

    path = tmp_path_factory.mktemp("csv") / "r.csv"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    outcome(lambda: read_sweep_csv(path), CHEAP_PEAK)
    outcome(lambda: read_sweep_rows(path, value), CHEAP_PEAK)
    outcome(lambda: read_episodes(str(path)), CHEAP_PEAK)


@FUZZ
@given(value=JSON, data=st.data())
def test_lookahead_records_of_any_json(
    value: Any, data: st.DataObject, tmp_path_factory: pytest.TempPathFactory
) -> None:
    from reqiba_sb3.experiments.lookahead_report import read_record
    from tests.test_hostile_outputs import lookahead_record

    folder = tmp_path_factory.mktemp("records")
    raw = folder / "raw.json"
    raw.write_text(json.dumps(value))
    outcome(lambda: read_record(raw), CHEAP_PEAK)
    record = lookahead_record()
    key = data.draw(st.sampled_from(sorted(record)), label="key")
    record[key] = value
    edited = folder / "edited.json"
    edited.write_text(json.dumps(record))
    outcome(lambda: read_record(edited), CHEAP_PEAK)
