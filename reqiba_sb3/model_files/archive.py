"""Trained-model files: what a REQIBA model ``.zip`` carries, saving it, and loading it safely.

A model file is Stable-Baselines3's zip (``model.save``: ``DoubleDQN.load`` and rl-zoo3 read it)
plus, written by :func:`save_model`:

- ``reqiba.json``: plain JSON, ``{"format": "reqiba-sb3 model", "format_version": 2, "config":
  <the training scenario, ReqibaConfig.to_dict()>, "interference": "ipnn" | "none" | "raw" | null,
  "algorithm": {"class", "kwargs"}, "policy": {"class", "kwargs"}, "embedded_files": [...]}`` (the
  settings as :mod:`reqiba_sb3.model_files.settings` records them; the policy's carry the IPNN's
  architecture record);
- ``reqiba/policy.safetensors``: the policy's state dict (online and target networks, their IPNNs);
- ``reqiba/ipnn_weights/<sha256>.safetensors``: a copy of the scenario's IPNN weights file, if it
  names one (at most :data:`MAX_EMBEDDED_FILES`).

Two loaders (ours; the choice is the user's; docs/model_files.md says more):

- :func:`load_model` (``reqiba evaluate``, :class:`~reqiba_sb3.evaluation.ModelScheme`, the demo)
  runs no code from the file: it reads only ``reqiba.json`` and the safetensors entries (never SB3's
  ``data`` or ``.pth``), each within a limit (:mod:`reqiba_sb3.common.file_reading`); checks the networks'
  size against the memory budget and the file's tensors before building anything
  (:mod:`reqiba_sb3.model_files.size`); builds the env (``ReqibaEnv(config)``) and the model from the
  JSON; and sets the tensors into the policy's own state dict (names, dtypes and shapes of the
  built model, finite values). A path named in the file is never opened (the embedded weights are
  held in memory, :func:`~reqiba_sb3.ipnn.weights.register_embedded`); every failure is one
  :class:`ModelFileError` naming the file. It restores the networks and settings (what evaluation
  needs), not the optimizer state, replay buffer or training counters.
- ``DoubleDQN.load(path)`` (SB3's) unpickles SB3's entries, i.e. runs any code the file holds: only
  for files you trust; it also reads files without ``reqiba.json`` and restores the training state.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from reqiba_sb3.common.errors import ReqibaError, ReqibaFileError, ReqibaValueError, cut, shorten
from reqiba_sb3.common.file_reading import (
    SAFETENSORS_DTYPES,
    json_object,
    open_zip,
    read_member,
    safetensors_head,
    safetensors_header,
)
from reqiba_sb3.common.files import atomic_write
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.config.bounds import MEMORY_BUDGET_BYTES
from reqiba_sb3.config.variants import INTERFERENCE_MODES
from reqiba_sb3.envs.reqiba_env import ReqibaEnv
from reqiba_sb3.ipnn.weights import (
    MAX_WEIGHTS_BYTES,
    IPNNWeightsError,
    as_field_error,
    register_embedded,
    weights_bytes,
)
from reqiba_sb3.model_files.scenario import model_scenario, shipped_weights_digest
from reqiba_sb3.model_files.size import check_bytes, check_optimizer, meta_policy, module_bytes

#: Zip entries written by :func:`save_model`.
INFO_ENTRY = "reqiba.json"
TENSORS_ENTRY = "reqiba/policy.safetensors"
WEIGHTS_ENTRY_DIR = "reqiba/ipnn_weights/"
#: Value of ``reqiba.json``'s ``format`` key, and the version written and read.
FORMAT = "reqiba-sb3 model"
FORMAT_VERSION = 2
#: Settings that name a weights file, embedded on save (the loader uses the embedded copy only).
EMBEDDED_FIELDS: tuple[str, ...] = ("config.ipnn_weights",)
#: Limits of what is read (ours): zip entries listed, ``reqiba.json``, the tensors, embedded files.
MAX_MEMBERS = 64
MAX_INFO_BYTES = 4 * 2**20
MAX_TENSORS_BYTES = 512 * 2**20
MAX_EMBEDDED_FILES = len(EMBEDDED_FIELDS)
MAX_EMBEDDED_BYTES = MAX_WEIGHTS_BYTES
#: safetensors name of each torch dtype.
_DTYPE_NAMES = {"float32": "F32", "float64": "F64", "float16": "F16", "bfloat16": "BF16", "int64": "I64"}
_SHA256 = re.compile(r"[0-9a-f]{64}")
_TRUSTED_HINT = "if you trust the file, load it with reqiba_sb3.DoubleDQN.load(path), which runs code the file holds"


class ModelFileError(ReqibaFileError):
    """A model file that cannot be used; the message names the file and what is wrong."""


@dataclass(frozen=True)
class EmbeddedFile:
    """A weights file stored inside a model file.

    :param field: the setting that names it, one of :data:`EMBEDDED_FIELDS`.
    :param source: the path it had when the model was saved (recorded, never opened).
    :param sha256: hex digest of its bytes.
    """

    field: str
    source: str
    sha256: str

    @property
    def entry(self) -> str:
        """Its zip entry name."""
        return f"{WEIGHTS_ENTRY_DIR}{self.sha256}.safetensors"


@dataclass(frozen=True)
class ModelFileInfo:
    """What a model file's ``reqiba.json`` says (see :func:`read_model_info`).

    :param path: the file.
    :param config: the training scenario (``ipnn_weights``: None for the shipped weights, else the
        ``embedded-sha256:...`` reference of the embedded copy).
    :param interference: the extractor's interference mode, or None when it has none.
    :param embedded: the embedded weights files.
    :param algorithm: the algorithm record (:func:`~reqiba_sb3.model_files.settings.algorithm_record`).
    :param policy: the policy record (:func:`~reqiba_sb3.model_files.settings.policy_record`).
    """

    path: Path
    config: ReqibaConfig
    interference: str | None
    embedded: tuple[EmbeddedFile, ...]
    algorithm: dict[str, Any]
    policy: dict[str, Any]


# ------------------------------------------------------------------------------------------- saving
def save_model(model: Any, path: str | os.PathLike[str]) -> Path:
    """Save ``model`` with its scenario, settings, tensors and weights files, atomically (``.zip``
    appended if there is no suffix); see the module docstring for what the file holds.

    :param model: a :class:`~reqiba_sb3.DoubleDQN` whose scenario is known (:func:`model_scenario`).
    :param path: the model file.
    :return: the path written.
    :raises ReqibaValueError: the scenario is unknown, or a setting has no JSON form (naming it).
    :raises IPNNWeightsError: the scenario's weights file cannot be read (naming the setting).
    """
    info, entries = _contents(model)

    def write(tmp: str) -> None:
        model.save(tmp)
        with zipfile.ZipFile(tmp, mode="a", compression=zipfile.ZIP_DEFLATED) as archive:
            archive.writestr(INFO_ENTRY, info)
            for name, blob in entries.items():
                archive.writestr(name, blob)

    out = Path(path)
    return atomic_write(out.with_suffix(".zip") if out.suffix == "" else out, write)


def check_saveable(model: Any) -> None:
    """Refuse, before training, a model that :func:`save_model` could not save or :func:`load_model` could
    not read back: settings with no JSON form, a ``reqiba.json`` over :data:`MAX_INFO_BYTES` or nested
    deeper than the JSON reader reads, an unreadable weights file.

    :param model: a :class:`~reqiba_sb3.DoubleDQN` whose scenario is known.
    :raises ReqibaValueError: naming what cannot be saved.
    """
    info, _ = _contents(model)
    try:
        json_object(info, f"the model's {INFO_ENTRY}", True, MAX_INFO_BYTES)
    except ReqibaFileError as err:
        raise ReqibaValueError(f"{err}: the model could not be saved and read back; refused before training") from None


def _contents(model: Any) -> tuple[str, dict[str, bytes]]:
    """``reqiba.json``'s text and the other entries :func:`save_model` adds."""
    # Imported where used: torch and the modules that import it, which importing this module must not
    # (the torch-free import).
    from safetensors.torch import save

    from reqiba_sb3.model_files.settings import algorithm_record, policy_record

    config, interference = model_scenario(model)
    if config is None:
        raise ReqibaValueError(
            "the model's scenario is unknown: call reqiba_sb3.model_files.attach_scenario(model, config, "
            "interference) before save_model"
        )
    tensors = save({k: v.detach().cpu().contiguous() for k, v in model.policy.state_dict().items()})
    entries, embedded = {TENSORS_ENTRY: tensors}, []
    if config.ipnn_weights is not None:
        try:
            blob = weights_bytes(config.ipnn_weights)
        except IPNNWeightsError as err:
            raise as_field_error(err, config.ipnn_weights, "config.ipnn_weights") from None
        item = EmbeddedFile("config.ipnn_weights", config.ipnn_weights, hashlib.sha256(blob).hexdigest())
        entries[item.entry] = blob
        embedded.append({"field": item.field, "source": item.source, "sha256": item.sha256})
    try:
        info = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "config": config.to_dict(),
            "interference": interference,
            "algorithm": algorithm_record(model),
            "policy": policy_record(model.policy),
            "embedded_files": embedded,
        }
        return json.dumps(info, indent=1, sort_keys=True), entries
    except (RecursionError, ValueError, TypeError) as err:
        raise ReqibaValueError(f"the model's settings have no JSON form: {type(err).__name__}: {err}") from None


# ------------------------------------------------------------------------------------------- reading
def read_model_info(path: str | os.PathLike[str]) -> ModelFileInfo:
    """What a model file's ``reqiba.json`` says, checked (the embedded weights too, held in memory).

    :param path: the model file.
    :raises ReqibaFileError: (:class:`ModelFileError`) naming the file and what is wrong.
    """
    with open_zip(path, "model file", MAX_MEMBERS) as archive:
        return _read_info(archive, Path(path))


def _read_info(archive: zipfile.ZipFile, path: Path) -> ModelFileInfo:
    where = f"model file {path}"
    if INFO_ENTRY not in archive.namelist():
        raise ModelFileError(
            f"{where} has no {INFO_ENTRY}: it was not written by reqiba_sb3.model_files.save_model (but by "
            f"model.save, rl-zoo3 or an earlier reqiba-sb3); {_TRUSTED_HINT}"
        )
    info = json_object(read_member(archive, INFO_ENTRY, MAX_INFO_BYTES, where), f"{where}: {INFO_ENTRY}", True)
    where = f"{where}: {INFO_ENTRY}"
    version = info.get("format_version")
    if info.get("format") != FORMAT or version != FORMAT_VERSION:
        older = isinstance(version, int) and 1 <= version < FORMAT_VERSION
        hint = f"{_TRUSTED_HINT}, then save it again with save_model" if older else "a newer reqiba-sb3 may read it"
        raise ModelFileError(
            f"{where} has format={shorten(info.get('format'))} format_version={shorten(version)}: this reqiba-sb3 "
            f"reads format {FORMAT!r} version {FORMAT_VERSION}; {hint}"
        )
    interference = info.get("interference")
    if interference is not None and interference not in INTERFERENCE_MODES:
        raise ModelFileError(f"{where}: interference={shorten(interference)} is invalid: allowed {INTERFERENCE_MODES}")
    for key in ("algorithm", "policy"):
        if not isinstance(info.get(key), dict):
            raise ModelFileError(f"{where}: {key}={shorten(info.get(key))} is invalid: expected a JSON object")
    config, embedded = _config(info, archive, where)
    return ModelFileInfo(path, config, interference, embedded, info["algorithm"], info["policy"])


def _config(info: Mapping[str, Any], archive: zipfile.ZipFile, where: str) -> tuple[ReqibaConfig, tuple]:
    """The stored scenario, its ``ipnn_weights`` pointing at the embedded copy (checked, in memory)."""
    values, records = info.get("config"), info.get("embedded_files", [])
    if not isinstance(values, dict):
        raise ModelFileError(f"{where}: config={shorten(values)} is invalid: expected an object of ReqibaConfig fields")
    if not isinstance(records, list) or len(records) > MAX_EMBEDDED_FILES:
        raise ModelFileError(
            f"{where}: embedded_files={shorten(records)} is invalid: expected a list of at most {MAX_EMBEDDED_FILES}"
        )
    embedded, values = [], dict(values)
    for item in records:
        ok = isinstance(item, dict) and item.get("field") in EMBEDDED_FIELDS and isinstance(item.get("source"), str)
        if not ok or not isinstance(item.get("sha256"), str) or not _SHA256.fullmatch(item["sha256"]):
            raise ModelFileError(
                f"{where}: embedded_files entry {shorten(item)} is invalid: expected field, source, sha256"
            )
        record = EmbeddedFile(item["field"], item["source"], item["sha256"])
        blob = read_member(archive, record.entry, MAX_EMBEDDED_BYTES, where)
        if hashlib.sha256(blob).hexdigest() != record.sha256:
            raise ModelFileError(f"{where}: entry {record.entry!r} does not match its sha256: the file is damaged")
        ref = register_embedded(blob, f"{where}, entry {record.entry}")
        values["ipnn_weights"] = None if record.sha256 == shipped_weights_digest() else ref
        embedded.append(record)
    if values.get("ipnn_weights") is not None and not embedded:
        raise ModelFileError(
            f"{where}: config.ipnn_weights={shorten(values['ipnn_weights'])} names a file the model does not embed "
            "(a path named in a model file is never opened)"
        )
    try:
        return ReqibaConfig.from_dict(values), tuple(embedded)
    except (TypeError, ValueError) as err:
        raise ModelFileError(f"{where}: the stored scenario is invalid: {err}") from None


# ------------------------------------------------------------------------------------------- loading
def load_model(path: str | os.PathLike[str], device: str = "cpu") -> Any:
    """Load a model file as a :class:`reqiba_sb3.DoubleDQN` without running any code from it.

    Reads ``reqiba.json`` and the safetensors entries only (module docstring). The model gets
    ``reqiba_config`` (the stored scenario as a dict) and ``reqiba_interference``;
    :func:`load_model_file` also returns the :class:`ModelFileInfo`. For files you trust,
    ``DoubleDQN.load(path)`` also reads files without ``reqiba.json`` and restores the training state.

    :param path: the model file.
    :param device: torch device.
    :raises ReqibaFileError: (:class:`ModelFileError`, or ``IPNNWeightsError`` for embedded weights)
        when it is missing, not a model file, over a limit, or inconsistent; one line naming the file.
    """
    return load_model_file(path, device)[0]


def load_model_file(path: str | os.PathLike[str], device: str = "cpu") -> tuple[Any, ModelFileInfo]:
    """:func:`load_model`, and what the file carries."""
    from reqiba_sb3.model_files.settings import algorithm_from_record, policy_from_record

    p = Path(path)
    where = f"model file {p}"
    with open_zip(p, "model file", MAX_MEMBERS) as archive:
        info = _read_info(archive, p)
        blob = read_member(
            archive, TENSORS_ENTRY, MAX_TENSORS_BYTES, where, safetensors_head(f"{where}: entry {TENSORS_ENTRY!r}")
        )
    header, _ = safetensors_header(blob, f"{where}: entry {TENSORS_ENTRY!r}")
    settings = f"{where}: {INFO_ENTRY}"
    algorithm, algorithm_kwargs = algorithm_from_record(info.algorithm, settings)
    policy, policy_kwargs = policy_from_record(info.policy, settings, info.config)
    env = ReqibaEnv(info.config)
    # Built on the meta device first (no storage): it must fit the budget, and its state dict must be the
    # file's (so the networks built next hold exactly the bytes of the file's tensors).
    try:
        meta = meta_policy(policy, env.observation_space, env.action_space, policy_kwargs)
    except ReqibaError as err:
        raise ModelFileError(f"{settings}: {err}") from None
    try:  # the size first: settings describing gigabytes are named as such, not as a mismatch of names
        check_bytes(module_bytes(meta), MEMORY_BUDGET_BYTES, settings)
        check_optimizer(policy_kwargs, settings)
    except ReqibaError as err:
        raise ModelFileError(str(err)) from None
    _check_header(meta, header, f"{where}: entry {TENSORS_ENTRY!r}")
    del meta
    try:
        model: Any = algorithm(  # Any: it carries the scenario attributes set below
            policy, env, policy_kwargs=policy_kwargs, device=device,
            replay_memory_budget=MEMORY_BUDGET_BYTES,
            **algorithm_kwargs,
        )  # fmt: skip
    except (TypeError, ValueError, AssertionError, RuntimeError, NotImplementedError, KeyError) as err:
        raise ModelFileError(f"{settings}: the settings do not build a model: {cut(str(err), 150)}") from None
    _set_tensors(model.policy, header, blob, f"{where}: entry {TENSORS_ENTRY!r}")
    _probe(model, env, where)
    model.reqiba_config = info.config.to_dict()
    model.reqiba_interference = info.interference
    return model, info


def _set_tensors(policy: Any, header: Mapping[str, tuple[str, tuple[int, ...]]], blob: bytes, where: str) -> None:
    """Set the file's tensors into the policy's own state dict: the same names, dtypes and shapes, finite."""
    import torch as th
    from safetensors.torch import load

    _check_header(policy, header, where)
    try:
        tensors = load(blob)
    except Exception as err:  # safetensors' own error types
        raise ModelFileError(f"{where} is damaged ({cut(str(err), 150)})") from None
    bad = sorted(k for k, v in tensors.items() if v.is_floating_point() and not bool(th.isfinite(v).all()))
    if bad:
        raise ModelFileError(f"{where} has non-finite values in {shorten(bad)}")
    policy.load_state_dict(tensors, strict=True)
    for net in (policy.q_net, policy.q_net_target):
        try:
            getattr(net.features_extractor, "check_ipnn_loaded", lambda: None)()
        except ValueError as err:
            raise ModelFileError(f"{where}: {err}") from None


def _check_header(policy: Any, header: Mapping[str, tuple[str, tuple[int, ...]]], where: str) -> None:
    """Refuse tensors whose names, dtypes and shapes are not the policy's state dict (a meta-device one will do)."""
    expected = {k: (_DTYPE_NAMES.get(str(v.dtype).removeprefix("torch."), str(v.dtype)), tuple(v.shape))
                for k, v in policy.state_dict().items()}  # fmt: skip
    if dict(header) != expected:
        missing, unexpected = sorted(set(expected) - set(header)), sorted(set(header) - set(expected))
        problems = ([f"missing {missing}"] if missing else []) + ([f"unexpected {unexpected}"] if unexpected else [])
        problems += [f"{k} is {header[k]}, expected {v}" for k, v in expected.items() if header.get(k, v) != v]
        need = module_bytes(policy)
        held = sum(SAFETENSORS_DTYPES.get(dtype, 1) * math.prod(shape) for dtype, shape in header.values())
        size = (
            f" (networks of {need} bytes, the file's tensors {held}: refused before building them)"
            if need > held
            else ""
        )
        raise ModelFileError(
            f"{where} does not match the model its settings build{size}: {cut('; '.join(problems), 100)}"
        )


def _probe(model: Any, env: Any, where: str) -> None:
    """Refuse a model whose Q-values on an observation of its space (drawn with seed 0) are not finite."""
    import torch as th

    space = env.observation_space
    space.seed(0)
    with th.no_grad():
        q = model.q_net(model.policy.obs_to_tensor(space.sample())[0])
    if not bool(th.isfinite(q).all()):
        raise ModelFileError(f"{where}: its Q-values on an observation of its space are not finite: damaged weights")
