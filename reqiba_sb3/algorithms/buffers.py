"""Replay buffer that stores the frozen features stage's output instead of its raw inputs.

The REQIBA extractor's first stage (the frozen IPNN summing per-interferer powers into the
interference vector i_zeta) never changes during training, so its output per observation is
fixed. Storing it instead of the zeta x xi interferer matrices cuts the memory per transition from
~30 KB to a few hundred bytes and removes the IPNN from every gradient step (see
:mod:`reqiba_sb3.policies.frozen_stage` for who does what).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer

from reqiba_sb3.policies.frozen_stage import FrozenStage, is_reduced, reduce_observations, reduced_space

#: A frozen stage, or what builds one from the env's observation space (e.g. ``ReqibaExtractor``).
StageOrFactory = FrozenStage | Callable[[spaces.Dict], FrozenStage]


class FrozenFeatureReplayBuffer(DictReplayBuffer):
    """``DictReplayBuffer`` of *reduced* observations: the frozen stage's output under
    ``PRECOMPUTED_KEY`` in place of the keys only that stage reads (``frozen_stage.frozen_keys``).

    ``add`` takes observations in either form. Reduced ones are stored as they are:
    :class:`~reqiba_sb3.DoubleDQN` reduces each observation once when it arrives from the env, so
    with it the IPNN runs once per env step. Raw ones are reduced here, with ``frozen_stage``.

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
        ``frozen_stage(obs)`` (e.g. the policy's :class:`ReqibaExtractor`), or a callable that
        builds one from ``observation_space`` (e.g. the class ``ReqibaExtractor``).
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
        super().__init__(
            buffer_size,
            reduced_space(observation_space, tuple(frozen_stage.frozen_keys)),
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
        )

    def set_frozen_stage(self, frozen_stage: FrozenStage) -> None:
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
        state["frozen_stage"] = None  # the stage belongs to the policy: set_frozen_stage after loading
        return state
