"""The association-scheme interface: an :class:`Episode` in, the episode's BS-id sequence out.

Every scheme produces the serving BS of each of the T steps, shape (T,). Some schemes pick
among the zeta candidate slots of each step (:class:`SlotScheme`), some pick any BS (the
optimum, mean distance, angle alignment), and observation-driven policies (trained SB3 models)
step the environment (:class:`PolicyScheme`). All of them are scored by the same metric function
(:func:`reqiba_sb3.envs.metrics.episode_metrics`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, ClassVar, cast

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from reqiba_sb3.common.checks import check_seed
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import EPISODE_INFO_KEY, EpisodeObservations, ReqibaEnv, Scenario, channel

IntArray = NDArray[np.intp]
FloatArray = NDArray[np.float64]


def make_env(config: ReqibaConfig) -> ReqibaEnv:
    """The plain (unwrapped) environment evaluation episodes are drawn from.

    :param config: the scenario configuration.
    """
    return ReqibaEnv(config)


@dataclass(eq=False)
class Episode:
    """One evaluation episode: the world of a seed and the association before the first decision.

    Build it with :meth:`from_seed` (the world ``env.reset(seed=seed)`` draws) or
    :meth:`from_scenario` (an explicit :class:`Scenario`, e.g. a hand-built one). :meth:`reset`
    puts ``env`` back at the start of exactly this episode, so observation-driven schemes can step it.

    :param scenario: the episode's world.
    :param initial_bs: id of the association before the first decision (a first decision that
        differs from it is a handover).
    :param seed: the reset seed that reproduces the episode.
    :param env: the environment that reproduces the episode on :meth:`reset`.
    :param given_scenario: True when the scenario was passed to ``reset`` as an option.
    """

    scenario: Scenario
    initial_bs: int
    seed: int
    env: gym.Env = field(repr=False)
    given_scenario: bool = False

    @classmethod
    def from_seed(cls, config: ReqibaConfig, seed: int, env: gym.Env | None = None) -> Episode:
        """The episode ``env.reset(seed=seed)`` produces.

        :param config: the scenario configuration (must equal ``env``'s).
        :param seed: the reset seed (an int >= 0).
        :param env: the environment to use; a new :func:`make_env` if None.
        """
        env = _checked_env(config, env)
        seed = check_seed("seed", seed)
        env.reset(seed=seed)
        inner = _reqiba_env(env)
        assert inner.scenario is not None  # reset() built it
        return cls(inner.scenario, int(inner.initial_bs), seed, env, given_scenario=False)

    @classmethod
    def from_scenario(cls, scenario: Scenario, seed: int = 0, env: gym.Env | None = None) -> Episode:
        """The episode ``env.reset(seed=seed, options={"scenario": scenario})`` produces (the seed only
        draws the initial association when ``initial_association="random"``).

        :param scenario: the world of the episode.
        :param seed: the reset seed (an int >= 0).
        :param env: the environment to use; a new :func:`make_env` of the scenario's config if None.
        """
        if not isinstance(scenario, Scenario):
            raise ReqibaValueError(f"scenario must be a reqiba_sb3.envs.Scenario, got {type(scenario).__name__}")
        env = _checked_env(scenario.config, env)
        seed = check_seed("seed", seed)
        env.reset(seed=seed, options={"scenario": scenario})
        return cls(scenario, int(_reqiba_env(env).initial_bs), seed, env, given_scenario=True)

    @property
    def config(self) -> ReqibaConfig:
        """The episode's configuration."""
        return self.scenario.config

    @property
    def n_steps(self) -> int:
        """Number of decisions T."""
        return self.scenario.n_steps

    def reset(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset :attr:`env` to the start of this episode; returns ``(observation, info)``."""
        if self.given_scenario:
            out = self.env.reset(seed=self.seed, options={"scenario": self.scenario})
        else:
            out = self.env.reset(seed=self.seed)
        found = int(_reqiba_env(self.env).initial_bs)
        if found != self.initial_bs:
            raise RuntimeError(
                f"env.reset(seed={self.seed}) gave initial BS {found}, expected "
                f"{self.initial_bs}: the environment is not deterministic under its seed"
            )
        return out

    @cached_property
    def rates(self) -> FloatArray:
        """Penalty-free rate log2(1 + directional SINR) of every BS at every step, shape (T, N) (bit/s/Hz)."""
        return channel.rate(self.scenario.directional_sinr())

    @cached_property
    def observations(self) -> dict[str, np.ndarray]:
        """The association-independent observation arrays of every step, leading axis T (see
        :meth:`reqiba_sb3.envs.EpisodeObservations.batch`: the env's observations without ``serving``)."""
        return EpisodeObservations.build(self.scenario).batch()


@dataclass(frozen=True)
class Rollout:
    """One episode of a scheme stepped through the environment.

    :param bs_ids: serving BS of each step, shape (T,).
    :param slots: action (slot) of each step, shape (T,).
    :param rewards: reward of each step, shape (T,) (bit/s/Hz).
    :param summary: the env's ``info["reqiba_episode"]`` of the last step.
    """

    bs_ids: IntArray
    slots: IntArray
    rewards: FloatArray
    summary: dict[str, float]


class AssociationScheme(ABC):
    """A BS association scheme: decides the serving BS of every step of an :class:`Episode`.

    Subclasses set :attr:`name` and implement :meth:`associate`.
    """

    #: Registry name of the scheme (also its label in tables).
    name: ClassVar[str] = "scheme"
    #: True if the scheme only ever picks one of the candidate slots of each step.
    uses_candidates: ClassVar[bool] = False
    #: True if the scheme runs torch networks (the evaluation then sets torch's thread count).
    uses_torch: ClassVar[bool] = False

    @abstractmethod
    def associate(self, episode: Episode) -> IntArray:
        """Serving BS id of each step of ``episode``, shape (T,)."""

    @property
    def label(self) -> str:
        """Name used in result tables (the registry name unless set on the instance)."""
        return getattr(self, "_label", None) or self.name

    @label.setter
    def label(self, value: str) -> None:
        if not isinstance(value, str) or not value:
            raise ReqibaValueError(f"label={value!r} is invalid: expected a non-empty string")
        self._label = value

    def __repr__(self) -> str:
        return f"{type(self).__name__}(label={self.label!r})"


class SlotScheme(AssociationScheme):
    """A scheme that picks one of the zeta candidate slots at each step, vectorised over the episode."""

    uses_candidates: ClassVar[bool] = True

    @abstractmethod
    def select_slots(self, episode: Episode) -> IntArray:
        """Candidate slot chosen at each step, shape (T,), values in 0..zeta-1."""

    def associate(self, episode: Episode) -> IntArray:
        slots = np.asarray(self.select_slots(episode))
        zeta = episode.config.n_candidates
        if slots.shape != (episode.n_steps,) or np.any(slots < 0) or np.any(slots >= zeta):
            raise RuntimeError(f"{self.label}: select_slots must return ({episode.n_steps},) slots in 0..{zeta - 1}")
        return np.take_along_axis(episode.scenario.candidate_ids, slots.astype(np.intp)[:, None], axis=1)[:, 0]


class PolicyScheme(AssociationScheme):
    """An observation-driven scheme: it steps the environment, one :meth:`predict` per decision."""

    uses_candidates: ClassVar[bool] = True

    @abstractmethod
    def predict(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        """Slot to choose for the decision whose observation (and reset/step ``info``) is given."""

    def start_episode(self, episode: Episode) -> None:
        """Hook called before the first decision of ``episode`` (default: nothing)."""

    def rollout(self, episode: Episode) -> Rollout:
        """Step ``episode.env`` from the episode's start to its end with this scheme's actions."""
        self.start_episode(episode)
        obs, info = episode.reset()
        steps = episode.n_steps
        bs_ids = np.empty(steps, dtype=np.intp)
        slots = np.empty(steps, dtype=np.intp)
        rewards = np.empty(steps)
        for t in range(steps):
            slot = int(self.predict(obs, info))
            obs, reward, terminated, truncated, info = episode.env.step(slot)
            bs_ids[t], slots[t], rewards[t] = info["bs_id"], slot, reward
            if (terminated or truncated) != (t == steps - 1):
                raise RuntimeError(f"{self.label}: the episode ended after {t + 1} of {steps} steps")
        return Rollout(bs_ids, slots, rewards, dict(info[EPISODE_INFO_KEY]))

    def associate(self, episode: Episode) -> IntArray:
        return self.rollout(episode).bs_ids


def rollout_slots(episode: Episode, slots: IntArray) -> Rollout:
    """Step ``episode.env`` with a given slot sequence (e.g. a :class:`SlotScheme`'s choice).

    :param episode: the episode.
    :param slots: slot of each step, shape (T,).
    """
    actions = np.asarray(slots)
    if actions.shape != (episode.n_steps,):
        raise ReqibaValueError(f"slots must have shape ({episode.n_steps},), got {actions.shape}")

    class _Fixed(PolicyScheme):
        name = "fixed_slots"

        def __init__(self) -> None:
            self._t = 0

        def predict(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
            self._t += 1
            return int(actions[self._t - 1])

    return _Fixed().rollout(episode)


def _reqiba_env(env: gym.Env) -> ReqibaEnv:
    """The ``Reqiba-v0`` env inside ``env``'s wrappers (:func:`_checked_env` checked its config)."""
    return cast(ReqibaEnv, env.unwrapped)


def _checked_env(config: ReqibaConfig, env: gym.Env | None) -> gym.Env:
    if not isinstance(config, ReqibaConfig):
        raise ReqibaValueError(f"config must be a ReqibaConfig, got {type(config).__name__}")
    if env is None:
        return make_env(config)
    if getattr(env.unwrapped, "config", None) != config:
        raise ReqibaValueError("env was built with a different ReqibaConfig than the episode's config")
    return env
