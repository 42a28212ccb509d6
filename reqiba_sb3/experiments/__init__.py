"""The paper's experiments: parameter sweeps (``reqiba sweep``) and the one-command demo (``reqiba demo``).

- :func:`run_sweeps`: sweeps of :data:`SWEEPS` (UAV height, BS density, building density,
  beamwidth, handover penalty, turn probability), resumable point by point, on a local process
  pool or Ray (:mod:`reqiba_sb3.experiments.backends`); CSV, Markdown and PNG outputs.
- :class:`SweepSettings`: budgets (episodes, last K, held-out episodes, seeds, preset) and schemes.
- :func:`training_episodes`: the episodes a training run of a given seed plays, for scoring the
  baselines on them (the paper's online protocol).
"""

from reqiba_sb3.experiments.backends import (
    BACKENDS,
    Backend,
    ProcessPoolBackend,
    RayBackend,
    SerialBackend,
    make_backend,
)
from reqiba_sb3.experiments.sweep import (
    LEARNED_SCHEMES,
    NORMALISED_METRICS,
    PROTOCOLS,
    RECORD_FIELDS,
    ROW_COLUMNS,
    SCHEME_LABELS,
    SWEEPS,
    PointSpec,
    PointStore,
    RunReport,
    SweepDefinition,
    SweepResult,
    SweepSettings,
    aggregate_value,
    get_sweep,
    plan_points,
    run_point,
    run_sweeps,
    training_episodes,
)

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
