"""Torch-free IPNN inference: the network of a weights file evaluated with NumPy.

:class:`NumpyIPNN` computes what :class:`reqiba_sb3.policies.IPNN` computes (same feature
transform, same layers), from the same safetensors file (read and checked by
:mod:`reqiba_sb3.ipnn.weights`), in float32 like the torch module, so the two agree to float32
precision (tested). It is what the environment uses (the env must not import torch), e.g. to
predict every BS's directional SINR at each reset.

Speed: consecutive linear layers (the paper's 10- and 20-unit layers have no activation) are
composed into one affine map and the output scaling is folded into the last one, once, when the
file is read; :func:`load_numpy_ipnn` memoises the network per file version, so calling it at every
reset costs a ``stat``. ``bench/ipnn_extractor_cost.py`` times one reset's 12 500 links.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.common.errors import ReqibaFileError, ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.ipnn.weights import (
    DISTANCE_REF_M,
    EMBEDDED_PREFIX,
    N_FEATURES,
    IPNNWeights,
    IPNNWeightsError,
    as_field_error,
    check_config,
    default_weights_path,
    read_weights,
)

FloatArray = NDArray[np.float64]
_F32 = np.float32


def _tanh(x: NDArray[np.float32]) -> NDArray[np.float32]:
    return np.tanh(x, out=x)


def _relu(x: NDArray[np.float32]) -> NDArray[np.float32]:
    return np.maximum(x, 0.0, out=x)


_ACTIVATIONS = {"tanh": _tanh, "relu": _relu}
#: Entries per row of the view in which :func:`_add_bias` adds a layer's bias.
_BIAS_ROW = 4096


def _add_bias(x: NDArray[np.float32], c: NDArray[np.float32]) -> None:
    """``x += c`` for x of shape (M, k) and c of shape (k,), in place: the same additions, done on a view of
    whole groups of x's rows as rows of about :data:`_BIAS_ROW` entries (c repeated), where NumPy's loops
    run long instead of k entries at a time."""
    m, k = x.shape
    reps = _BIAS_ROW // k if k else 0
    full = (m // reps) * reps if reps > 1 and x.flags.c_contiguous else 0
    if full:
        block = x[:full].reshape(-1, reps * k)  # a view (x is C-contiguous)
        block += np.tile(c, reps)
    x[full:] += c


def _matmul_in_blocks(x: NDArray[np.float32], a: NDArray[np.float32], block: int) -> NDArray[np.float32]:
    """``x @ a`` computed as one product per block of ``block`` rows of x (the rows of each block as in its own
    call, the same bits); ``block`` >= the rows of x: one product."""
    m = x.shape[0]
    if block >= m or block < 1:
        return x @ a
    out = np.empty((m, a.shape[1]), dtype=x.dtype)
    for b0 in range(0, m, block):
        out[b0 : b0 + block] = x[b0 : b0 + block] @ a
    return out


def _compose(weights: IPNNWeights) -> list[tuple[NDArray[np.float32], NDArray[np.float32], str]]:
    """Affine maps ``x -> x @ A + c`` (A: (in, out)) with the activation after each, applied to the
    scaled features.

    Runs of linear layers are multiplied out (in float64, then stored as float32) and the output
    scaling is folded into the last map. (The input scaling is not folded in: ``raw @ diag(1/scale)
    - shift/scale`` can cancel large terms in float32; measured in docs/benchmarks.md.)
    """
    a = np.eye(N_FEATURES)
    c = np.zeros(N_FEATURES)
    out: list[tuple[NDArray[np.float32], NDArray[np.float32], str]] = []
    for w, b, act in weights.layers():
        a = a @ w.astype(np.float64).T
        c = c @ w.astype(np.float64).T + b.astype(np.float64)
        if act != "linear":
            out.append((a.astype(_F32), c.astype(_F32), act))
            a, c = np.eye(w.shape[0]), np.zeros(w.shape[0])
    # Output layer (linear) with the output scaling: y = shift + scale * (x @ a + c).
    o_shift = float(weights.tensors["output_shift"])
    o_scale = float(weights.tensors["output_scale"])
    out.append(((a * o_scale).astype(_F32), (o_shift + o_scale * c).astype(_F32), "linear"))
    return out


class NumpyIPNN:
    """The IPNN of a weights file, evaluated with NumPy (float32 network, float64 results).

    Build it with :func:`load_numpy_ipnn` (memoised) or from validated weights.

    :param weights: the content of a weights file (:func:`reqiba_sb3.ipnn.weights.read_weights`).
    """

    def __init__(self, weights: IPNNWeights) -> None:
        self._weights = weights
        self._maps = _compose(weights)
        self._shift = weights.tensors["input_shift"]
        self._scale = weights.tensors["input_scale"]
        self._bs_height_m: float | None = weights.architecture["bs_height_m"]
        if weights.architecture["features"] not in ("paper", "elevation"):
            raise ReqibaFileError(f"features={weights.architecture['features']!r} has no NumPy implementation")

    @property
    def architecture(self) -> dict[str, Any]:
        """``{"features", "bs_height_m", "hidden_sizes", "activations"}`` of the file."""
        return {k: list(v) if isinstance(v, list) else v for k, v in self._weights.architecture.items()}

    @property
    def metadata(self) -> dict[str, Any]:
        """What ``IPNN.metadata`` holds: ``path``, ``architecture``, ``config`` and the training record."""
        return self._weights.metadata

    @property
    def path(self) -> Path:
        """The weights file."""
        return self._weights.path

    def check_config(self, config: ReqibaConfig | Mapping[str, Any]) -> None:
        """Raise ``IPNNWeightsError`` if the file was trained for another channel than ``config``."""
        check_config(self.path, self._weights.config, config)

    def power_dbm(self, distance_m: ArrayLike, los: ArrayLike, height_m: ArrayLike) -> FloatArray:
        """Predicted omni-equivalent received power (dBm), as ``IPNN.forward``.

        :param distance_m: horizontal BS-UAV distances (m), any shape.
        :param los: line-of-sight flags (1/0 or bool), broadcastable with ``distance_m``.
        :param height_m: UAV height(s) (m), broadcastable with ``distance_m``.
        :return: float64 array of the broadcast shape (dBm).
        :raises ValueError: a distance that is negative or not finite, or a height that is not finite.
        """
        return self._power_dbm(distance_m, los, height_m, None)

    def power_dbm_in_blocks(self, distance_m: ArrayLike, los: ArrayLike, height_m: ArrayLike, rows: int) -> FloatArray:
        """:meth:`power_dbm` of each block of ``rows`` consecutive rows (along the first axis) on its own: the
        same values, bit for bit, as one ``power_dbm`` call per block, with one matrix product per block and
        layer (whose rounding depends on the batch: OpenBLAS picks its kernel by size) and every elementwise
        operation (features, biases, activations) over all the blocks at once (ours; the look-ahead's points,
        :mod:`reqiba_sb3.envs.lookahead`).

        :param distance_m: horizontal distances (m), shape (M, ...); ``los`` and ``height_m`` broadcastable with it.
        :param rows: rows per block (>= 1); the last block may be shorter.
        :return: float64 array of the broadcast shape (dBm).
        """
        if isinstance(rows, bool) or not isinstance(rows, int) or rows < 1:
            raise ReqibaValueError(f"rows={rows!r} is invalid: allowed an integer >= 1 (rows per block)")
        return self._power_dbm(distance_m, los, height_m, rows)

    def _power_dbm(self, distance_m: ArrayLike, los: ArrayLike, height_m: ArrayLike, rows: int | None) -> FloatArray:
        """:meth:`power_dbm` (``rows`` None) or :meth:`power_dbm_in_blocks` (matrix products per ``rows`` rows)."""
        r, flag, h = np.broadcast_arrays(
            np.asarray(distance_m, dtype=np.float64),
            np.asarray(los, dtype=np.float64),
            np.asarray(height_m, dtype=np.float64),
        )
        if not bool(np.all(np.isfinite(r) & (r >= 0.0))):
            raise ReqibaValueError("distance_m must be finite and >= 0 m (found a negative, NaN or infinite distance)")
        if not bool(np.all(np.isfinite(h))):
            raise ReqibaValueError("height_m must be finite (found NaN or infinity)")
        shape = r.shape
        # float32 from here on, in the torch module's order of operations
        r, flag, h = (v.reshape(-1).astype(_F32) for v in (r, flag, h))
        if self._bs_height_m is None:  # the "paper" features
            features = (np.log10(_F32(1.0) + r / _F32(DISTANCE_REF_M)), flag, h)
        else:  # the "elevation" features
            dg = np.abs(h - _F32(self._bs_height_m))
            features = (np.log10(_F32(1.0) + np.hypot(r, dg) / _F32(DISTANCE_REF_M)), flag, np.arctan2(dg, r))
        # scaled one feature at a time (the same float32 operations as on the (M, 3) array, faster)
        x = np.empty((r.size, N_FEATURES), dtype=_F32)
        for k, feature in enumerate(features):
            x[:, k] = (feature - self._shift[k]) / self._scale[k]
        # the entries of each block of rows (its links) are consecutive in the flat arrays
        per_block = r.size if rows is None or not shape else rows * (r.size // shape[0] if shape[0] else 0)
        for a, c, act in self._maps:
            x = _matmul_in_blocks(x, a, per_block)
            _add_bias(x, c)
            if act != "linear":
                x = _ACTIVATIONS[act](x)
        return x[:, 0].astype(np.float64).reshape(shape)

    def power_w(self, distance_m: ArrayLike, los: ArrayLike, height_m: ArrayLike) -> FloatArray:
        """Predicted omni-equivalent received power (W); see :meth:`power_dbm`."""
        return 10.0 ** ((self.power_dbm(distance_m, los, height_m) - 30.0) / 10.0)

    def power_w_in_blocks(self, distance_m: ArrayLike, los: ArrayLike, height_m: ArrayLike, rows: int) -> FloatArray:
        """Predicted omni-equivalent received power (W) of each block of ``rows`` rows on its own, as one
        :meth:`power_w` call per block (bit for bit); see :meth:`power_dbm_in_blocks`."""
        return 10.0 ** ((self.power_dbm_in_blocks(distance_m, los, height_m, rows) - 30.0) / 10.0)

    def __repr__(self) -> str:
        return f"NumpyIPNN(path='{self.path}', architecture={self.architecture})"


@functools.lru_cache(maxsize=16)
def _load(path: str, mtime_ns: int, size: int, inode: int) -> NumpyIPNN:
    """One network per file version (the key changes when the file is rewritten)."""
    return NumpyIPNN(read_weights(path))


@functools.lru_cache(maxsize=16)
def _load_embedded(ref: str) -> NumpyIPNN:
    """The network of weights embedded in a loaded model file (:func:`~reqiba_sb3.ipnn.weights.register_embedded`)."""
    return NumpyIPNN(read_weights(ref))


def load_numpy_ipnn(
    path: str | os.PathLike[str] | None = None, config: ReqibaConfig | Mapping[str, Any] | None = None
) -> NumpyIPNN:
    """The NumPy IPNN of a weights file, memoised on (resolved path, mtime, size, inode).

    Repeated calls for an unchanged file return the same object; a rewritten file is read again.
    The config check (cheap) runs at every call.

    :param path: weights file; ``None`` means the shipped file; ``embedded-sha256:...`` the weights
        embedded in a model file loaded in this process.
    :param config: if given, the file's training config must match it on the channel fields.
    :raises IPNNWeightsError: (a ``ValueError``) starting with ``ipnn_weights='<path>': `` (see
        :func:`~reqiba_sb3.ipnn.weights.check_weights_file`), naming what is wrong (missing,
        corrupt, another format, version, architecture or channel) and what is allowed.
    """
    file = default_weights_path() if path is None else Path(path)
    try:
        if path is not None and os.fspath(path).startswith(EMBEDDED_PREFIX):
            net = _load_embedded(os.fspath(path))
        else:
            try:
                resolved = file.resolve()
                st = resolved.stat()
            except OSError:
                read_weights(file)  # raises the documented "does not exist" error
                raise
            net = _load(str(resolved), st.st_mtime_ns, st.st_size, st.st_ino)
        if config is not None:
            net.check_config(config)
    except IPNNWeightsError as err:
        raise as_field_error(err, path) from None
    return net


def check_scenario_weights(config: ReqibaConfig) -> None:
    """The IPNN weights file a scenario names must be readable, and, where the env predicts with it
    (``candidate_rule="predicted_sinr"`` or ``"lookahead"``, or ``lookahead_steps > 0``), trained for
    the scenario's channel. Run where the file is used: when the env is built, by ``make_model`` and
    by the command line before anything runs; memoised per file (:func:`load_numpy_ipnn`), so cheap
    after the first call.

    :param config: the scenario configuration (its ``ipnn_weights``, ``candidate_rule`` and
        ``lookahead_steps``).
    :raises IPNNWeightsError: as :func:`load_numpy_ipnn` (a ``ValueError`` naming ``ipnn_weights``).
    """
    env_uses_ipnn = config.candidate_rule.predicts or config.lookahead_steps > 0
    if not env_uses_ipnn and config.ipnn_weights is None:
        return  # nothing of this scenario needs the IPNN (the shipped file is checked by the tests)
    load_numpy_ipnn(config.ipnn_weights, config=config if env_uses_ipnn else None)
