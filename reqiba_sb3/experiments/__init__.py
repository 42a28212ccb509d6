"""The paper's experiments: parameter sweeps (``reqiba sweep``) and the one-command demo (``reqiba demo``).

- :func:`run_sweeps`: sweeps of :data:`SWEEPS` (UAV height, BS density, building density,
  beamwidth, handover penalty, turn probability), resumable point by point, on a local process
  pool or Ray (:mod:`reqiba_sb3.experiments.backends`); CSV, Markdown and PNG outputs.
- :class:`SweepSettings`: budgets (episodes, last K, held-out episodes, seeds, preset) and schemes.
- :func:`training_episodes`: the episodes a training run of a given seed plays, for scoring the
  baselines on them (the paper's online protocol).
"""

from reqiba_sb3.experiments.aggregation import ROW_COLUMNS, aggregate_value
from reqiba_sb3.experiments.backends import (
    BACKENDS,
    Backend,
    ProcessPoolBackend,
    RayBackend,
    SerialBackend,
    make_backend,
)
from reqiba_sb3.experiments.definitions import (
    LEARNED_SCHEMES,
    NORMALISED_METRICS,
    PROTOCOLS,
    SCHEME_LABELS,
    SWEEPS,
    SweepDefinition,
    get_sweep,
)
from reqiba_sb3.experiments.points import RECORD_FIELDS, PointSpec, plan_points, run_point, training_episodes
from reqiba_sb3.experiments.settings import SweepSettings
from reqiba_sb3.experiments.store import PointStore
from reqiba_sb3.experiments.sweep import RunReport, SweepResult, run_sweeps

__all__ = [
    "BACKENDS",
    "LEARNED_SCHEMES",
    "NORMALISED_METRICS",
    "PROTOCOLS",
    "RECORD_FIELDS",
    "ROW_COLUMNS",
    "SCHEME_LABELS",
    "SWEEPS",
    "Backend",
    "PointSpec",
    "PointStore",
    "ProcessPoolBackend",
    "RayBackend",
    "RunReport",
    "SerialBackend",
    "SweepDefinition",
    "SweepResult",
    "SweepSettings",
    "aggregate_value",
    "get_sweep",
    "make_backend",
    "plan_points",
    "run_point",
    "run_sweeps",
    "training_episodes",
]
