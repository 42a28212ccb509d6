"""The zeta candidate slots of every step under each candidate rule (``ReqibaConfig.candidate_rule``).

- :attr:`~reqiba_sb3.config.CandidateRule.PAPER`: slots 0..zeta/2-1 the closest BSs by distance, slots
  zeta/2.. the strongest by omni power, both in order (duplicates kept, as in the paper's Section IV.A and the
  authors' code).
- :attr:`~reqiba_sb3.config.CandidateRule.PREDICTED_SINR`: the zeta BSs with the highest IPNN-predicted
  directional SINR, best first (ties: lower id first), no duplicates (ours; docs/model.md §11).
- :attr:`~reqiba_sb3.config.CandidateRule.LOOKAHEAD`: the zeta BSs with the highest value of the best
  ``lookahead_steps``-step plan over the IPNN-predicted rates along the current velocity that switches to them
  now (:func:`~reqiba_sb3.envs.lookahead.plan_values`), best first (ties: lower id first), no duplicates (ours,
  docs/lookahead.md).

Under the rules with distinct slots the env additionally keeps the serving BS in the last slot when it is not
among them (:mod:`reqiba_sb3.envs.observations`; not part of these arrays).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from reqiba_sb3.config import CandidateRule, ReqibaConfig
from reqiba_sb3.envs.lookahead import plan_values
from reqiba_sb3.envs.ordering import stable_argsort

IntArray = NDArray[np.intp]
FloatArray = NDArray[np.float64]


class CandidateWorld(Protocol):
    """What the rules read of an episode's world (:class:`~reqiba_sb3.envs.scenario.Scenario` has it)."""

    @property
    def config(self) -> ReqibaConfig:
        """The scenario configuration (its ``n_candidates``, ``candidate_rule`` and ``handover_penalty``)."""
        ...

    @property
    def distance_order(self) -> IntArray:
        """BS ids sorted by distance at each step (closest first, stable), shape (T, N)."""
        ...

    @property
    def power_order(self) -> IntArray:
        """BS ids sorted by omni power at each step (strongest first, stable), shape (T, N)."""
        ...

    @property
    def predicted_sinr(self) -> FloatArray:
        """IPNN-predicted directional SINR of every BS, shape (T, N) (linear)."""
        ...

    def lookahead_rates(self, steps: int | None = None) -> FloatArray:
        """IPNN-predicted rates along the current velocity, shape (T, K, N) (bit/s/Hz)."""
        ...


def candidate_ids(world: CandidateWorld) -> IntArray:
    """Candidate BS of each slot, shape (T, zeta), by the world's ``config.candidate_rule`` (module docstring).

    :param world: the episode's world.
    """
    return _RULES[world.config.candidate_rule](world, world.config.n_candidates)


def needed_base_stations(rule: CandidateRule, n_candidates: int) -> int:
    """The fewest BSs that fill the slots of ``rule``: zeta when the slots are distinct, zeta/2 otherwise.

    :param rule: the candidate rule.
    :param n_candidates: zeta.
    """
    return n_candidates if rule.distinct else n_candidates // 2


def _paper(world: CandidateWorld, zeta: int) -> IntArray:
    half = zeta // 2
    return np.concatenate([world.distance_order[:, :half], world.power_order[:, :half]], axis=1)


def _predicted_sinr(world: CandidateWorld, zeta: int) -> IntArray:
    return stable_argsort(-world.predicted_sinr)[:, :zeta]


def _lookahead(world: CandidateWorld, zeta: int) -> IntArray:
    switch = plan_values(world.lookahead_rates(), world.config.handover_penalty).switch
    return stable_argsort(-switch)[:, :zeta]


_RULES: dict[CandidateRule, Callable[[CandidateWorld, int], IntArray]] = {
    CandidateRule.PAPER: _paper,
    CandidateRule.PREDICTED_SINR: _predicted_sinr,
    CandidateRule.LOOKAHEAD: _lookahead,
}
