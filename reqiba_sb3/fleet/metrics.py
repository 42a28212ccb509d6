"""A fleet episode's totals: fleet sum, per-UAV throughput, Jain's fairness, handovers per minute."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike


def jain_fairness(values: ArrayLike) -> float:
    """Jain's fairness index ``(sum x)^2 / (N * sum x^2)`` of non-negative values, in [1/N, 1] (1: all equal).

    :param values: one value per UAV, shape (N,); all zero gives 1 (nobody is favoured).
    """
    x = np.asarray(values, dtype=np.float64)
    square = float(np.sum(x * x))
    return 1.0 if square == 0.0 else float(np.sum(x) ** 2 / (x.size * square))


@dataclass(frozen=True)
class FleetMetrics:
    """Totals of one fleet episode.

    :param fleet_throughput: sum over UAVs and steps of the shared, penalised rewards (bit/s/Hz summed over steps).
    :param per_uav: each UAV's throughput, a tuple of N floats (bit/s/Hz summed over steps).
    :param jain: Jain's fairness index of ``per_uav``.
    :param handovers: handovers of the whole fleet.
    :param handover_rate_per_min: mean per UAV, ``60 * handovers / (N * T * step_s)`` (1/min).
    """

    fleet_throughput: float
    per_uav: tuple[float, ...]
    jain: float
    handovers: int
    handover_rate_per_min: float

    def to_dict(self) -> dict[str, object]:
        """The totals as a plain dict (``per_uav`` as a list)."""
        out = asdict(self)
        out["per_uav"] = list(self.per_uav)
        return out


def fleet_metrics(rewards: ArrayLike, handovers: ArrayLike, step_s: float) -> FleetMetrics:
    """The totals of an episode from every UAV's rewards and handover flags.

    :param rewards: shape (N, T) (bit/s/Hz).
    :param handovers: shape (N, T), True on handover steps.
    :param step_s: the step duration (s).
    """
    r = np.asarray(rewards, dtype=np.float64)
    h = np.asarray(handovers, dtype=bool)
    per_uav = r.sum(axis=1)
    count = int(h.sum())
    return FleetMetrics(
        fleet_throughput=float(per_uav.sum()),
        per_uav=tuple(float(v) for v in per_uav),
        jain=jain_fairness(per_uav),
        handovers=count,
        handover_rate_per_min=60.0 * count / (r.size * step_s),
    )
