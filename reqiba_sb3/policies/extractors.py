"""SB3 features extractor for the ``Reqiba-v0`` observation (paper Section IV.C; docs/model.md §12).

``ReqibaExtractor`` turns the Dict observation into the flat, normalised state vector the
Q-network sees. With ``interference="ipnn"`` (REQIBA) it embeds the frozen IPNN and computes the
interference vector i_zeta: the predicted power (W) of every real interferer of each candidate's
row, summed, then converted to dBm. The feature vector is, in this order::

    [ height, i_zeta (zeta), final_step, p_zeta (zeta), serving (zeta) ]

- ``height = (height_m - 150 m) / 150 m`` (the IPNN's 0-300 m range maps to [-1, 1]);
- ``i_zeta = (10*log10(max(I, 1e-18 W)) + 30 - (-75 dBm)) / 25 dB``: a row with no interferer
  has I = 0 W and sits at the documented floor ``INTERFERENCE_FLOOR_DBM = -150 dBm`` (feature -3),
  never NaN or -inf;
- ``p_zeta = (signal_power_dbm + 75 dBm) / 25 dB``; ``final_step`` and ``serving`` are 0/1.

These scalings are ours (``scaling="ours"``). ``scaling="authors"`` gives the state of the authors'
published code (``normaliseData`` in their ``REQIBAEvaluation.R``), which holds the same quantities:
``height = height_m / 300 m``, ``p_zeta = log10(P / 1 W) / 10``, ``i_zeta = log10((I + N) / 1 W) / 10``
with I the summed predicted interference and N the scenario's noise power (``noise_w``; they add it
before the logarithm), the one-hot serving candidate and the final-step flag unchanged.

With look-ahead (an observation space with ``candidate_lookahead_rate``, ``lookahead_steps`` K > 0;
ours, docs/lookahead.md) the vector ends with the look-ahead features of
:mod:`reqiba_sb3.policies.lookahead_features` (the slots' K predicted rates and the values of the best
K-step plans starting with each slot), in every interference mode; without that key the features are
exactly the paper's.

Ablations (the paper's Section VI): ``"none"`` drops i_zeta ("DDQN (No Int.)"); ``"raw"`` drops
i_zeta and appends F (interferer distances / 1000 m), L and the mask, flattened, with no IPNN
("DDQN (With Int.)"). Most of those 3 x zeta x xi entries are empty (zero): :meth:`compact_features`
gives the same vector without the columns that are zero in the whole batch, and the Q-networks of
:mod:`reqiba_sb3.policies.q_networks` feed only those to their first dense layer.

The IPNN is a frozen stage (see :mod:`reqiba_sb3.policies.frozen_stage`): :meth:`interference_dbm`
returns i_zeta in dBm, and an observation that carries it under :data:`PRECOMPUTED_KEY` skips the
IPNN (and needs none of the :attr:`frozen_keys`), with bit-identical features.

A saved policy rebuilds its extractor without the weights file: :attr:`ipnn_record` (architecture,
metadata and a SHA-256 of the IPNN's architecture and tensors, JSON) goes into the saved keyword
arguments as ``saved_ipnn``; the extractor then builds an IPNN of that architecture
(:meth:`IPNN.from_architecture <reqiba_sb3.policies.IPNN.from_architecture>`: layers, features
and BS height), the policy's state dict fills it, and the digest is checked before the IPNN first
runs (:meth:`check_ipnn_loaded`).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch.nn import functional as F

from reqiba_sb3.common.errors import ReqibaValueError, shorten
from reqiba_sb3.config import ReqibaConfig, field_defaults
from reqiba_sb3.config.variants import INTERFERENCE_MODES, check_interference
from reqiba_sb3.envs.observations import LOOKAHEAD_KEY
from reqiba_sb3.ipnn.network import IPNN, ipnn_digest
from reqiba_sb3.policies.frozen_stage import FEATURES_KEY, FROZEN_KEYS, PRECOMPUTED_KEY
from reqiba_sb3.policies.lookahead_features import lookahead_features

__all__ = [
    "FROZEN_KEYS",
    "INTERFERENCE_FLOOR_DBM",
    "INTERFERENCE_MODES",
    "PRECOMPUTED_KEY",
    "ReqibaExtractor",
    "ipnn_digest",
]

#: i_zeta value of a row whose interference is below 1e-18 W (in particular an empty row), dBm.
INTERFERENCE_FLOOR_DBM = -150.0
#: Log-domain normalisation of powers (dBm): feature = (dBm - POWER_SHIFT_DBM) / POWER_SCALE_DB.
POWER_SHIFT_DBM = -75.0
POWER_SCALE_DB = 25.0
#: Height normalisation: feature = (height_m - HEIGHT_SHIFT_M) / HEIGHT_SCALE_M.
HEIGHT_SHIFT_M = 150.0
HEIGHT_SCALE_M = 150.0
#: Distance normalisation of the "raw" variant: feature = distance_m / DISTANCE_SCALE_M.
DISTANCE_SCALE_M = 1000.0
#: Feature scalings: ours (the module docstring) or the authors' published code's.
SCALINGS = ("ours", "authors")
#: The authors' height normalisation: feature = height_m / AUTHORS_HEIGHT_SCALE_M.
AUTHORS_HEIGHT_SCALE_M = 300.0

_BASE_KEYS = ("height_m", "signal_power_dbm", "serving", "final_step")


def _log_power_w(power_w: torch.Tensor) -> torch.Tensor:
    """Watts to dBm with the :data:`INTERFERENCE_FLOOR_DBM` floor."""
    floor_w = 10.0 ** ((INTERFERENCE_FLOOR_DBM - 30.0) / 10.0)
    return 10.0 * torch.log10(power_w.clamp_min(floor_w)) + 30.0


_SHA256 = re.compile(r"[0-9a-f]{64}")


class ReqibaExtractor(BaseFeaturesExtractor):
    """Features extractor of REQIBA and its two ablations.

    :param observation_space: the ``Reqiba-v0`` Dict observation space (or one that also has, or
        has instead of the interferer matrices, :data:`PRECOMPUTED_KEY`).
    :param interference: ``"ipnn"`` (frozen IPNN -> i_zeta), ``"none"`` (no interference input) or
        ``"raw"`` (F, L and mask flattened, no IPNN): one of ``INTERFERENCE_MODES``.
    :param ipnn_weights: path of IPNN weights; ``None`` = the weights shipped with the package.
    :param config: optional ``ReqibaConfig.to_dict()`` of the environment; when given, the IPNN
        weights must have been trained for the same channel (see :meth:`IPNN.load`).
    :param saved_ipnn: the :attr:`ipnn_record` of a saved policy's extractor. Given, no weights
        file is read (``ipnn_weights`` and ``config`` are not used): the IPNN is built with the
        recorded architecture and metadata, and its tensors must then come from the saved policy's
        state dict (SB3's ``load`` does this); the recorded SHA-256 is checked before it first runs.
    :param handover_penalty: tau of the look-ahead plan values (used only with look-ahead); None:
        ``config["handover_penalty"]`` when ``config`` is given, else the paper's 0.5 (Table I).
    :param scaling: ``"ours"`` or ``"authors"`` (the module docstring); ``"authors"`` adds the noise power of
        ``config`` (Table I's ``noise_w`` when no config is given) to i_zeta.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        interference: Literal["ipnn", "none", "raw"] = "ipnn",
        ipnn_weights: str | None = None,
        config: Mapping[str, Any] | None = None,
        saved_ipnn: Mapping[str, Any] | None = None,
        handover_penalty: float | None = None,
        scaling: Literal["ours", "authors"] = "ours",
    ) -> None:
        check_interference(interference)
        if scaling not in SCALINGS:
            raise ReqibaValueError(f"scaling={shorten(scaling)} is invalid: allowed {list(SCALINGS)}")
        zeta, xi = _check_space(observation_space, interference)
        steps = _lookahead_steps(observation_space, zeta)
        dims = {"ipnn": 3 * zeta + 2, "none": 2 * zeta + 2, "raw": 2 * zeta + 2 + 3 * zeta * xi}
        super().__init__(observation_space, features_dim=dims[interference] + (steps + 2) * zeta * (steps > 0))
        self.interference = interference
        self.scaling = scaling
        #: Noise power (W) the authors' scaling adds to the interference.
        self.noise_w = float((config or {}).get("noise_w", ReqibaConfig().noise_w))
        self.n_candidates = zeta
        self.n_interferers = xi
        #: K of the observations' look-ahead rates (0: none, the paper's features).
        self.lookahead_steps = steps
        #: tau of the look-ahead plan values.
        self.handover_penalty = _handover_penalty(handover_penalty, config)
        self.ipnn: IPNN | None = None
        #: SHA-256 the IPNN's tensors must have before it runs (rebuilt from ``saved_ipnn``), else None.
        self._pending_digest: str | None = None
        if interference == "ipnn":
            if saved_ipnn is None:
                self.ipnn = IPNN.pretrained(ipnn_weights, config=config)
            else:
                self.ipnn, self._pending_digest = _ipnn_from_record(saved_ipnn)
        # the IPNN runs on observations that carry its inputs (a space may hold only its output, i_zeta)
        self._stage_inputs = self.ipnn is not None and all(k in observation_space.spaces for k in FROZEN_KEYS)
        #: Observation keys read only by the frozen stage (a reduced observation carries its output instead).
        self.frozen_keys: tuple[str, ...] = FROZEN_KEYS if self._stage_inputs else ()
        #: Every observation key :meth:`interference_dbm` reads (what its output is a function of).
        self.stage_input_keys: tuple[str, ...] = ("height_m", *self.frozen_keys) if self._stage_inputs else ()
        #: Every observation key :meth:`forward` reads from an observation of ``observation_space``.
        self.used_keys: tuple[str, ...] = _BASE_KEYS
        if interference == "raw" or self._stage_inputs:
            self.used_keys += FROZEN_KEYS
        elif interference == "ipnn":
            self.used_keys += (PRECOMPUTED_KEY,)
        if steps:
            self.used_keys += (LOOKAHEAD_KEY,)

    @property
    def has_frozen_stage(self) -> bool:
        """Whether the features start with the frozen IPNN stage run on the observations' interferer
        matrices (``interference="ipnn"`` and a space with those matrices).

        The one answer to "may observations carry i_zeta instead of the interferer matrices?":
        :class:`ReqibaPolicy` and :class:`~reqiba_sb3.DoubleDQN` ask it once the extractor is built.
        """
        return self._stage_inputs

    @property
    def feature_cacheable(self) -> bool:
        """Whether a replay buffer may keep this extractor's output per stored observation
        (:func:`~reqiba_sb3.policies.frozen_stage.with_features_key`) and give it back for
        :meth:`forward` instead of the observation's arrays, the same bit for bit.

        True with a frozen stage (REQIBA, ``interference="ipnn"``: no parameter of the extractor trains)
        and the scaling ``"ours"``, whose operations (differences, quotients, the look-ahead plan's sums
        and maxima) act element by element, so a row's features do not depend on the batch it is
        computed in. The ``"authors"`` scaling takes logarithms and powers, whose vectorised kernels may
        round a batch's tail otherwise: its features are computed in every gradient step, as before.
        """
        return self._stage_inputs and self.scaling == "ours"

    @property
    def reduced_keys(self) -> tuple[str, ...]:
        """Every key :meth:`forward` reads from a reduced observation (one carrying :data:`PRECOMPUTED_KEY`)."""
        lookahead = (LOOKAHEAD_KEY,) if self.lookahead_steps else ()
        return (*_BASE_KEYS, *((PRECOMPUTED_KEY,) if self.interference == "ipnn" else ()), *lookahead)

    @property
    def ipnn_record(self) -> dict[str, Any] | None:
        """What rebuilds this IPNN without its weights file (JSON): ``{"architecture", "metadata", "sha256"}``.

        Pass it back as ``saved_ipnn`` together with a state dict that holds the tensors
        (:class:`ReqibaPolicy` and :class:`~reqiba_sb3.DoubleDQN` save it with the model).
        ``None`` without an IPNN.
        """
        if self.ipnn is None:
            return None
        metadata = json.loads(json.dumps(self.ipnn.metadata, default=str))
        return {"architecture": self.ipnn.architecture, "metadata": metadata, "sha256": ipnn_digest(self.ipnn)}

    def train(self, mode: bool = True) -> ReqibaExtractor:
        """Set training mode; the embedded IPNN always stays in eval mode."""
        super().train(mode)
        if self.ipnn is not None:
            self.ipnn.eval()
        return self

    def interference_dbm(self, observations: Mapping[str, torch.Tensor]) -> torch.Tensor | None:
        """i_zeta (dBm, shape (B, zeta)) exactly as :meth:`forward` computes it; ``None`` without an IPNN.

        :param observations: a batch with ``height_m`` and the :attr:`frozen_keys`.
        :raises ValueError: the IPNN was rebuilt from ``saved_ipnn`` but its tensors were never loaded.
        """
        if self.ipnn is None:
            return None
        self.check_ipnn_loaded()
        with torch.no_grad():
            height = observations["height_m"].reshape(-1, 1, 1)
            distance, los, mask = (observations[k] for k in FROZEN_KEYS)
            power_w = self.ipnn.interference_w(distance, los, mask, height)
            return _log_power_w(power_w)

    def check_ipnn_loaded(self) -> None:
        """Check, once, that an IPNN rebuilt from ``saved_ipnn`` holds the recorded tensors (its
        digest, :func:`~reqiba_sb3.ipnn.network.ipnn_digest`); :meth:`interference_dbm` calls it
        before the IPNN first runs.

        :raises ReqibaValueError: the digest differs (the state dict was not loaded, or holds others).
        """
        if self.ipnn is None or self._pending_digest is None:
            return
        found = ipnn_digest(self.ipnn)
        if found != self._pending_digest:
            raise ReqibaValueError(
                f"ReqibaExtractor: the IPNN was rebuilt from saved_ipnn (sha256 {self._pending_digest[:12]}...) "
                f"but holds other tensors (sha256 {found[:12]}...): saved_ipnn only rebuilds a saved policy, "
                "whose state dict must then be loaded; to build a new policy pass ipnn_weights instead"
            )
        self._pending_digest = None

    def _base_parts(self, observations: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """The scaled height and [final_step, p_zeta, serving]: of torch tensors, or of float32 NumPy arrays
        (:meth:`features_numpy`), with the same operations."""
        height_m = observations["height_m"].reshape(-1, 1)
        power_dbm = observations["signal_power_dbm"]
        if self.scaling == "authors":
            height, power = height_m / AUTHORS_HEIGHT_SCALE_M, (power_dbm - 30.0) / 100.0  # log10(P / 1 W) / 10
        else:
            height, power = (height_m - HEIGHT_SHIFT_M) / HEIGHT_SCALE_M, (power_dbm - POWER_SHIFT_DBM) / POWER_SCALE_DB
        return height, [observations["final_step"].reshape(-1, 1), power, observations["serving"]]

    def features_numpy(self, observations: Mapping[str, np.ndarray]) -> np.ndarray | None:
        """:meth:`forward` of a batch of reduced observations computed with NumPy, the same float32 values
        bit for bit: each array cast to float32, then :meth:`forward`'s own scaling (:meth:`_base_parts`,
        :meth:`_interference_feature`), whose subtractions and divisions NumPy runs in float32 with the constants
        rounded to float32 as torch does, and IEEE arithmetic rounds alike in both libraries
        (tests/test_frozen_stage.py checks it). None where it does not apply: the authors' scaling (logarithms),
        the look-ahead features (sums and maxima in torch) and the ablations. Ours: one observation costs several
        times less here than through torch's small operations (docs/benchmarks.md), once per env step in training.

        :param observations: :attr:`reduced_keys` -> arrays with a leading batch axis (B, ...).
        :return: features, shape (B, features_dim), float32; or None.
        """
        if not self.feature_cacheable or self.lookahead_steps or PRECOMPUTED_KEY not in observations:
            return None
        arrays = {key: np.asarray(observations[key]).astype(np.float32, copy=False) for key in self.reduced_keys}
        # the methods of forward on float32 NumPy arrays (typed for torch tensors): the same operations
        height, rest = self._base_parts(arrays)  # type: ignore[arg-type]
        interference = self._interference_feature(arrays[PRECOMPUTED_KEY])  # type: ignore[arg-type]
        return np.concatenate([height, interference, *rest], axis=1)

    def _interference_feature(self, i_dbm: torch.Tensor) -> torch.Tensor:
        """i_zeta's features from i_zeta in dBm (the module docstring)."""
        if self.scaling == "authors":
            return torch.log10(10.0 ** ((i_dbm - 30.0) / 10.0) + self.noise_w) / 10.0
        return (i_dbm - POWER_SHIFT_DBM) / POWER_SCALE_DB

    def forward(self, observations: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Normalised features, shape (B, features_dim); an observation that carries them under
        :data:`FEATURES_KEY` (a stored transition, :attr:`feature_cacheable`) gives them as they are."""
        given = observations.get(FEATURES_KEY)
        if given is not None:
            return given
        height, rest = self._base_parts(observations)
        parts = [height]
        if self.interference == "ipnn":
            i_dbm = observations.get(PRECOMPUTED_KEY)
            if i_dbm is None:
                i_dbm = self.interference_dbm(observations)
                assert i_dbm is not None  # interference="ipnn" builds an IPNN in __init__
            parts.append(self._interference_feature(i_dbm))
        parts += rest
        if self.interference == "raw":
            distance, los, mask = (self._full_width(observations[k]) for k in FROZEN_KEYS)
            parts += [distance.flatten(1) / DISTANCE_SCALE_M, los.flatten(1), mask.flatten(1)]
        if self.lookahead_steps:
            parts.append(self._lookahead_part(observations))
        return torch.cat(parts, dim=1)

    def _lookahead_part(self, observations: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """The look-ahead features (:func:`~reqiba_sb3.policies.lookahead_features.lookahead_features`)."""
        return lookahead_features(observations[LOOKAHEAD_KEY], observations["serving"], self.handover_penalty)

    def _full_width(self, matrix: torch.Tensor) -> torch.Tensor:
        """A (B, zeta, width) interferer matrix padded with zeros to (B, zeta, xi) (trimmed samples)."""
        width = self._checked_width(matrix)
        return matrix if width == self.n_interferers else F.pad(matrix, (0, self.n_interferers - width))

    def _checked_width(self, matrix: torch.Tensor) -> int:
        """The number of interferer slots of a (possibly trimmed) matrix; ``ValueError`` above xi."""
        width = matrix.shape[-1]
        if width > self.n_interferers:
            raise ReqibaValueError(
                f"interferer matrices have {width} slots, more than the space's xi={self.n_interferers}"
            )
        return width

    def compact_features(self, observations: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor] | None:
        """The features without the columns that are zero for the whole batch (``"raw"`` only, else None).

        Returns ``(values, columns)``: ``forward(obs)[:, columns] == values`` and every other
        column of ``forward(obs)`` is exactly 0. The interferer entries of a column (candidate
        row, interferer slot) are kept, all three (distance, LoS, mask), when any of them is
        nonzero in any observation of the batch; empty entries (distance, LoS and mask 0) are
        dropped. With the default scenario most entries are empty, and a replay batch keeps a fraction
        of the 3 x zeta x xi columns (measured in docs/benchmarks.md). The interferer matrices may be
        trimmed to their first ``width <= xi`` slots (:class:`~reqiba_sb3.algorithms.TrimmedReplayBuffer`
        samples them so), the missing slots being 0.
        """
        if self.interference != "raw":
            return None
        height, rest = self._base_parts(observations)
        width = self._checked_width(observations["interferer_distance_m"])
        distance, los, mask = (observations[k].flatten(1) for k in FROZEN_KEYS)
        used = _nonzero_columns(distance, los, mask)  # in the (zeta, width) grid
        slots = used // width * self.n_interferers + used % width  # in the full (zeta, xi) grid
        n_base = 2 * self.n_candidates + 2
        n_slots = self.n_candidates * self.n_interferers
        extra = [self._lookahead_part(observations)] if self.lookahead_steps else []
        values = torch.cat(
            [
                height,
                *rest,
                distance.index_select(1, used) / DISTANCE_SCALE_M,
                los.index_select(1, used),
                mask.index_select(1, used),
                *extra,
            ],
            dim=1,
        )
        base = torch.arange(n_base, device=slots.device)
        n_full = n_base + 3 * n_slots  # the look-ahead columns follow the interferer grids
        tail = torch.arange(n_full, self.features_dim, device=slots.device)
        columns = torch.cat([base, n_base + slots, n_base + n_slots + slots, n_base + 2 * n_slots + slots, tail])
        return values, columns


def _nonzero_columns(distance: torch.Tensor, los: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Indices of the columns of (B, n) interferer matrices that are nonzero in some row of some matrix.

    A column is dropped only if it is exactly 0 in all three (NaN and infinity count as nonzero).
    Fast path: the columns where a nonnegative mask is nonzero somewhere (a sum of nonnegative
    numbers is 0 only if each is), checked to hold every nonzero distance and LoS entry (the env
    zeroes both on empty entries). Otherwise the sums of absolute values decide.
    """
    if bool(mask.min() >= 0):
        used = mask.sum(dim=0).ne(0)
        unused = used.logical_not().nonzero().squeeze(1)
        if not (bool(distance.index_select(1, unused).any()) or bool(los.index_select(1, unused).any())):
            return used.nonzero().squeeze(1)
    total = distance.abs().sum(dim=0) + los.abs().sum(dim=0) + mask.abs().sum(dim=0)
    return total.ne(0).nonzero().squeeze(1)


def _ipnn_from_record(record: Mapping[str, Any]) -> tuple[IPNN, str]:
    """An IPNN of the recorded architecture (tensors still to be loaded) and the digest they must have.

    :raises ReqibaValueError: a record that is not a mapping with an ``architecture`` that
        :meth:`IPNN.from_architecture` accepts, a ``metadata`` mapping (its ``config``, if any, a
        mapping) and a hex ``sha256``.
    """
    expected = "expected the 'architecture', 'metadata' and 'sha256' of ReqibaExtractor.ipnn_record"
    ok = isinstance(record, Mapping) and isinstance(record.get("sha256"), str) and _SHA256.fullmatch(record["sha256"])
    metadata = (record.get("metadata") or {}) if isinstance(record, Mapping) else None
    if not ok or not isinstance(metadata, Mapping) or not isinstance(metadata.get("config", {}), Mapping):
        raise ReqibaValueError(f"saved_ipnn={shorten(record)} is invalid: {expected}")
    try:
        ipnn = IPNN.from_architecture(record.get("architecture"))
    except ValueError as exc:
        raise ReqibaValueError(f"saved_ipnn is invalid ({exc}): {expected}, got {shorten(record)}") from None
    ipnn.metadata = dict(metadata)
    return ipnn.freeze(), record["sha256"]


def _lookahead_steps(space: spaces.Dict, zeta: int) -> int:
    """K of the space's look-ahead rates (shape (zeta, K)), 0 without them."""
    if LOOKAHEAD_KEY not in space.spaces:
        return 0
    shape = _shape(space[LOOKAHEAD_KEY])
    if len(shape) != 2 or shape[0] != zeta or shape[1] < 1:
        raise ReqibaValueError(
            f"observation_space[{LOOKAHEAD_KEY!r}] has shape {shape}, expected ({zeta}, K) with K >= 1"
        )
    return shape[1]


def _handover_penalty(given: float | None, config: Mapping[str, Any] | None) -> float:
    """tau of the look-ahead plan values: ``given``, else the config's, else the paper's default."""
    from_config = None if config is None else config.get("handover_penalty")
    if given is not None and from_config is not None and float(given) != float(from_config):
        raise ReqibaValueError(
            f"handover_penalty={given!r} conflicts with config handover_penalty={from_config!r}: give one of them"
        )
    tau = given if given is not None else from_config
    tau = field_defaults()["handover_penalty"] if tau is None else tau
    if isinstance(tau, bool) or not isinstance(tau, int | float) or not 0.0 <= float(tau) <= 1.0:
        raise ReqibaValueError(f"handover_penalty={tau!r} is invalid: allowed a number in [0, 1]")
    return float(tau)


def _check_space(space: spaces.Space, interference: str) -> tuple[int, int]:
    """(zeta, xi) of a Reqiba-v0 observation space; ``ValueError`` naming the problem otherwise."""
    if not isinstance(space, spaces.Dict):
        raise ReqibaValueError(f"observation_space must be a gymnasium.spaces.Dict, got {type(space).__name__}")
    needed = _BASE_KEYS + (FROZEN_KEYS if interference != "none" else ())
    if interference == "ipnn" and PRECOMPUTED_KEY in space.spaces and not set(FROZEN_KEYS) & set(space.spaces):
        needed = _BASE_KEYS  # observations carry i_zeta already (e.g. a wrapper computed it)
    missing = [k for k in needed if k not in space.spaces]
    if missing:
        raise ReqibaValueError(f"observation_space lacks the key(s) {missing} needed by interference={interference!r}")
    zeta = _shape(space["signal_power_dbm"])[0]
    xi = _shape(space["interferer_distance_m"])[-1] if "interferer_distance_m" in space.spaces else 0
    shapes: dict[str, tuple[int, ...]] = {
        "height_m": (1,),
        "final_step": (1,),
        "signal_power_dbm": (zeta,),
        "serving": (zeta,),
    }
    shapes.update({k: (zeta, xi) for k in FROZEN_KEYS if k in needed})
    for key, shape in shapes.items():
        if _shape(space[key]) != shape:
            raise ReqibaValueError(f"observation_space[{key!r}] has shape {space[key].shape}, expected {shape}")
    return zeta, xi


def _shape(space: spaces.Space) -> tuple[int, ...]:
    """A space's shape, ``()`` for a space without one (gymnasium's is ``None`` there)."""
    return tuple(space.shape or ())
