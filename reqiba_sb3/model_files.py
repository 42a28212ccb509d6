"""Trained-model files: what a REQIBA model ``.zip`` carries, saving it, and loading it safely.

A model file is Stable-Baselines3's zip (``model.save``) plus, written by :func:`save_model`:

- ``reqiba.json``: plain JSON, ``{"format": "reqiba-sb3 model", "format_version": 1, "config": <the
  training scenario, ReqibaConfig.to_dict()> | null, "interference": "ipnn" | "none" | "raw" | null,
  "embedded_files": [...], "sb3": {"train_freq": [n, unit]}}``;
- ``reqiba/ipnn_weights/<sha256>.safetensors``: a copy of every IPNN weights file the model names
  (the scenario's ``ipnn_weights`` and the extractor's ``ipnn_weights``), so that the model still
  evaluates after that file moves or is deleted.

Two loaders (ours; the choice of which to use is the user's):

- :func:`load_model` (used by ``reqiba evaluate``, :class:`~reqiba_sb3.evaluation.ModelScheme`, the
  demo): runs no code from the file. No ``":serialized:"`` entry of SB3's ``data`` is unpickled:
  each is rebuilt (:mod:`reqiba_sb3.sb3_entries`: spaces from an env built from the stored scenario,
  schedules and classes from the JSON and an allow-list) and a file with an entry it cannot rebuild
  is refused, naming the file and the entry; ``.pth`` entries are scanned statically and then read
  with ``torch.load(weights_only=True)``. Embedded weights are written to a content-addressed
  cache, ``$REQIBA_CACHE_DIR/ipnn_weights/<sha256>.safetensors`` (default
  ``$XDG_CACHE_HOME/reqiba_sb3``, i.e. ``~/.cache/reqiba_sb3``), and the loaded scenario's
  ``ipnn_weights`` points there.
- ``DoubleDQN.load(path)`` (SB3's): unpickles every serialized entry, i.e. runs whatever code the
  file holds. Only for files you trust (your own); it restores custom schedules and classes that
  :func:`load_model` refuses.

Older files still load with :func:`load_model`: a file from an earlier reqiba-sb3 keeps its
scenario in SB3's ``data`` (``reqiba_config``, ``reqiba_variant``); a file saved by plain
``model.save`` carries no scenario (``config`` is None: "unknown").
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import io
import json
import os
import re
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.files import atomic_path, atomic_write
from reqiba_sb3.sb3_entries import (
    SERIALIZED_KEY,
    ModelFileError,
    check_spaces_match,
    check_torch_entries,
    rebuild_serialized,
)
from reqiba_sb3.variants import INTERFERENCE_MODES

#: Zip entry holding what the model file carries (plain JSON).
INFO_ENTRY = "reqiba.json"
#: Value of its ``format`` key, and the version written.
FORMAT = "reqiba-sb3 model"
FORMAT_VERSION = 1
#: Folder of the embedded weights entries in the zip.
WEIGHTS_ENTRY_DIR = "reqiba/ipnn_weights/"
#: Environment variable of the cache folder (embedded weights are written under ``ipnn_weights/``).
CACHE_ENV = "REQIBA_CACHE_DIR"
#: Settings that name a weights file, embedded on save and pointed at the cached copy on load.
EMBEDDED_FIELDS: tuple[str, ...] = ("config.ipnn_weights", "policy_kwargs.features_extractor_kwargs.ipnn_weights")
#: Size limits of the entries read (bytes): JSON entries, and each embedded weights file.
MAX_JSON_BYTES = 64 * 2**20
MAX_EMBEDDED_BYTES = 256 * 2**20

_SHA256 = re.compile(r"[0-9a-f]{64}")


@dataclass(frozen=True)
class EmbeddedFile:
    """A weights file stored inside a model file.

    :param field: the setting that names it, one of :data:`EMBEDDED_FIELDS`.
    :param source: the path it had when the model was saved.
    :param sha256: hex digest of its bytes.
    :param path: where :func:`read_model_info` wrote it (the cache), or None before.
    """

    field: str
    source: str
    sha256: str
    path: Path | None = None

    @property
    def entry(self) -> str:
        """Its zip entry name."""
        return f"{WEIGHTS_ENTRY_DIR}{self.sha256}.safetensors"


@dataclass(frozen=True)
class ModelFileInfo:
    """What a model file says about the model, read as JSON only (see :func:`read_model_info`).

    :param path: the file.
    :param config: the training scenario (``ipnn_weights`` pointing at the cached embedded copy), or
        None when the file does not carry one (saved by plain ``model.save``).
    :param interference: the extractor's interference mode, or None when unknown.
    :param origin: where the scenario came from: ``"reqiba.json"``, ``"data"`` (a file from an
        earlier reqiba-sb3: SB3's ``data`` holds ``reqiba_config``) or ``"none"``.
    :param embedded: the embedded weights files.
    :param train_freq: ``(frequency, unit)`` recorded at save time, or None.
    """

    path: Path | None
    config: ReqibaConfig | None
    interference: str | None
    origin: str
    embedded: tuple[EmbeddedFile, ...] = ()
    train_freq: tuple[int, str] | None = None

    def describe(self) -> str:
        """One line: the file and what it carries."""
        if self.config is None:
            return f"{self.path}: no stored scenario (saved by plain model.save or an SB3 tool)"
        return f"{self.path}: scenario from {self.origin}, interference={self.interference}"


# ------------------------------------------------------------------------------------------- saving
def attach_scenario(model: Any, config: ReqibaConfig, interference: str) -> None:
    """Record on ``model`` the scenario it is trained on (``reqiba_config``, ``reqiba_interference``),
    which :func:`save_model` writes into the file.

    :param model: an SB3 algorithm.
    :param config: its training scenario.
    :param interference: its extractor's interference mode (:data:`~reqiba_sb3.variants.INTERFERENCE_MODES`).
    """
    if interference not in INTERFERENCE_MODES:
        raise ValueError(f"interference={interference!r} is invalid: allowed {list(INTERFERENCE_MODES)}")
    model.reqiba_config = config.to_dict()
    model.reqiba_interference = interference


def model_scenario(model: Any) -> tuple[ReqibaConfig | None, str | None]:
    """``(config, interference)`` of a model in memory.

    The config is ``model.reqiba_config`` (set by :func:`attach_scenario`, ``make_model`` and the
    loaders) or else the ``config`` of the model's envs (when they are all ``Reqiba-v0`` with one
    config); the interference mode is ``model.reqiba_interference`` (``reqiba_variant`` in older
    models) or else the REQIBA extractor's. Either is None when unknown.
    """
    config: ReqibaConfig | None = None
    stored = getattr(model, "reqiba_config", None)
    if isinstance(stored, ReqibaConfig):
        config = stored
    elif isinstance(stored, Mapping):
        config = ReqibaConfig.from_dict(stored)
    else:
        config = _env_config(model)
    interference = getattr(model, "reqiba_interference", None) or getattr(model, "reqiba_variant", None)
    if interference is None:
        from reqiba_sb3.policies.dqn_policy import features_extractor_of

        extractor = features_extractor_of(model)
        interference = getattr(extractor, "interference", None)
    return config, interference if interference in INTERFERENCE_MODES else None


def _env_config(model: Any) -> ReqibaConfig | None:
    get_env = getattr(model, "get_env", None)
    if get_env is None:
        return None
    try:
        env = get_env()
        configs = env.get_attr("config") if env is not None else []
    except (AttributeError, TypeError):
        return None
    if configs and all(isinstance(c, ReqibaConfig) and c == configs[0] for c in configs):
        return configs[0]
    return None


def save_model(model: Any, path: str | os.PathLike[str]) -> Path:
    """Save ``model`` with its scenario and weights files, atomically (``.zip`` appended if there is no suffix).

    The file is SB3's zip (so ``DoubleDQN.load`` reads it) plus ``reqiba.json`` and the embedded
    weights (module docstring). The scenario is :func:`model_scenario`'s; a model whose scenario is
    unknown is saved with ``"config": null``.

    :param model: an SB3 algorithm.
    :param path: the model file.
    :return: the path written.
    :raises FileNotFoundError: when a weights file the model names does not exist (naming the setting).
    """
    out = Path(path)
    if out.suffix == "":
        out = out.with_suffix(".zip")
    info, blobs = _info_json(model)

    def write(tmp: str) -> None:
        model.save(tmp)
        with zipfile.ZipFile(tmp, mode="a", compression=zipfile.ZIP_DEFLATED) as archive:
            archive.writestr(INFO_ENTRY, json.dumps(info, indent=2, sort_keys=True))
            for entry, blob in blobs.items():
                archive.writestr(entry, blob)

    return atomic_write(out, write)


def _info_json(model: Any) -> tuple[dict[str, Any], dict[str, bytes]]:
    config, interference = model_scenario(model)
    named = {"config.ipnn_weights": None if config is None else config.ipnn_weights}
    policy_kwargs = getattr(model, "policy_kwargs", None)
    extractor_kwargs = policy_kwargs.get("features_extractor_kwargs") if isinstance(policy_kwargs, dict) else None
    if isinstance(extractor_kwargs, Mapping):
        named["policy_kwargs.features_extractor_kwargs.ipnn_weights"] = extractor_kwargs.get("ipnn_weights")
    embedded, blobs = [], {}
    for field, value in named.items():
        if value is None:
            continue
        source = os.fspath(value)
        if not Path(source).is_file():
            raise FileNotFoundError(
                f"{field}={source!r}: weights file not found, so the model cannot be saved self-contained"
            )
        blob = Path(source).read_bytes()
        record = EmbeddedFile(field, source, hashlib.sha256(blob).hexdigest())
        blobs[record.entry] = blob
        embedded.append({"field": field, "source": source, "sha256": record.sha256, "entry": record.entry})
    train_freq = getattr(model, "train_freq", None)
    sb3: dict[str, Any] = {}
    if isinstance(train_freq, tuple) and len(train_freq) == 2:
        unit = getattr(train_freq[1], "value", train_freq[1])
        sb3["train_freq"] = [int(train_freq[0]), str(unit)]
    info = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "config": None if config is None else config.to_dict(),
        "interference": interference,
        "embedded_files": embedded,
        "sb3": sb3,
    }
    return info, blobs


# ------------------------------------------------------------------------------------------- reading
def cache_dir() -> Path:
    """The cache folder: ``$REQIBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/reqiba_sb3``, else ``~/.cache/reqiba_sb3``."""
    explicit = os.environ.get(CACHE_ENV)
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "reqiba_sb3"


def read_model_info(path: str | os.PathLike[str]) -> ModelFileInfo:
    """What a model file carries (JSON only, nothing unpickled); embedded weights are written to the cache.

    :param path: the model file.
    :raises FileNotFoundError: when it does not exist.
    :raises ModelFileError: when it is not a model zip or its ``reqiba.json`` is invalid (naming the key).
    """
    p, _, archive = _open(path)
    with archive:
        return _read_info(archive, _read_json(archive, "data", p), p)


def _open(path: str | os.PathLike[str]) -> tuple[Path, bytes, zipfile.ZipFile]:
    """The file's bytes (read once: what is checked is what is loaded) and the zip over them."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"model file not found: {p}")
    blob = p.read_bytes()
    try:
        return p, blob, zipfile.ZipFile(io.BytesIO(blob))
    except zipfile.BadZipFile:
        raise ModelFileError(f"model file {p} is not a zip archive (expected a model saved by SB3)") from None


def _read_entry(archive: zipfile.ZipFile, name: str, source: Path, limit: int) -> bytes:
    try:
        info = archive.getinfo(name)
    except KeyError:
        raise ModelFileError(f"model file {source} has no entry {name!r}") from None
    if info.file_size > limit:
        raise ModelFileError(f"model file {source}: entry {name!r} is {info.file_size} bytes: allowed <= {limit}")
    try:
        return archive.read(name)
    except (zipfile.BadZipFile, OSError, ValueError) as err:
        raise ModelFileError(f"model file {source}: entry {name!r} is damaged: {err}") from None


def _read_json(archive: zipfile.ZipFile, name: str, source: Path) -> dict[str, Any]:
    blob = _read_entry(archive, name, source, MAX_JSON_BYTES)
    try:
        value = json.loads(blob.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelFileError(f"model file {source}: entry {name!r} is not valid JSON: {err}") from None
    if not isinstance(value, dict):
        raise ModelFileError(f"model file {source}: entry {name!r} must be a JSON object, got {type(value).__name__}")
    return value


def _read_info(archive: zipfile.ZipFile, data: Mapping[str, Any], source: Path) -> ModelFileInfo:
    if INFO_ENTRY not in archive.namelist():
        return _legacy_info(data, source)
    info = _read_json(archive, INFO_ENTRY, source)
    where = f"model file {source}: {INFO_ENTRY}"
    if info.get("format") != FORMAT or info.get("format_version") != FORMAT_VERSION:
        raise ModelFileError(
            f"{where} has format={info.get('format')!r} format_version={info.get('format_version')!r}: this "
            f"reqiba-sb3 reads format {FORMAT!r} version {FORMAT_VERSION}"
        )
    interference = info.get("interference")
    if interference is not None and interference not in INTERFERENCE_MODES:
        raise ModelFileError(f"{where}: interference={interference!r} is invalid: allowed {list(INTERFERENCE_MODES)}")
    embedded = tuple(_extract(archive, record, source) for record in _records(info.get("embedded_files"), where))
    config = _config(info.get("config"), where, embedded)
    origin = "reqiba.json" if config is not None else "none"
    return ModelFileInfo(source, config, interference, origin, embedded, _train_freq(info.get("sb3"), where))


def _legacy_info(data: Mapping[str, Any], source: Path) -> ModelFileInfo:
    """A file without ``reqiba.json``: the scenario an earlier reqiba-sb3 left in SB3's ``data``, if any."""
    where = f"model file {source}: data entry 'reqiba_config'"
    raw = data.get("reqiba_config")
    config = None if raw is None or (isinstance(raw, Mapping) and SERIALIZED_KEY in raw) else _config(raw, where, ())
    interference = data.get("reqiba_interference", data.get("reqiba_variant"))
    if interference not in INTERFERENCE_MODES:
        interference = None
    return ModelFileInfo(source, config, interference, "data" if config is not None else "none")


def _config(raw: Any, where: str, embedded: tuple[EmbeddedFile, ...]) -> ReqibaConfig | None:
    if raw is None:
        return None
    if not isinstance(raw, Mapping):
        raise ModelFileError(f"{where}: config must be a JSON object of ReqibaConfig fields, got {type(raw).__name__}")
    values = dict(raw)
    for record in embedded:  # the embedded copy replaces the path it was saved from (which may be gone)
        if record.field == "config.ipnn_weights" and record.path is not None:
            values["ipnn_weights"] = str(record.path)
    try:
        return ReqibaConfig.from_dict(values)
    except (TypeError, ValueError) as err:
        raise ModelFileError(f"{where}: the stored scenario is invalid: {err}") from None


def _records(raw: Any, where: str) -> list[dict[str, str]]:
    if raw is None:
        return []
    if not isinstance(raw, list):
        raise ModelFileError(f"{where}: embedded_files must be a list, got {type(raw).__name__}")
    out = []
    for item in raw:
        ok = isinstance(item, dict) and all(isinstance(item.get(k), str) for k in ("field", "source", "sha256"))
        if not ok or item["field"] not in EMBEDDED_FIELDS or not _SHA256.fullmatch(item["sha256"]):
            raise ModelFileError(
                f"{where}: embedded_files entry {item!r} is invalid: expected field (one of {list(EMBEDDED_FIELDS)}), "
                "source and a sha256 hex digest"
            )
        out.append(item)
    return out


def _extract(archive: zipfile.ZipFile, record: Mapping[str, str], source: Path) -> EmbeddedFile:
    """Write an embedded weights file to the content-addressed cache (checking its digest)."""
    item = EmbeddedFile(record["field"], record["source"], record["sha256"])
    blob = _read_entry(archive, item.entry, source, MAX_EMBEDDED_BYTES)
    if hashlib.sha256(blob).hexdigest() != item.sha256:
        raise ModelFileError(
            f"model file {source}: entry {item.entry!r} does not match its sha256: the file is damaged"
        )
    target = cache_dir() / "ipnn_weights" / f"{item.sha256}.safetensors"
    if not (target.is_file() and _sha256_file(target) == item.sha256):
        with atomic_path(target) as tmp:
            tmp.write_bytes(blob)
    return dataclasses.replace(item, path=target)


def _train_freq(raw: Any, where: str) -> tuple[int, str] | None:
    value = raw.get("train_freq") if isinstance(raw, Mapping) else None
    if value is None:
        return None
    ok = isinstance(value, list) and len(value) == 2 and isinstance(value[0], int) and value[0] >= 1
    if not ok or value[1] not in ("step", "episode"):
        raise ModelFileError(f"{where}: sb3.train_freq={value!r} is invalid: expected [n >= 1, 'step' | 'episode']")
    return int(value[0]), str(value[1])


def _sha256_file(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


# ------------------------------------------------------------------------------------------- loading
def load_model(path: str | os.PathLike[str], device: str = "cpu", custom_objects: dict[str, Any] | None = None) -> Any:
    """Load a model file as a :class:`reqiba_sb3.DoubleDQN` without running any code from it.

    Files saved by ``stable_baselines3.DQN`` load too (for greedy evaluation the two are the same).
    Every pickled entry of SB3's ``data`` is rebuilt instead of unpickled (:mod:`reqiba_sb3.sb3_entries`;
    the spaces from an env built from the stored scenario), ``.pth`` entries are checked statically
    and read with ``weights_only=True``, and embedded weights are written to the cache
    (:func:`cache_dir`). The model gets ``reqiba_config`` (the stored scenario as a dict, or None)
    and ``reqiba_interference``; :func:`load_model_file` also returns the :class:`ModelFileInfo`.

    For files you trust, ``DoubleDQN.load(path)`` also restores what this refuses (pickled custom
    schedules, classes outside the allow-list).

    :param path: the model file.
    :param device: torch device.
    :param custom_objects: entries to use instead of the file's (your objects, as in SB3's ``load``).
    :raises FileNotFoundError: when the file does not exist.
    :raises ModelFileError: (a ``ValueError``) when it is not a model file, or holds an entry that
        cannot be rebuilt without running code; the message names the file and the entry.
    """
    return load_model_file(path, device, custom_objects)[0]


def load_model_file(
    path: str | os.PathLike[str], device: str = "cpu", custom_objects: dict[str, Any] | None = None
) -> tuple[Any, ModelFileInfo]:
    """:func:`load_model`, and what the file carries (read from the same bytes)."""
    import pickle

    from reqiba_sb3.algorithms import DoubleDQN

    p, blob, archive = _open(path)
    with archive:
        data = _read_json(archive, "data", p)
        info = _read_info(archive, data, p)
        check_torch_entries(archive, str(p))
    spaces: dict[str, Any] = {}
    if info.config is not None:
        from reqiba_sb3.envs.reqiba_env import ReqibaEnv

        env = ReqibaEnv(info.config)
        spaces = {"observation_space": env.observation_space, "action_space": env.action_space}
        check_spaces_match(data, spaces["observation_space"], spaces["action_space"], str(p))
    given = dict(custom_objects or {})
    objects = rebuild_serialized(
        {k: v for k, v in data.items() if k not in given},
        str(p),
        observation_space=given.get("observation_space", spaces.get("observation_space")),
        action_space=given.get("action_space", spaces.get("action_space")),
        train_freq=info.train_freq,
    )
    objects.update(_embedded_policy_kwargs(data, objects, info))
    objects.update(given)
    missing = sorted(set(_serialized_names(data)) - set(objects))
    if missing:  # rebuild_serialized covers every entry or raises; never hand SB3 one to unpickle
        raise ModelFileError(f"model file {p}: data entries {missing} were not rebuilt: refused")
    try:
        model = DoubleDQN.load(io.BytesIO(blob), device=device, custom_objects=objects)
    except pickle.UnpicklingError as err:
        raise ModelFileError(f"model file {p}: a torch entry was refused by weights-only loading: {err}") from None
    except (AssertionError, KeyError, RuntimeError) as err:
        raise ModelFileError(f"model file {p} could not be loaded: {type(err).__name__}: {err}") from None
    model.reqiba_config = None if info.config is None else info.config.to_dict()
    model.reqiba_interference = info.interference
    return model, info


def _serialized_names(data: Mapping[str, Any]) -> list[str]:
    return [k for k, v in data.items() if isinstance(v, Mapping) and SERIALIZED_KEY in v]


def _embedded_policy_kwargs(data: Mapping[str, Any], objects: Mapping[str, Any], info: ModelFileInfo) -> dict[str, Any]:
    """``policy_kwargs`` with the extractor's ``ipnn_weights`` (and those of the scenario ``config`` it
    was given) pointed at the cached embedded copies."""
    kwargs = objects.get("policy_kwargs", data.get("policy_kwargs"))
    extractor = kwargs.get("features_extractor_kwargs") if isinstance(kwargs, Mapping) else None
    if not isinstance(extractor, Mapping):
        return {}
    cached = {e.source: str(e.path) for e in info.embedded if e.path is not None}
    new_extractor = dict(extractor)
    if extractor.get("ipnn_weights") in cached:
        new_extractor["ipnn_weights"] = cached[extractor["ipnn_weights"]]
    scenario = extractor.get("config")
    if isinstance(scenario, Mapping) and scenario.get("ipnn_weights") in cached:
        new_extractor["config"] = {**scenario, "ipnn_weights": cached[scenario["ipnn_weights"]]}
    if new_extractor == dict(extractor):
        return {}
    new = copy.deepcopy(dict(kwargs))
    new["features_extractor_kwargs"] = new_extractor
    return {"policy_kwargs": new}


# ------------------------------------------------------------------------------------------- scenarios
def scenario_differences(a: ReqibaConfig, b: ReqibaConfig) -> dict[str, tuple[Any, Any]]:
    """Fields whose values differ, ``field -> (a's, b's)``.

    ``ipnn_weights`` is compared by the files' contents (None = the shipped file), so a model's
    cached copy of its weights equals the original file.
    """
    out: dict[str, tuple[Any, Any]] = {}
    for f in dataclasses.fields(ReqibaConfig):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if x == y:
            continue
        if f.name == "ipnn_weights" and _weights_digest(x) == _weights_digest(y):
            continue
        out[f.name] = (x, y)
    return out


def _weights_digest(value: str | None) -> str:
    if value is None:
        from reqiba_sb3.policies.ipnn import default_weights_path

        value = str(default_weights_path())
    p = Path(value)
    return _sha256_file(p) if p.is_file() else f"missing:{value}"
