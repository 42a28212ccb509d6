"""The frozen first stage of the REQIBA features extractor, and observations that carry its output.

REQIBA's extractor starts with the frozen IPNN: the interferer matrices F, L and the mask of an
observation go in, the interference vector i_zeta (dBm, one value per candidate) comes out.
Nothing trains it, so an observation's i_zeta never changes: it can be computed once, when the
observation arrives from the env, and kept instead of the ~15 KB of matrices it was computed from.
An observation in that form is *reduced*: it has :data:`PRECOMPUTED_KEY` and none of the
:data:`FROZEN_KEYS`.

Who does what (one owner each):

- :class:`~reqiba_sb3.policies.ReqibaExtractor` computes the stage (``interference_dbm(obs)``) and
  says whether it has one (``has_frozen_stage``: True with ``interference="ipnn"``); it accepts
  raw and reduced observations and gives bit-identical features for both;
- :class:`~reqiba_sb3.policies.ReqibaPolicy` asks its extractor once it is built, then accepts
  both forms (:func:`with_precomputed_key`) and exposes the stage as ``policy.frozen_stage``
  (``None`` without one);
- :class:`~reqiba_sb3.DoubleDQN` builds the policy before the replay buffer, reduces every
  observation once when it arrives from the env (:func:`reduce_observations`), acts on the reduced
  form and stores it: the IPNN never runs on replayed samples, and with ``Reqiba-v0`` it runs once
  per episode, on all its observations (:class:`~reqiba_sb3.algorithms.EpisodeStageCache`);
- :class:`~reqiba_sb3.algorithms.FrozenFeatureReplayBuffer` stores reduced observations
  (:func:`reduced_space`) and reduces raw ones with the stage it was handed.

Names: ``frozen_stage`` always names the object that *is* the stage (a :class:`FrozenStage`: the
policy's property, the buffer's attribute and keyword); its output, i_zeta in dBm, is
``interference_dbm`` (the method, and :data:`PRECOMPUTED_KEY` in a reduced observation).

This split (and the names) are ours; the paper only states that the IPNN is frozen.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np
import torch
from gymnasium import spaces

from reqiba_sb3.common.errors import ReqibaValueError

#: Observation keys read only by the frozen stage (F, L and the mask); a reduced observation lacks them.
FROZEN_KEYS: tuple[str, ...] = ("interferer_distance_m", "interferer_los", "interferer_mask")
#: Key of the frozen stage's output, i_zeta (dBm, shape (zeta,) per observation), in a reduced observation.
PRECOMPUTED_KEY = "interference_dbm"
#: Key of the extractor's whole output (the normalised feature vector, shape (features_dim,)) in a stored
#: transition of :class:`~reqiba_sb3.algorithms.FrozenFeatureReplayBuffer` (see :func:`with_features_key`).
FEATURES_KEY = "features"


@runtime_checkable
class FrozenStage(Protocol):
    """What computes the reduced form of observations (a :class:`ReqibaExtractor` with an IPNN)."""

    #: Observation keys only the stage reads: dropped from reduced observations.
    frozen_keys: tuple[str, ...]

    def interference_dbm(self, observations: Mapping[str, torch.Tensor]) -> torch.Tensor | None:
        """The stage's output (dBm, shape (B, zeta)) for a batch of raw observations."""
        ...


def _dict_space(space: spaces.Space) -> spaces.Dict:
    if not isinstance(space, spaces.Dict):
        raise ReqibaValueError(f"observation_space must be a gymnasium.spaces.Dict, got {type(space).__name__}")
    return space


def _precomputed_box(space: spaces.Dict) -> spaces.Box:
    return spaces.Box(-np.inf, np.inf, shape=space["signal_power_dbm"].shape, dtype=np.float32)


def with_precomputed_key(observation_space: spaces.Space) -> spaces.Dict:
    """The ``Reqiba-v0`` Dict space plus :data:`PRECOMPUTED_KEY`: a space that admits both forms.

    SB3 preprocesses the keys an observation has, looking each one up in the policy's space, so
    a policy fed raw observations (acting) and reduced ones (replayed) needs every key of both.
    """
    space = _dict_space(observation_space)
    if PRECOMPUTED_KEY in space.spaces:
        return space
    return spaces.Dict({**space.spaces, PRECOMPUTED_KEY: _precomputed_box(space)})


def with_features_key(observation_space: spaces.Space, features_dim: int) -> spaces.Dict:
    """``observation_space`` plus :data:`FEATURES_KEY`, a ``Box`` of ``features_dim`` float32 values.

    The REQIBA extractor is a fixed function once its IPNN is frozen (it has no trainable parameter),
    so the replay buffer can keep its output for every stored observation, computed once when the
    transition is stored, and a gradient step reads those features instead of recomputing them from
    the observation's arrays (ours; the values are the same bit for bit with the extractor's own
    scaling, whose operations act element by element: ``ReqibaExtractor.feature_cacheable``).

    :param observation_space: a Dict observation space.
    :param features_dim: the extractor's output size.
    """
    space = _dict_space(observation_space)
    if FEATURES_KEY in space.spaces:
        return space
    box = spaces.Box(-np.inf, np.inf, shape=(int(features_dim),), dtype=np.float32)
    return spaces.Dict({**space.spaces, FEATURES_KEY: box})


def reduced_space(observation_space: spaces.Space, frozen_keys: tuple[str, ...] = FROZEN_KEYS) -> spaces.Dict:
    """The space of reduced observations: ``frozen_keys`` replaced by :data:`PRECOMPUTED_KEY`.

    :param observation_space: the ``Reqiba-v0`` Dict observation space.
    :param frozen_keys: the keys the stage reads (those of :class:`FrozenStage`).
    """
    space = _dict_space(observation_space)
    missing = [k for k in frozen_keys if k not in space.spaces]
    if missing:
        raise ReqibaValueError(f"observation_space lacks the frozen-stage keys {missing}: expected a Reqiba-v0 space")
    kept = {k: s for k, s in space.spaces.items() if k not in frozen_keys and k not in (PRECOMPUTED_KEY, FEATURES_KEY)}
    kept[PRECOMPUTED_KEY] = _precomputed_box(space)
    return spaces.Dict(kept)


def is_reduced(observations: Mapping[str, object]) -> bool:
    """Whether ``observations`` already carry the frozen stage's output."""
    return PRECOMPUTED_KEY in observations


def reduce_observations(stage: FrozenStage, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The reduced form of a batch of raw observations (leading dimension = batch, e.g. envs).

    The stage runs once on the whole batch; the result (float32) replaces ``stage.frozen_keys``.
    Already reduced observations are returned as they are (a shallow copy).

    :param stage: the frozen stage, e.g. ``policy.frozen_stage``.
    :param observations: key -> array of shape (B, ...), as a VecEnv returns them.
    :raises ValueError: the stage has no output (an extractor without IPNN).
    """
    if is_reduced(observations):
        return dict(observations)
    tensors = {k: torch.as_tensor(np.asarray(v), dtype=torch.float32) for k, v in observations.items()}
    with torch.no_grad():
        features = stage.interference_dbm(tensors)
    if features is None:
        raise ReqibaValueError(
            "the frozen stage returned no output: its extractor has no IPNN (interference != 'ipnn')"
        )
    out = {k: v for k, v in observations.items() if k not in stage.frozen_keys}
    out[PRECOMPUTED_KEY] = features.cpu().numpy().astype(np.float32)
    return out
