"""Replay buffer that stores the frozen features stage's output instead of its raw inputs.

The REQIBA extractor's first stage (the frozen IPNN summing per-interferer powers into the
interference vector i_zeta) never changes during training, so its output per transition is fixed.
Storing it once, at ``add`` time, instead of the zeta x xi interferer matrices cuts the memory per
transition from ~30 KB to a few hundred bytes and removes the IPNN from every gradient step.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer


class FrozenStage(Protocol):
    """What the buffer needs from a features extractor with a frozen first stage."""

    frozen_keys: tuple[str, ...]

    def frozen_stage(self, obs: dict[str, th.Tensor]) -> th.Tensor | None: ...


class FrozenFeatureReplayBuffer(DictReplayBuffer):
    """``DictReplayBuffer`` keeping ``precomputed_key`` (the frozen stage's output) in place of
    the observation keys ``frozen_keys`` that only the frozen stage reads.

    The frozen stage comes from :meth:`attach` (``DoubleDQN`` attaches its policy's extractor);
    if nothing was attached when the first transition arrives, a :class:`ReqibaExtractor` with the
    shipped IPNN weights (or ``ipnn_weights``) is built, so the buffer also works with stock
    ``stable_baselines3.DQN`` and rl-zoo3 (``replay_buffer_class``). Samples contain
    ``precomputed_key`` and no frozen keys; the REQIBA extractor accepts that form.

    :param buffer_size: transitions kept (per all envs).
    :param observation_space: the env's full Dict observation space.
    :param action_space: action space.
    :param device: torch device of the samples.
    :param n_envs: parallel environments.
    :param optimize_memory_usage: unsupported for Dict observations (as in SB3).
    :param handle_timeout_termination: as in SB3.
    :param ipnn_weights: IPNN weights of the fallback frozen stage (None: the shipped ones).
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
        ipnn_weights: str | None = None,
    ) -> None:
        from reqiba_sb3.policies.extractors import FROZEN_KEYS, PRECOMPUTED_KEY

        missing = [k for k in FROZEN_KEYS if k not in observation_space.spaces]
        if missing:
            raise ValueError(f"observation_space lacks the frozen-stage keys {missing}: expected a Reqiba-v0 space")
        self.full_observation_space = observation_space
        self.frozen_keys = tuple(FROZEN_KEYS)
        self.precomputed_key = PRECOMPUTED_KEY
        self.ipnn_weights = ipnn_weights
        n_candidates = observation_space["serving"].shape[0]
        kept = {k: s for k, s in observation_space.spaces.items() if k not in self.frozen_keys}
        kept[self.precomputed_key] = spaces.Box(-np.inf, np.inf, shape=(n_candidates,), dtype=np.float32)
        self._stage: FrozenStage | None = None
        super().__init__(
            buffer_size,
            spaces.Dict(kept),
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
        )

    def attach(self, extractor: FrozenStage) -> None:
        """Use ``extractor.frozen_stage`` to compute the stored features."""
        self._stage = extractor

    def _frozen_stage(self) -> FrozenStage:
        if self._stage is None:
            from reqiba_sb3.policies.extractors import ReqibaExtractor

            self._stage = ReqibaExtractor(self.full_observation_space, ipnn_weights=self.ipnn_weights)
        return self._stage

    def reduce(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The stored form of a batch of observations (leading dim = envs)."""
        out = {k: v for k, v in obs.items() if k not in self.frozen_keys}
        out[self.precomputed_key] = self._features(obs)
        return out

    def _features(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        # The extractor memoises its last small batch: a transition's observation is the previous
        # transition's next observation, and the policy acts on it too, so the IPNN runs once per step.
        stage = self._frozen_stage()
        tensors = {k: th.as_tensor(np.asarray(v), dtype=th.float32) for k, v in obs.items()}
        features = stage.frozen_stage(tensors)
        if features is None:
            raise ValueError("the attached features extractor has no frozen stage (interference != 'ipnn')")
        return features.cpu().numpy().astype(np.float32)

    def add(  # type: ignore[override]
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        super().add(self.reduce(obs), self.reduce(next_obs), action, reward, done, infos)

    def bytes_per_transition(self) -> float:
        """Memory of one stored transition (observation, next observation, action, reward, flags) in bytes."""
        arrays = [
            *self.observations.values(),
            *self.next_observations.values(),
            self.actions,
            self.rewards,
            self.dones,
            self.timeouts,
        ]
        return sum(a.nbytes for a in arrays) / (self.buffer_size * self.n_envs)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_stage"] = None  # the extractor belongs to the policy; re-attached after loading
        return state
