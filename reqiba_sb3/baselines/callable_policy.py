"""Your own association policy as a scheme: a plain Python function evaluated like every baseline.

:class:`CallablePolicy` wraps ``policy(observation, info) -> slot`` (the observation and ``info`` that
``Reqiba-v0`` returns, the slot an int in ``0 .. n_candidates - 1``) as a
:class:`~reqiba_sb3.baselines.base.PolicyScheme`: it steps the environment, one call per decision, so
:func:`reqiba_sb3.evaluation.evaluate_schemes` plays it on the same held-out episodes as the baselines
and the optimum and scores it with the same metric function. ``evaluate_schemes`` wraps a function
(and an SB3 model) by itself: ``evaluate_schemes(config, {"mine": my_policy, "closest": "closest"}, seeds)``.

A policy that keeps state across the decisions of an episode can reset it in ``on_episode_start``, or
subclass :class:`~reqiba_sb3.baselines.base.PolicyScheme` (``start_episode`` and ``predict``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from reqiba_sb3.baselines.base import Episode, PolicyScheme
from reqiba_sb3.common.errors import ReqibaValueError, shorten

#: ``policy(observation, info) -> slot``: the env's observation dict and ``info`` of the decision.
PolicyFunction = Callable[[dict[str, np.ndarray], dict[str, Any]], Any]


class CallablePolicy(PolicyScheme):
    """A Python function as an association scheme: it steps the env, one call per decision.

    The observation holds only what the UAV knows now. ``info`` also holds the true directional SINR of
    each candidate (``candidate_sinr``), which a UAV cannot measure before it points its antenna: a policy
    that reads it is a genie (a bound, like ``genie_greedy``), not a deployable policy.

    :param policy: ``policy(observation, info) -> slot``, called once per decision with the observation
        and ``info`` of that decision (those of ``env.reset`` for the first); the slot is an int (or a
        NumPy integer, or an array of one integer) in ``0 .. n_candidates - 1``.
    :param label: its name in result tables (default: the function's ``__name__``).
    :param on_episode_start: called with the :class:`~reqiba_sb3.baselines.base.Episode` before its
        first decision (to reset the policy's own state); None: nothing.
    :raises ReqibaValueError: ``policy`` is not callable, or (during the evaluation) it returned
        something that is not a slot, naming the label, the value and the allowed slots.
    """

    name: ClassVar[str] = "callable"

    def __init__(
        self,
        policy: PolicyFunction,
        label: str | None = None,
        *,
        on_episode_start: Callable[[Episode], None] | None = None,
    ) -> None:
        if not callable(policy):
            raise ReqibaValueError(
                f"policy={shorten(policy)} is not callable: expected a function policy(observation, info) -> slot"
            )
        if on_episode_start is not None and not callable(on_episode_start):
            raise ReqibaValueError(f"on_episode_start={shorten(on_episode_start)} is not callable (or None)")
        self.policy = policy
        self.label = label if label is not None else str(getattr(policy, "__name__", "policy"))
        self.on_episode_start = on_episode_start
        self._n_slots = 0

    def start_episode(self, episode: Episode) -> None:
        self._n_slots = episode.config.n_candidates
        if self.on_episode_start is not None:
            self.on_episode_start(episode)

    def predict(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        return self.slot_of(self.policy(observation, info))

    def slot_of(self, value: Any) -> int:
        """``value`` as a slot, checked: an integer in ``0 .. n_candidates - 1``.

        :raises ReqibaValueError: naming the label, the value and the allowed slots.
        """
        array = np.asarray(value)
        ok = array.size == 1 and array.dtype.kind in "iu"  # integers only: no floats, no booleans
        slot = int(array.reshape(())) if ok else -1
        if not 0 <= slot < self._n_slots:
            raise ReqibaValueError(
                f"policy {self.label!r} returned {shorten(value)}: expected an int slot in 0..{self._n_slots - 1} "
                "(the candidate to associate with)"
            )
        return slot
