"""Look-ahead features of the REQIBA extractor (ours, beyond the paper; docs/lookahead.md).

From the observation's ``candidate_lookahead_rate`` (B, zeta, K) (IPNN-predicted rates of each slot's
BS along the UAV's current velocity, bit/s/Hz) and ``serving`` (B, zeta), the Q-network gets, per slot:

- the K rates, divided by :data:`RATE_SCALE` (zeta * K features, slot-major);
- the value of the best K-step plan over the slots' rates that chooses this slot now, with the
  handover penalty tau and from the current serving slot (:func:`slot_plan_values`): the look-ahead
  planner's action values restricted to the candidates, divided by ``K * RATE_SCALE`` (zeta);
- that value minus the best slot's, divided by :data:`RATE_SCALE` (zeta; 0 for the plan's choice).

The plan is exact over its window and knows nothing past it (nor the turns ahead, nor the IPNN's
errors): the DQN learns the corrections. Under the paper's candidate rule a BS may fill two slots; the
plan then counts a move between them as a handover (the DQN sees both slots' rates).
"""

from __future__ import annotations

import torch

#: Rates are fed divided by this (bit/s/Hz): the best candidate's rate is mostly 0.5-20 (Table I, 20-200 m).
RATE_SCALE = 10.0


def slot_plan_values(rates: torch.Tensor, serving: torch.Tensor, tau: float) -> torch.Tensor:
    """Value of the best K-step plan over the slots that chooses each slot now, shape (B, zeta) (bit/s/Hz).

    The dynamic program of :func:`reqiba_sb3.envs.lookahead.plan_values` (the exact optimum's) over
    the slots: ``V_K = 0``, ``V_k(j) = max(R_k(j) + V_{k+1}(j), max_{l != j} tau R_k(l) + V_{k+1}(l))``,
    and a slot is worth ``R_0(j) + V_1(j)`` if it serves now, ``tau R_0(j) + V_1(j)`` otherwise.

    :param rates: look-ahead rates, shape (B, zeta, K) (bit/s/Hz).
    :param serving: 1 where the slot's BS is the current association, shape (B, zeta).
    :param tau: handover penalty factor in [0, 1].
    """
    batch, zeta, steps = rates.shape
    v = torch.zeros(batch, zeta, dtype=rates.dtype, device=rates.device)
    slots = torch.arange(zeta, device=rates.device)
    for k in range(steps - 1, 0, -1):
        r = rates[:, :, k]
        w = tau * r + v
        if zeta > 1:
            top = w.topk(2, dim=1)
            best_slot, best, second = top.indices[:, :1], top.values[:, :1], top.values[:, 1:2]
            other = torch.where(slots == best_slot, second, best)
            v = torch.maximum(r + v, other)
        else:
            v = r + v
    now = rates[:, :, 0]
    return torch.where(serving > 0.5, now + v, tau * now + v)


def lookahead_features(rates: torch.Tensor, serving: torch.Tensor, tau: float) -> torch.Tensor:
    """The look-ahead features (module docstring), shape (B, zeta * K + 2 * zeta).

    :param rates: ``candidate_lookahead_rate``, shape (B, zeta, K) (bit/s/Hz).
    :param serving: ``serving``, shape (B, zeta).
    :param tau: handover penalty factor in [0, 1].
    """
    steps = rates.shape[-1]
    plan = slot_plan_values(rates, serving, tau)
    best = plan.max(dim=1, keepdim=True).values
    return torch.cat([rates.flatten(1) / RATE_SCALE, plan / (steps * RATE_SCALE), (plan - best) / RATE_SCALE], dim=1)
