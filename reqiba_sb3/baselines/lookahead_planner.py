"""Look-ahead planner (ours, beyond the paper: its conclusion's future work; docs/lookahead.md).

At each decision t: the exact dynamic program of the optimum (:mod:`reqiba_sb3.baselines.optimal`,
handover penalty tau) over the next K steps of IPNN-predicted rates of every BS along the straight
extrapolation of the UAV's current velocity (``Scenario.lookahead_rates``), starting from the
current association; the plan's first decision is taken and the plan is made again at the next
step (receding horizon). It knows only what the UAV knows at t: its position and velocity, the BS
and building maps, the IPNN and the episode's end. NumPy only, no learning, all BSs.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from reqiba_sb3.baselines.base import AssociationScheme, Episode, IntArray
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.envs.lookahead import plan_values

#: Horizon used when neither the scheme nor the scenario (``lookahead_steps``) gives one (ours): on the
#: validation episodes (reset seeds 1_000_000..1_000_029, Table I) K = 5 / 8 / 10 keep 99.94 / 99.96 /
#: 99.98% of the exact optimum at 20 m, 99.80 / 99.93 / 99.95% at 100 m, 99.73 / 99.75 / 99.77% at 200 m
#: (docs/results/lookahead/validation/design_choices.md); 8 gets all but 0.03 points of 10, and is the
#: look-ahead preset's K, so that the planner and the agent see the same by default.
DEFAULT_HORIZON = 8


class LookaheadPlanner(AssociationScheme):
    """Receding-horizon plan over the look-ahead rates of every BS (ties: stay, then the lowest id).

    :param horizon: plan length K >= 1 (steps, the current one included); None: the scenario's
        ``lookahead_steps`` if it is > 0, else :data:`DEFAULT_HORIZON`.
    """

    name: ClassVar[str] = "lookahead_planner"

    def __init__(self, horizon: int | None = None) -> None:
        if horizon is not None and (isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1):
            raise ReqibaValueError(f"horizon={horizon!r} is invalid: allowed None or an integer >= 1")
        self.horizon = horizon

    def horizon_for(self, episode: Episode) -> int:
        """The plan length used on ``episode``."""
        if self.horizon is not None:
            return self.horizon
        return episode.config.lookahead_steps or DEFAULT_HORIZON

    def associate(self, episode: Episode) -> IntArray:
        rates = episode.scenario.lookahead_rates(self.horizon_for(episode))
        return receding_horizon(rates, episode.config.handover_penalty, episode.initial_bs)


def receding_horizon(rates: ArrayLike, tau: float, initial: int) -> IntArray:
    """The serving BS of each decision: the first BS of the best plan over that decision's rates, from
    the association the previous decisions left (exact, :func:`~reqiba_sb3.envs.lookahead.plan_values`).

    Ties: stay, then the lowest id.

    :param rates: each decision's look-ahead rates, shape (T, K, N) (bit/s/Hz).
    :param tau: handover penalty factor in [0, 1].
    :param initial: the association before the first decision.
    :return: serving BS id of each decision, shape (T,).
    """
    values = plan_values(rates, tau)
    steps = values.stay.shape[0]
    out = np.empty(steps, dtype=np.intp)
    serving = int(initial)
    for t in range(steps):
        value = values.switch[t].copy()
        value[serving] = values.stay[t, serving]
        best = int(np.argmax(value))  # the lowest id among equal values
        serving = serving if value[serving] >= value[best] else best
        out[t] = serving
    return out
