"""The IPNN weights file format: the one reader, writer and checker (torch-free).

A weights file is a safetensors file (no pickle) holding the network's tensors and string
metadata:

- ``format`` = :data:`WEIGHTS_FORMAT`, ``version`` = :data:`WEIGHTS_VERSION`;
- ``architecture``: JSON ``{"features": ..., "bs_height_m": ..., "hidden_sizes": [...], "activations": [...]}``
  (the input feature set of :data:`FEATURE_SETS`, the BS height its elevation feature uses or null,
  and the hidden layers);
- ``config``: JSON of the full :class:`~reqiba_sb3.config.ReqibaConfig` of the training trials;
- ``training``: JSON training record (settings, seed, dataset, held-out errors, timings).

The tensors are those of the torch module :class:`reqiba_sb3.policies.IPNN` (its
``state_dict``): ``net.<2k>.weight`` (out, in) and ``net.<2k>.bias`` (out,) of the k-th linear
layer, the feature scaling ``input_shift``/``input_scale`` (:data:`N_FEATURES`,) and the output
scaling ``output_shift``/``output_scale`` (scalars). :func:`read_weights` checks the format tag,
the version, the architecture, the tensor names, shapes and dtypes against it and that every
value is finite; :func:`check_config` compares the training config with a scenario on
:data:`CHANNEL_FIELDS`. Both the torch module and :class:`reqiba_sb3.ipnn.inference.NumpyIPNN`
read files through this module. Every error is an :class:`IPNNWeightsError` (a
:class:`~reqiba_sb3.common.errors.ReqibaFileError`) that names the file, the problem and what is allowed.

A file is read within :data:`MAX_WEIGHTS_BYTES` and its tensors' names, dtypes and shapes are
checked against its architecture from the safetensors header, before any tensor is allocated
(:mod:`reqiba_sb3.common.file_reading`). Weights embedded in a model file are never written to disk:
:func:`register_embedded` checks them and keeps them in memory under a reference
``embedded-sha256:<digest of the bytes>``, which ``ipnn_weights`` may then name like a path.

This module imports neither torch nor the dataset generator.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np
from numpy.typing import NDArray
from safetensors.numpy import load, save_file

from reqiba_sb3.common.errors import ReqibaFileError, ReqibaValueError, shorten
from reqiba_sb3.common.file_reading import (
    MAX_METADATA_DEPTH,
    parse_json,
    read_bytes,
    safetensors_header,
    shown_path,
)
from reqiba_sb3.common.files import atomic_write
from reqiba_sb3.config import ReqibaConfig

#: Format tag and version of the metadata (a file of another version is refused).
WEIGHTS_FORMAT = "reqiba-ipnn-weights"
WEIGHTS_VERSION = "2"  # 2: feature sets ("elevation" added) in the architecture; 1 files are refused
#: File name of the shipped weights inside ``reqiba_sb3/policies/weights``.
DEFAULT_WEIGHTS_NAME = "ipnn_default.safetensors"
#: The command that writes weights files.
TRAIN_COMMAND = "reqiba ipnn-train"
#: What a weights file may be, for error messages.
ALLOWED_FILES = f'None (the shipped file) or a file written by "{TRAIN_COMMAND}"'
#: Largest weights file read (bytes, ours: the shipped network's file is 11 KB).
MAX_WEIGHTS_BYTES = 64 * 2**20
#: Prefix of the ``ipnn_weights`` value naming weights held in memory (:func:`register_embedded`).
EMBEDDED_PREFIX = "embedded-sha256:"
#: safetensors dtypes of the tensors a weights file may hold.
_FLOAT_DTYPES = ("F16", "F32", "F64")

#: Layer sizes and activations of the paper's IPNN (Section IV.C.1): 3 -> 10 -> 20 -> 20 (tanh) -> 1;
#: the 10- and 20-unit layers before the tanh one are linear (Keras' default activation).
PAPER_HIDDEN_SIZES: tuple[int, ...] = (10, 20, 20)
PAPER_ACTIVATIONS: tuple[str, ...] = ("linear", "linear", "tanh")
#: Activations a hidden layer may have.
ACTIVATION_NAMES: tuple[str, ...] = ("linear", "tanh", "relu")

#: Config fields that define the learnt function (distance, LoS, height) -> power. Other fields
#: (densities, beamwidth, ...) change which interferers are seen, not the power of each.
CHANNEL_FIELDS: tuple[str, ...] = (
    "bs_power_w",
    "near_field_loss_db",
    "bs_antenna_elements",
    "bs_height_m",
    "alpha_los",
    "alpha_nlos",
)

#: Input feature sets: the network's inputs are always (horizontal distance r, LoS flag, UAV height
#: h); a feature set is the fixed transform of them that the layers see (before the fitted affine
#: scaling, which is ours too: the paper does not say how its inputs are scaled).
#:
#: - ``"paper"``: the paper's inputs as they are: ``log10(1 + r / 1 m)``, LoS, ``h`` (m).
#: - ``"elevation"`` (ours, the default): ``log10(1 + d / 1 m)`` with the 3-D distance
#:   ``d = sqrt(r^2 + (h - h_bs)^2)``, LoS, and the elevation ``|phi| = atan2(|h - h_bs|, r)`` (rad),
#:   ``h_bs`` being the BS height of the training config. The received power is a function of
#:   ``d`` (path loss) and ``|phi|`` (the BS array gain) only, so the layers need not learn that
#:   geometry; with the paper's inputs even a wider network misses the side lobes near the UAV.
FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "elevation": ("log10(1 + d / 1 m), d = sqrt(r^2 + (h - h_bs)^2)", "los", "atan2(|h - h_bs|, r) (rad)"),
    "paper": ("log10(1 + r / 1 m)", "los", "h (m)"),
}
DEFAULT_FEATURES = "elevation"
#: Features per sample (the same for every feature set).
N_FEATURES = 3
#: Reference distance of the log-distance feature (m).
DISTANCE_REF_M = 1.0
#: Feature sets that use the BS height (stored in the architecture as ``bs_height_m``).
USES_BS_HEIGHT: frozenset[str] = frozenset({"elevation"})

#: Default hidden layers (ours): 3 -> 32 -> 32 -> 1, tanh. With the elevation features the paper's
#: 10-20-20 network (one 20-unit tanh layer) met the accuracy targets on two seeds of three, but the
#: default seed stopped at 1.86 dB in a band below 300 m (target 1.5 dB); two 32-unit tanh layers
#: met them on every seed tried, with 0.3-0.4 dB there (docs/ipnn.md, "The network").
DEFAULT_HIDDEN_SIZES: tuple[int, ...] = (32, 32)
DEFAULT_ACTIVATIONS: tuple[str, ...] = ("tanh", "tanh")
#: Named architectures (``reqiba ipnn-train --architecture``).
ARCHITECTURE_PRESETS: dict[str, dict[str, Any]] = {
    "default": {"features": DEFAULT_FEATURES, "hidden_sizes": DEFAULT_HIDDEN_SIZES, "activations": DEFAULT_ACTIVATIONS},
    "paper": {"features": "paper", "hidden_sizes": PAPER_HIDDEN_SIZES, "activations": PAPER_ACTIVATIONS},
}
#: Scaling tensors and their shapes (the same for every architecture).
SCALING_SHAPES: dict[str, tuple[int, ...]] = {
    "input_shift": (N_FEATURES,),
    "input_scale": (N_FEATURES,),
    "output_shift": (),
    "output_scale": (),
}

FloatArray = NDArray[np.float32]


class IPNNWeightsError(ReqibaFileError):
    """A weights file that is missing, unreadable, or does not match what is asked of it.

    :param message: the full message (names the file, the problem and what is allowed).
    :param path: the file.
    :param problem: the message without the file name prefix.
    """

    def __init__(self, message: str, path: Path | None = None, problem: str | None = None) -> None:
        super().__init__(message)
        self.path = path
        self.problem = problem if problem is not None else message


def _error(path: Path, problem: str, allowed: str | None = ALLOWED_FILES) -> IPNNWeightsError:
    """``IPNN weights file '<path>' <problem>; allowed: <allowed>`` (no suffix when ``allowed`` is None)."""
    text = problem if allowed is None else f"{problem}; allowed: {allowed}"
    return IPNNWeightsError(f"IPNN weights file '{path}' {text}", path=path, problem=text)


def default_weights_path() -> Path:
    """Path of the IPNN weights shipped inside the package (``reqiba_sb3/policies/weights``).

    Resolved from the top-level package, so that torch-free callers do not import ``reqiba_sb3.policies``.
    """
    return Path(str(resources.files("reqiba_sb3") / "policies" / "weights" / DEFAULT_WEIGHTS_NAME))


# ---------------------------------------------------------------------- architecture
def check_architecture(
    hidden_sizes: Sequence[int],
    activations: Sequence[str],
    features: str = DEFAULT_FEATURES,
    bs_height_m: float | None = None,
) -> dict[str, Any]:
    """Validate an architecture; return ``{"features", "bs_height_m", "hidden_sizes", "activations"}``.

    :param hidden_sizes: units of each hidden layer (integers >= 1, at least one layer).
    :param activations: one name from :data:`ACTIVATION_NAMES` per hidden layer.
    :param features: a key of :data:`FEATURE_SETS`.
    :param bs_height_m: the BS height (m) of the elevation features; must be None for the others.
    :raises ValueError: naming the argument and what is allowed.
    """
    if not isinstance(features, str) or features not in FEATURE_SETS:
        raise ReqibaValueError(f"features={shorten(features)} is invalid: allowed values are {list(FEATURE_SETS)}")
    if features in USES_BS_HEIGHT:
        if not _finite_nonnegative(bs_height_m):
            raise ReqibaValueError(
                f"bs_height_m={shorten(bs_height_m)} is invalid: the {features!r} features need the BS height, "
                "a finite number >= 0 (m)"
            )
        height: float | None = float(bs_height_m)
    elif bs_height_m is not None:
        raise ReqibaValueError(
            f"bs_height_m={shorten(bs_height_m)} is invalid: the {features!r} features use none (None)"
        )
    else:
        height = None
    try:
        sizes = list(hidden_sizes)
        acts = list(activations)
    except TypeError:
        raise ReqibaValueError(
            f"hidden_sizes={shorten(hidden_sizes)}, activations={shorten(activations)} are invalid: expected two "
            "sequences"
        ) from None
    if not sizes or any(isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 1 for s in sizes):
        raise ReqibaValueError(f"hidden_sizes={shorten(hidden_sizes)} is invalid: expected one or more integers >= 1")
    if len(acts) != len(sizes) or any(not isinstance(a, str) or a not in ACTIVATION_NAMES for a in acts):
        raise ReqibaValueError(
            f"activations={shorten(activations)} is invalid: expected {len(sizes)} names from {list(ACTIVATION_NAMES)}"
        )
    return {
        "features": features,
        "bs_height_m": height,
        "hidden_sizes": [int(s) for s in sizes],
        "activations": [str(a) for a in acts],
    }


def _finite_nonnegative(x: Any) -> TypeGuard[int | float]:
    if isinstance(x, bool) or not isinstance(x, int | float):
        return False
    try:
        return math.isfinite(x) and x >= 0.0
    except OverflowError:  # an int too large for a float
        return False


def architecture_from(spec: object) -> dict[str, Any]:
    """:func:`check_architecture` of a mapping with the keys of :attr:`IPNN.architecture
    <reqiba_sb3.policies.IPNN.architecture>` (``features`` and ``bs_height_m`` optional): the one
    reading of an architecture record (weights files, the record a saved policy carries).

    :raises ValueError: a missing key or an invalid value, named.
    """
    if not isinstance(spec, Mapping):
        raise ReqibaValueError(f"architecture={shorten(spec)} is invalid: expected a mapping")
    missing = [k for k in ("hidden_sizes", "activations") if k not in spec]
    if missing:
        raise ReqibaValueError(f"architecture={shorten(dict(spec))} lacks {missing}")
    return check_architecture(
        spec["hidden_sizes"], spec["activations"], spec.get("features", DEFAULT_FEATURES), spec.get("bs_height_m")
    )


def linear_names(n_hidden: int) -> list[tuple[str, str]]:
    """(weight, bias) tensor names of the ``n_hidden + 1`` linear layers, input to output.

    The torch module is ``Sequential(Linear, act, Linear, act, ..., Linear)``, so the k-th linear
    layer is entry ``2k``.
    """
    return [(f"net.{2 * k}.weight", f"net.{2 * k}.bias") for k in range(n_hidden + 1)]


def expected_shapes(architecture: Mapping[str, Any]) -> dict[str, tuple[int, ...]]:
    """Tensor names and shapes of a weights file of this architecture."""
    sizes = [int(s) for s in architecture["hidden_sizes"]]
    shapes: dict[str, tuple[int, ...]] = {}
    width = N_FEATURES
    for (w, b), out in zip(linear_names(len(sizes)), [*sizes, 1], strict=True):
        shapes[w], shapes[b] = (out, width), (out,)
        width = out
    return {**shapes, **SCALING_SHAPES}


# ---------------------------------------------------------------------- reading
@dataclass(frozen=True)
class IPNNWeights:
    """The validated content of a weights file.

    :param path: the file.
    :param architecture: ``{"features", "bs_height_m", "hidden_sizes", "activations"}``.
    :param tensors: name -> float32 array (read-only), exactly :func:`expected_shapes`.
    :param config: the training config as stored (a ``ReqibaConfig.to_dict()``).
    :param training: the training record.
    """

    path: Path
    architecture: dict[str, Any]
    tensors: dict[str, FloatArray]
    config: dict[str, Any]
    training: dict[str, Any]

    @property
    def metadata(self) -> dict[str, Any]:
        """``{**training, "path", "architecture", "config"}``: what ``IPNN.metadata`` holds (a training
        record cannot override the file's own keys)."""
        return {**self.training, "path": str(self.path), "architecture": self.architecture, "config": self.config}

    def layers(self) -> list[tuple[FloatArray, FloatArray, str]]:
        """(weight (out, in), bias (out,), activation) of each linear layer; the last is ``"linear"``."""
        acts = [*self.architecture["activations"], "linear"]
        names = linear_names(len(self.architecture["hidden_sizes"]))
        return [(self.tensors[w], self.tensors[b], a) for (w, b), a in zip(names, acts, strict=True)]


def _check_tensors(path: Path, architecture: dict[str, Any], found: Mapping[str, tuple[str, tuple[int, ...]]]) -> None:
    """The (dtype, shape) of each tensor of a file's header against its architecture."""
    expected = expected_shapes(architecture)
    shapes = {k: shape for k, (_, shape) in found.items()}
    if expected != shapes:
        missing = sorted(set(expected) - set(shapes))
        unexpected = sorted(set(shapes) - set(expected))
        wrong = sorted(k for k in set(expected) & set(shapes) if expected[k] != shapes[k])
        details = [f"missing tensors {missing}"] if missing else []
        details += [f"unexpected tensors {shorten(unexpected)}"] if unexpected else []
        details += [f"{k} has shape {shorten(shapes[k])}, expected {expected[k]}" for k in wrong]
        raise _error(
            path,
            f"does not match its architecture {architecture}: " + ", ".join(details),
            f"the tensors {sorted(expected)} with the shapes of that architecture, {ALLOWED_FILES}",
        )
    not_float = sorted(f"{k} ({dtype})" for k, (dtype, _) in found.items() if dtype not in _FLOAT_DTYPES)
    if not_float:
        raise _error(path, f"has non-floating tensors {not_float}", "float32 tensors, " + ALLOWED_FILES)


def _json_field(path: Path, meta: Mapping[str, str], key: str, default: str | None = None) -> Any:
    text = meta.get(key, default)
    if text is None:
        raise _error(path, f"has no {key!r} metadata")
    try:
        return parse_json(text, "it", depth=MAX_METADATA_DEPTH)
    except ReqibaFileError as exc:
        raise _error(path, f"has invalid {key!r} metadata ({exc})") from None


def _read_file(path: Path) -> bytes:
    if not os.path.lexists(path):  # anything else (a directory, a FIFO, /proc, /dev): the reader's reason
        raise _error(path, "does not exist")
    try:
        return read_bytes(path, MAX_WEIGHTS_BYTES, "IPNN weights file")
    except ReqibaFileError as err:  # over the limit, not a regular file, unreadable: the reader's reason
        text, prefix = str(err), f"IPNN weights file {shown_path(path)} "
        raise _error(path, text.removeprefix(prefix)) from None


def _parse(blob: bytes, path: Path, architecture: Mapping[str, Sequence[Any]] | None) -> IPNNWeights:
    """The checked content of a weights file's bytes (``path`` names it in messages)."""
    try:
        header, meta = safetensors_header(blob, "it")
    except ReqibaFileError as exc:
        raise _error(path, f"({len(blob)} bytes) is truncated or not a safetensors file ({exc})") from None
    if meta.get("format") != WEIGHTS_FORMAT:
        raise _error(
            path,
            f"is not an IPNN weights file: metadata format is {shorten(meta.get('format'))}, "
            f"expected {WEIGHTS_FORMAT!r}",
        )
    if meta.get("version") != WEIGHTS_VERSION:
        raise _error(
            path,
            f"has version {shorten(meta.get('version'))}, this code reads version {WEIGHTS_VERSION!r} "
            f'(retrain it with "{TRAIN_COMMAND}")',
        )
    arch_meta = _json_field(path, meta, "architecture")
    file_config = _json_field(path, meta, "config")
    training = _json_field(path, meta, "training", "{}")
    try:
        arch = architecture_from(arch_meta)
    except ValueError as exc:
        raise _error(path, f"has invalid architecture metadata {shorten(arch_meta)}: {exc}") from None
    if not isinstance(file_config, dict) or not isinstance(training, dict):
        raise _error(path, "has invalid metadata: 'config' and 'training' must be JSON objects")
    if arch["bs_height_m"] is not None and file_config.get("bs_height_m") != arch["bs_height_m"]:
        raise _error(
            path,
            f"is inconsistent: its {arch['features']!r} features use bs_height_m={arch['bs_height_m']!r} but it "
            f"was trained with bs_height_m={shorten(file_config.get('bs_height_m'))}",
        )
    _check_wanted(path, arch, architecture)
    _check_tensors(path, arch, header)
    try:
        tensors = load(blob)
    except Exception as exc:  # safetensors raises its own error types for what the header check let through
        raise _error(path, f"({len(blob)} bytes) is truncated or not a safetensors file ({exc})") from None
    bad = sorted(k for k, v in tensors.items() if not bool(np.isfinite(v).all()))
    if bad:
        raise _error(path, f"has non-finite values in {bad}", "finite weights only, " + ALLOWED_FILES)
    arrays: dict[str, FloatArray] = {}
    for name, value in tensors.items():
        array = np.array(value, dtype=np.float32, order="C")  # (ascontiguousarray would make scalars 1-d)
        array.setflags(write=False)
        arrays[name] = array
    return IPNNWeights(path, arch, arrays, file_config, training)


def _check_wanted(path: Path, arch: dict[str, Any], architecture: Mapping[str, Sequence[Any]] | None) -> None:
    if architecture is not None:
        wanted = {k: (list(v) if isinstance(v, tuple | list) else v) for k, v in architecture.items()}
        if any(arch.get(k) != v for k, v in wanted.items()):
            raise _error(path, f"has another architecture: {arch}", f"a file of the architecture {wanted}")


#: Weights embedded in model files, checked, and their bytes, by ``ipnn_weights`` reference (:func:`register_embedded`).
_EMBEDDED: dict[str, tuple[IPNNWeights, bytes]] = {}


def register_embedded(blob: bytes, source: str) -> str:
    """Check weights embedded in a model file and keep them in memory (never on disk).

    :param blob: the weights file's bytes.
    :param source: where they come from, for messages (e.g. ``model file m.zip, entry ...``).
    :return: ``embedded-sha256:<hex digest of blob>``, a value of ``ipnn_weights`` that
        :func:`read_weights` (and so every reader of weights) resolves to them in this process.
    :raises IPNNWeightsError: the bytes are not a valid weights file (naming ``source``).
    """
    ref = EMBEDDED_PREFIX + hashlib.sha256(blob).hexdigest()
    if ref not in _EMBEDDED:
        weights = _parse(blob, Path(source), None)
        _EMBEDDED[ref] = (dataclasses.replace(weights, path=Path(ref)), bytes(blob))
    return ref


def weights_bytes(path: str | os.PathLike[str] | None) -> bytes:
    """The bytes of the weights ``ipnn_weights`` names (a file, None for the shipped one, or an
    ``embedded-sha256:...`` reference), checked as :func:`read_weights` checks them.

    :raises IPNNWeightsError: as :func:`read_weights`.
    """
    if path is not None and os.fspath(path).startswith(EMBEDDED_PREFIX):
        read_weights(path)
        return _EMBEDDED[os.fspath(path)][1]
    p = default_weights_path() if path is None else Path(path)
    blob = _read_file(p)
    _parse(blob, p, None)
    return blob


def read_weights(
    path: str | os.PathLike[str] | None = None,
    config: ReqibaConfig | Mapping[str, Any] | None = None,
    architecture: Mapping[str, Sequence[Any]] | None = None,
) -> IPNNWeights:
    """Read and validate a weights file (at most :data:`MAX_WEIGHTS_BYTES`).

    :param path: the ``.safetensors`` file; ``None`` means :func:`default_weights_path`; an
        ``embedded-sha256:...`` reference names weights of a loaded model (:func:`register_embedded`).
    :param config: if given, the file's training config must match it on :data:`CHANNEL_FIELDS`
        (:func:`check_config`).
    :param architecture: if given (a mapping with some of the keys ``features``, ``bs_height_m``,
        ``hidden_sizes``, ``activations``), the file must have these values (keys not given are not
        compared).
    :raises IPNNWeightsError: the file is missing, too large, truncated/unreadable, not IPNN weights,
        of another version or architecture, has tensors that do not match its architecture,
        non-finite values, or was trained for another config.
    """
    if path is not None and os.fspath(path).startswith(EMBEDDED_PREFIX):
        ref = os.fspath(path)
        if ref not in _EMBEDDED:
            raise _error(Path(ref), "names weights of a model file not loaded in this process", allowed=None)
        weights = _EMBEDDED[ref][0]
        _check_wanted(weights.path, weights.architecture, architecture)
    else:
        p = default_weights_path() if path is None else Path(path)
        weights = _parse(_read_file(p), p, architecture)
    if config is not None:
        check_config(weights.path, weights.config, config)
    return weights


# ---------------------------------------------------------------------- config check
def config_mismatch(
    file_config: Mapping[str, Any], config: ReqibaConfig | Mapping[str, Any]
) -> list[tuple[str, Any, Any]]:
    """``(field, value in the file, value wanted)`` for each of :data:`CHANNEL_FIELDS` that differs.

    :param file_config: the training config stored in a weights file.
    :param config: the scenario (a ``ReqibaConfig`` or a mapping of its fields).
    """
    wanted = config.to_dict() if isinstance(config, ReqibaConfig) else ReqibaConfig.from_dict(config).to_dict()
    diffs = []
    for name in CHANNEL_FIELDS:
        have, want = file_config.get(name), wanted[name]
        try:
            same = have is not None and math.isclose(float(have), float(want), rel_tol=1e-9, abs_tol=0.0)
        except (TypeError, ValueError):
            same = False
        if not same:
            diffs.append((name, have, want))
    return diffs


def _train_hint(config: ReqibaConfig | Mapping[str, Any]) -> str:
    """How to get weights for ``config``'s channel: the command and the value to pass."""
    cfg = config if isinstance(config, ReqibaConfig) else ReqibaConfig.from_dict(config)
    default = ReqibaConfig()
    changed = [(n, getattr(cfg, n)) for n in CHANNEL_FIELDS if getattr(cfg, n) != getattr(default, n)]
    if not changed:
        return (
            f"use the shipped file (ipnn_weights=None, trained for this channel) or train matching weights with "
            f'"{TRAIN_COMMAND} --out ipnn_default_channel.safetensors"'
        )
    sets = " ".join(f"--set {n}={v!r}" for n, v in changed)
    name = "ipnn_" + "_".join(f"{n}{v:g}" for n, v in changed) + ".safetensors"
    return f'train matching weights with "{TRAIN_COMMAND} {sets} --out {name}" and pass ipnn_weights={name}'


_MISMATCH = "was trained for another config: "


def check_config(
    path: str | os.PathLike[str], file_config: Mapping[str, Any], config: ReqibaConfig | Mapping[str, Any]
) -> None:
    """Raise :class:`IPNNWeightsError` if the file was trained for another channel than ``config``.

    :param path: the file (for the message).
    :param file_config: its stored training config.
    :param config: the scenario it is meant for.
    """
    diffs = config_mismatch(file_config, config)
    if diffs:
        have = ", ".join(f"{n}={h!r}" for n, h, _ in diffs)
        want = ", ".join(f"{n}={w!r}" for n, _, w in diffs)
        raise _error(
            Path(path),
            f"{_MISMATCH}trained for {have}, the scenario has {want}: {_train_hint(config)}",
            allowed=None,
        )


def check_weights_file(
    path: str | os.PathLike[str] | None,
    config: ReqibaConfig | Mapping[str, Any] | None = None,
    field: str = "ipnn_weights",
) -> IPNNWeights:
    """Validate the weights file named by a config field (and, if given, its match with ``config``).

    :param path: the field's value: a file, or ``None`` for the shipped file.
    :param config: the scenario the weights are for (compared on :data:`CHANNEL_FIELDS`).
    :param field: the field's name, for the message.
    :return: the validated weights.
    :raises IPNNWeightsError: a ``ValueError`` whose message starts with ``<field>='<path>': `` (or
        ``<field>=None (the shipped file '<path>'): ``), then says what is wrong and what is allowed.
    """
    try:
        return read_weights(path, config=config)
    except IPNNWeightsError as err:
        raise as_field_error(err, path, field) from None


def as_field_error(
    err: IPNNWeightsError, path: str | os.PathLike[str] | None, field: str = "ipnn_weights"
) -> IPNNWeightsError:
    """The error ``err`` of a file given as a config field, re-worded as :func:`check_weights_file` words it.

    :param err: an error of :func:`read_weights` or :func:`check_config`.
    :param path: the field's value (``None`` for the shipped file).
    :param field: the field's name.
    """
    if path is None:
        shown = f"{field}=None (the shipped file '{default_weights_path()}'):"
    else:
        shown = f"{field}={str(path)!r}:"
    problem = err.problem
    if problem.startswith(_MISMATCH):
        problem = problem.removeprefix(_MISMATCH)
    return IPNNWeightsError(f"{shown} {problem}", path=err.path, problem=problem)


# ---------------------------------------------------------------------- writing
def write_weights(
    path: str | os.PathLike[str],
    tensors: Mapping[str, np.ndarray],
    architecture: Mapping[str, Any],
    config: ReqibaConfig,
    training: Mapping[str, Any],
) -> Path:
    """Write a weights file (atomically: temporary file, then ``os.replace``).

    :param path: destination (``.safetensors``).
    :param tensors: name -> array, exactly :func:`expected_shapes` of ``architecture``.
    :param architecture: ``{"features", "bs_height_m", "hidden_sizes", "activations"}``.
    :param config: scenario configuration of the training data.
    :param training: JSON-friendly record (seed, dataset size, held-out errors, ...).
    :raises ValueError: tensors that do not match the architecture, or elevation features whose BS
        height is not the config's.
    """
    arch = architecture_from(architecture)
    if arch["bs_height_m"] is not None and arch["bs_height_m"] != config.bs_height_m:
        raise ReqibaValueError(
            f"the network's {arch['features']!r} features use bs_height_m={arch['bs_height_m']!r} but the "
            f"config has bs_height_m={config.bs_height_m!r}: build the network with the config's BS height"
        )
    arrays = {k: np.array(v, order="C") for k, v in tensors.items()}
    expected = expected_shapes(arch)
    found = {k: tuple(v.shape) for k, v in arrays.items()}
    if found != expected:
        raise ReqibaValueError(f"tensors {found} do not match the architecture {arch}: expected {expected}")
    metadata = {
        "format": WEIGHTS_FORMAT,
        "version": WEIGHTS_VERSION,
        "architecture": json.dumps(arch),
        "config": json.dumps(config.to_dict()),
        "training": json.dumps(dict(training)),
    }
    return atomic_write(path, lambda tmp: save_file(arrays, tmp, metadata=metadata))
