"""Baseline association schemes and reference bounds (paper Sections V-VII; docs/baselines.md).

Every scheme maps an :class:`Episode` to the serving BS of each step, shape (T,)
(:meth:`AssociationScheme.associate`); :func:`reqiba_sb3.evaluation.episode_metrics` scores any
such sequence. ``BASELINES`` maps each registry name to its scheme class:

==================== ========== ===============================================================
name                 picks from decision
==================== ========== ===============================================================
closest              all BSs    closest BS at every step (slot 0 under the paper rule)
omni_sinr            all BSs    highest omni-directional SINR (= strongest BS) at every step
mean_distance        all BSs    one BS all episode: shortest mean distance over the trajectory
angle                all BSs    one BS all episode: best aligned with the flight direction
ipnn_only            candidates lowest IPNN-estimated interference (needs reqiba_sb3.policies)
ipnn_sinr            all BSs    highest IPNN-predicted directional SINR at every step (ours, NumPy)
lookahead_planner    all BSs    receding-horizon exact plan over IPNN-predicted rates along the
                                current velocity (ours, NumPy; docs/lookahead.md)
prior_supervised     candidates Galkin-2020 classifier (shipped weights, ``reqiba prior-train``)
random               candidates uniformly random slot (seeded)
genie_greedy         candidates highest true directional SINR (myopic reference)
optimum_candidates   candidates exact optimum restricted to the candidate slots (DP)
optimum              all BSs    exact optimum of the paper's problem (DP, upper bound)
==================== ========== ===============================================================

"candidates" schemes pick among the slots of the scenario's ``candidate_rule`` (the paper's, or the predicted-SINR
rule). Importing this package does not import torch (the IPNN and classifier load on first use).

Your own policy: :class:`CallablePolicy` wraps a function ``policy(observation, info) -> slot``
(``reqiba_sb3.evaluation.evaluate_schemes`` also takes the function itself, or an SB3 model).
"""

from __future__ import annotations

import importlib.util
from typing import Any

from reqiba_sb3.baselines.base import (
    AssociationScheme,
    Episode,
    PolicyScheme,
    Rollout,
    SlotScheme,
    make_env,
    rollout_slots,
)
from reqiba_sb3.baselines.callable_policy import CallablePolicy, PolicyFunction
from reqiba_sb3.baselines.genie import GenieGreedy
from reqiba_sb3.baselines.heuristics import AngleAlignment, Closest, MeanDistance, OmniSinr, RandomAssociation
from reqiba_sb3.baselines.ipnn_only import IpnnOnly
from reqiba_sb3.baselines.ipnn_sinr import IpnnSinr
from reqiba_sb3.baselines.lookahead_planner import LookaheadPlanner
from reqiba_sb3.baselines.optimal import CandidateOptimum, Optimum, optimal_association, sequence_value
from reqiba_sb3.baselines.prior_supervised import PriorSupervised
from reqiba_sb3.common.errors import ReqibaValueError

#: Registry name -> scheme class (instantiate with no arguments for the default scheme).
BASELINES: dict[str, type[AssociationScheme]] = {
    cls.name: cls
    for cls in (
        Closest,
        OmniSinr,
        MeanDistance,
        AngleAlignment,
        IpnnOnly,
        IpnnSinr,
        LookaheadPlanner,
        PriorSupervised,
        RandomAssociation,
        GenieGreedy,
        CandidateOptimum,
        Optimum,
    )
}


def available_baselines() -> list[str]:
    """Registry names whose dependencies are importable (``ipnn_only`` needs ``reqiba_sb3.policies``)."""
    has_ipnn = importlib.util.find_spec("reqiba_sb3.policies") is not None
    return [name for name in BASELINES if has_ipnn or name != IpnnOnly.name]


def make_baseline(name: str, **kwargs: Any) -> AssociationScheme:
    """Instantiate a registered scheme by name.

    :param name: a key of :data:`BASELINES`.
    :param kwargs: keyword arguments of the scheme's class (e.g. ``seed`` for ``random``).
    """
    try:
        cls = BASELINES[name]
    except KeyError:
        raise ReqibaValueError(f"unknown baseline {name!r}: allowed {sorted(BASELINES)}") from None
    return cls(**kwargs)


__all__ = [
    "BASELINES",
    "AngleAlignment",
    "AssociationScheme",
    "CallablePolicy",
    "CandidateOptimum",
    "Closest",
    "Episode",
    "GenieGreedy",
    "IpnnOnly",
    "IpnnSinr",
    "LookaheadPlanner",
    "MeanDistance",
    "OmniSinr",
    "Optimum",
    "PolicyFunction",
    "PolicyScheme",
    "PriorSupervised",
    "RandomAssociation",
    "Rollout",
    "SlotScheme",
    "available_baselines",
    "make_baseline",
    "make_env",
    "optimal_association",
    "rollout_slots",
    "sequence_value",
]
