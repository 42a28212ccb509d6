"""Replay buffers for ``Reqiba-v0`` observations, which are mostly zero padding (~30 KB each).

- :class:`FrozenFeatureReplayBuffer` (REQIBA): the REQIBA extractor's first stage (the frozen IPNN
  summing per-interferer powers into the interference vector i_zeta) never changes during
  training, so its output per observation is fixed. Storing it instead of the zeta x xi interferer
  matrices cuts the memory per transition from ~30 KB to a few hundred bytes and removes the IPNN
  from every gradient step (see :mod:`reqiba_sb3.policies.frozen_stage` for who does what).
- :class:`TrimmedReplayBuffer` (the ablations): keeps only the observation keys the extractor
  reads, and samples the interferer matrices trimmed to the slots some stored observation uses
  (about a third of the xi = 125 slots at the default scenario), so a replay batch copies a
  fraction of the padding. Samples are exactly the stored observations, minus all-zero slots.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

from reqiba_sb3.policies.frozen_stage import (
    FEATURES_KEY,
    FROZEN_KEYS,
    FrozenStage,
    is_reduced,
    reduce_observations,
    reduced_space,
    with_features_key,
)

#: A frozen stage, or what builds one from the env's observation space (e.g. ``ReqibaExtractor``).
StageOrFactory = FrozenStage | Callable[[spaces.Dict], FrozenStage]


class FrozenFeatureReplayBuffer(DictReplayBuffer):
    """``DictReplayBuffer`` of *reduced* observations: the frozen stage's output under
    ``PRECOMPUTED_KEY`` in place of the keys only that stage reads (``frozen_stage.frozen_keys``).

    ``add`` takes observations in either form. Reduced ones are stored as they are:
    :class:`~reqiba_sb3.DoubleDQN` reduces each observation once when it arrives from the env (the
    IPNN runs once per episode or per env step). Raw ones are reduced here, with ``frozen_stage``.

    With :class:`~reqiba_sb3.DoubleDQN` and the REQIBA policy this buffer is the default, and
    ``DoubleDQN`` hands it the policy's stage. With stock ``stable_baselines3.DQN``, which builds
    the buffer before the policy, pass a stage or its factory, and ``ReqibaPolicy`` (whose space
    accepts reduced observations)::

        DQN(ReqibaPolicy, env, replay_buffer_class=FrozenFeatureReplayBuffer,
            replay_buffer_kwargs={"frozen_stage": ReqibaExtractor})
        # custom weights: {"frozen_stage": functools.partial(ReqibaExtractor, ipnn_weights="w.safetensors")}

    The buffer then holds its own extractor built from the same weights, i.e. the same function
    as the policy's (built with torch's RNG forked, so the policy's initial weights do not change),
    and the IPNN runs on both observations of every stored transition. Samples contain
    ``PRECOMPUTED_KEY`` and no frozen keys.

    :param buffer_size: transitions kept (per all envs).
    :param observation_space: the env's full Dict observation space.
    :param action_space: action space.
    :param device: torch device of the samples.
    :param n_envs: parallel environments.
    :param optimize_memory_usage: unsupported for Dict observations (as in SB3).
    :param handle_timeout_termination: as in SB3.
    :param frozen_stage: what reduces raw observations: an object with ``frozen_keys`` and
        ``interference_dbm(obs)`` (e.g. the policy's :class:`ReqibaExtractor`), or a callable that
        builds one from ``observation_space`` (e.g. the class ``ReqibaExtractor``).
    :param store_features: when the stage is the whole features extractor and may be cached
        (``ReqibaExtractor.feature_cacheable``), also store its output for every observation, under
        :data:`~reqiba_sb3.policies.frozen_stage.FEATURES_KEY`, computed once per observation (by
        :class:`~reqiba_sb3.DoubleDQN` as it arrives, else in :meth:`add`); samples
        then hold only those features (what the Q-network reads: bit for bit the values it would compute),
        unless they are normalised with a ``VecNormalize`` (ours; ~256 bytes more per transition, a
        gradient step without the extractor and with two arrays gathered instead of every key).
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        *,
        frozen_stage: StageOrFactory,
        store_features: bool = True,
    ) -> None:
        if not isinstance(frozen_stage, FrozenStage):
            if not callable(frozen_stage):
                raise ValueError(
                    f"frozen_stage={frozen_stage!r} is invalid: expected a frozen stage (e.g. a ReqibaExtractor) "
                    "or a callable building one from the observation space (e.g. ReqibaExtractor)"
                )
            with th.random.fork_rng(devices=[]):
                frozen_stage = frozen_stage(observation_space)
            if not isinstance(frozen_stage, FrozenStage):
                raise ValueError(f"frozen_stage built {type(frozen_stage).__name__}, which is not a frozen stage")
        if not frozen_stage.frozen_keys:
            raise ValueError(
                f"frozen_stage {type(frozen_stage).__name__} has no frozen stage (frozen_keys is empty, "
                "e.g. interference != 'ipnn'): store raw observations in a DictReplayBuffer instead"
            )
        self.full_observation_space = observation_space
        self.frozen_stage: FrozenStage | None = frozen_stage
        #: whether every stored observation also holds the extractor's output (FEATURES_KEY)
        self.stores_features = store_features and bool(getattr(frozen_stage, "feature_cacheable", False))
        super().__init__(
            buffer_size,
            self.stored_space(observation_space, frozen_stage=frozen_stage, store_features=self.stores_features),
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
        )
        #: writes per slot (what :class:`~reqiba_sb3.algorithms.target_cache.TargetQCache` checks)
        self.write_count = np.zeros(self.buffer_size, dtype=np.int64)
        self.last_sampled_rows = np.zeros(0, dtype=np.intp)

    @classmethod
    def stored_space(cls, observation_space: spaces.Dict, **kwargs: Any) -> spaces.Dict:
        """The space of what a buffer built with ``observation_space`` and the keyword arguments
        ``kwargs`` stores per observation: :func:`reduced_space` (the stage's frozen keys, or
        :data:`FROZEN_KEYS` when ``frozen_stage`` is a factory or missing), plus :data:`FEATURES_KEY` when the
        buffer stores features (``store_features`` and a built stage that is ``feature_cacheable``)."""
        stage = kwargs.get("frozen_stage")
        keys = tuple(stage.frozen_keys) if isinstance(stage, FrozenStage) and stage.frozen_keys else FROZEN_KEYS
        space = reduced_space(observation_space, keys)
        if (
            kwargs.get("store_features", True)
            and isinstance(stage, FrozenStage)
            and getattr(stage, "feature_cacheable", False)
        ):
            # the FrozenStage protocol leaves features_dim out (a feature_cacheable stage is an SB3 extractor)
            space = with_features_key(space, stage.features_dim)  # type: ignore[attr-defined]
        return space

    def set_frozen_stage(self, frozen_stage: FrozenStage | None) -> None:
        """Hand the stage again after unpickling (a saved buffer does not keep it; cf. HER's ``set_env``)."""
        self.frozen_stage = frozen_stage

    def reduce(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The stored form of a batch of observations (leading dim = envs); reduced ones are kept."""
        if is_reduced(obs):
            return obs
        if self.frozen_stage is None:
            raise ValueError(
                "FrozenFeatureReplayBuffer got raw observations but has no frozen stage (an unpickled buffer): "
                "call set_frozen_stage(policy.frozen_stage) first"
            )
        return reduce_observations(self.frozen_stage, obs)

    # SB3's DictReplayBuffer.add and _get_samples take dict observations, ReplayBuffer's arrays (SB3 ignores it too)
    def add(  # type: ignore[override]
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        self.write_count[self.pos] += 1
        reduced, next_reduced = self.reduce(obs), self.reduce(next_obs)
        if self.stores_features:
            reduced, next_reduced = self.with_features(reduced, next_reduced)
        super().add(reduced, next_reduced, action, reward, done, infos)

    def with_features(self, *batches: dict[str, np.ndarray]) -> list[dict[str, np.ndarray]]:
        """Batches of reduced observations (key -> array with a leading batch axis) with the extractor's
        output under :data:`FEATURES_KEY`: as given when every batch carries it (:class:`~reqiba_sb3.DoubleDQN`
        attaches it as they arrive), else from one extractor call on the batches stacked (rows are computed
        independently, so a row's values do not depend on the batch: ``feature_cacheable``).

        :param batches: reduced observations, e.g. a step's observations and next observations.
        """
        if all(FEATURES_KEY in batch for batch in batches):
            return list(batches)
        assert self.frozen_stage is not None and self.stores_features
        keys = getattr(self.frozen_stage, "reduced_keys", None) or [k for k in batches[0] if k != FEATURES_KEY]
        if len(batches) == 1:
            stacked = {key: batches[0][key] for key in keys}
        else:
            stacked = {key: np.concatenate([b[key] for b in batches]) for key in keys}
        in_numpy = getattr(self.frozen_stage, "features_numpy", None)  # the same values without torch's overhead
        features = None if in_numpy is None else in_numpy(stacked)
        if features is None:
            with th.no_grad():
                tensors = {key: th.as_tensor(value, dtype=th.float32) for key, value in stacked.items()}
                # the FrozenStage protocol leaves __call__ out (a feature_cacheable stage is an SB3 extractor)
                features = self.frozen_stage(tensors).cpu().numpy()  # type: ignore[operator]
        if len(batches) == 1:
            return [{**batches[0], FEATURES_KEY: features}]
        bounds = np.cumsum([len(next(iter(batch.values()))) for batch in batches])[:-1]
        return [{**batch, FEATURES_KEY: part} for batch, part in zip(batches, np.split(features, bounds), strict=True)]

    def _get_samples(  # type: ignore[override]  # (as add)
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> DictReplayBufferSamples:
        # The stored features are what the Q-network reads: a sample holds only them, unless it is
        # normalised (VecNormalize acts on the observation's arrays; the extractor then runs on them).
        if self.stores_features and env is None:
            return gather_samples(self, batch_inds, env, keys=(FEATURES_KEY,))
        keys = tuple(key for key in self.observations if key != FEATURES_KEY)
        return gather_samples(self, batch_inds, env, keys=keys)

    def bytes_per_transition(self) -> float:
        """Memory of one stored transition (observation, next observation, action, reward, flags) in bytes."""
        return replay_bytes_per_transition(self)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["frozen_stage"] = None  # the stage belongs to the policy: set_frozen_stage after loading
        return state


def gather_samples(
    buffer: DictReplayBuffer,
    batch_inds: np.ndarray,
    env: VecNormalize | None = None,
    keys: Sequence[str] | None = None,
) -> DictReplayBufferSamples:
    """SB3's ``DictReplayBuffer._get_samples``: the same random draw (the env of each sample), the
    same values, each stored array gathered with one ``take`` on its flattened (slot, env) axis
    (instead of two-array fancy indexing) and handed to torch without a second copy
    (``tests/test_sb3_copies.py`` fails when SB3's ``_get_samples`` changes).

    The sampled rows (``slot * n_envs + env``) are left in ``buffer.last_sampled_rows``.

    :param buffer: the replay buffer.
    :param batch_inds: sampled slots, shape (B,).
    :param env: the ``VecNormalize`` to normalise with, as in SB3.
    :param keys: the observation keys to gather (None: every stored key, as SB3).
    """
    env_indices = np.random.randint(0, high=buffer.n_envs, size=(len(batch_inds),))  # noqa: NPY002  (SB3's draw)
    flat = batch_inds * buffer.n_envs + env_indices

    def take(stored: np.ndarray) -> np.ndarray:
        return stored.reshape(-1, *stored.shape[2:]).take(flat, axis=0)

    # read by TargetQCache; our buffers declare it, SB3's DictReplayBuffer (also gathered from) does not
    buffer.last_sampled_rows = flat  # type: ignore[attr-defined]
    names = list(buffer.observations) if keys is None else list(keys)
    obs = buffer._normalize_obs({key: take(buffer.observations[key]) for key in names}, env)
    next_obs = buffer._normalize_obs({key: take(buffer.next_observations[key]) for key in names}, env)
    assert isinstance(obs, dict) and isinstance(next_obs, dict)
    dones = take(buffer.dones) * (1 - take(buffer.timeouts))
    return DictReplayBufferSamples(
        observations={key: buffer.to_torch(value, copy=False) for key, value in obs.items()},
        actions=buffer.to_torch(take(buffer.actions), copy=False),
        next_observations={key: buffer.to_torch(value, copy=False) for key, value in next_obs.items()},
        dones=buffer.to_torch(dones.reshape(-1, 1), copy=False),
        rewards=buffer.to_torch(buffer._normalize_reward(take(buffer.rewards).reshape(-1, 1), env), copy=False),
    )


def replay_bytes_per_transition(buffer: DictReplayBuffer) -> float:
    """Memory of one stored transition of any SB3 ``DictReplayBuffer`` as allocated now (observation,
    next observation, action, reward, flags), in bytes.

    :param buffer: the replay buffer.
    """
    arrays = [*buffer.observations.values(), *buffer.next_observations.values()]
    arrays += [buffer.actions, buffer.rewards, buffer.dones, buffer.timeouts]
    return sum(a.nbytes for a in arrays) / (buffer.buffer_size * buffer.n_envs)


class TrimmedReplayBuffer(DictReplayBuffer):
    """``DictReplayBuffer`` that stores only the observation keys the policy reads, and the
    interferer matrices (F, L, mask) trimmed to the slots in use.

    The interferer matrices are (zeta, xi) with the real entries first in each row and zeros after
    (the env's padding). The buffer stores each one's first :attr:`width` slots, where ``width``
    covers the last slot that is nonzero in any observation added so far (rounded up to a multiple
    of 8; the stores grow when a later observation needs more, and never drop a nonzero entry).
    Samples hold (B, zeta, width) matrices, width <= xi, equal to the observations' with the all-zero
    trailing slots cut; :class:`ReqibaExtractor` accepts them and gives the same features. Samples go
    to torch without a second copy.

    :class:`~reqiba_sb3.DoubleDQN` uses it for the ablations (``interference="none"`` or
    ``"raw"``), with ``keys`` = the extractor's ``used_keys``.

    :param buffer_size: transitions kept (per all envs).
    :param observation_space: the env's Dict observation space.
    :param action_space: action space.
    :param device: torch device of the samples.
    :param n_envs: parallel environments.
    :param optimize_memory_usage: unsupported for Dict observations (as in SB3).
    :param handle_timeout_termination: as in SB3.
    :param keys: the observation keys to store (others are dropped); ``None``: all of them.
    """

    #: The stored width grows in steps of this many slots.
    WIDTH_STEP = 8

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        keys: Sequence[str] | None = None,
    ) -> None:
        if keys is not None:
            unknown = [k for k in keys if k not in observation_space.spaces]
            if unknown:
                raise ValueError(f"keys={list(keys)!r} is invalid: {unknown} not in the observation space")
            observation_space = spaces.Dict({k: s for k, s in observation_space.spaces.items() if k in keys})
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
        )
        #: writes per slot (what :class:`~reqiba_sb3.algorithms.target_cache.TargetQCache` checks)
        self.write_count = np.zeros(self.buffer_size, dtype=np.int64)
        self.last_sampled_rows = np.zeros(0, dtype=np.intp)
        #: The stored interferer keys (trimmed to ``width`` slots).
        self.trimmed_keys = tuple(k for k in FROZEN_KEYS if k in self.observations)
        self.width = 0
        for stored in (self.observations, self.next_observations):
            for key in self.trimmed_keys:
                stored[key] = np.zeros((*stored[key].shape[:-1], 0), dtype=stored[key].dtype)

    @classmethod
    def stored_space(cls, observation_space: spaces.Dict, **kwargs: Any) -> spaces.Dict:
        """The space of what a buffer built with ``observation_space`` and the keyword arguments
        ``kwargs`` stores per observation at most: the ``keys`` (all when None or missing) at full
        width (the interferer matrices are trimmed to the slots in use as the buffer fills, up to xi)."""
        keys = kwargs.get("keys")
        if keys is None:
            return observation_space
        return spaces.Dict({k: s for k, s in observation_space.spaces.items() if k in keys})

    def _needed_width(self, obs: dict[str, np.ndarray]) -> int:
        """Slots up to the last nonzero one of the observations' interferer matrices."""
        width = 0
        for key in self.trimmed_keys:
            array = np.asarray(obs[key])
            used = np.flatnonzero(np.any(array != 0, axis=tuple(range(array.ndim - 1))))
            if used.size:
                width = max(width, int(used[-1]) + 1)
        return width

    def _grow(self, needed: int) -> None:
        xi = cast(spaces.Box, self.observation_space[self.trimmed_keys[0]]).shape[-1]  # the interferer keys are Boxes
        width = min(xi, -(-needed // self.WIDTH_STEP) * self.WIDTH_STEP)
        filled = self.buffer_size if self.full else self.pos
        for stored in (self.observations, self.next_observations):
            for key in self.trimmed_keys:
                old = stored[key]
                new = np.zeros((*old.shape[:-1], width), dtype=old.dtype)
                new[:filled, ..., : self.width] = old[:filled]
                stored[key] = new
        self.width = width

    # SB3's DictReplayBuffer.add and _get_samples take dict observations, ReplayBuffer's arrays (SB3 ignores it too)
    def add(  # type: ignore[override]
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        if self.trimmed_keys:
            needed = max(self._needed_width(obs), self._needed_width(next_obs))
            if needed > self.width:
                self._grow(needed)
            obs = {**obs, **{k: np.asarray(obs[k])[..., : self.width] for k in self.trimmed_keys}}
            next_obs = {**next_obs, **{k: np.asarray(next_obs[k])[..., : self.width] for k in self.trimmed_keys}}
        self.write_count[self.pos] += 1
        super().add(obs, next_obs, action, reward, done, infos)

    def _get_samples(  # type: ignore[override]  # (as add)
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> DictReplayBufferSamples:
        return gather_samples(self, batch_inds, env)

    def bytes_per_transition(self) -> float:
        """Memory of one stored transition (observation, next observation, action, reward, flags) in bytes."""
        return replay_bytes_per_transition(self)
