"""The paper's experiments: parameter sweeps (``reqiba sweep``) and the one-command demo (``reqiba demo``).

- :func:`run_sweeps`: sweeps of :data:`SWEEPS` (UAV height, BS density, building density,
  beamwidth, handover penalty, turn probability), resumable point by point, on a local process
  pool or Ray (:mod:`reqiba_sb3.experiments.sweep.backends`); CSV (:data:`SWEEP_COLUMNS`), Markdown and
  PNG outputs; a per-seed CSV (:data:`PER_SEED_COLUMNS`); every row by the one summary rule
  (:func:`~reqiba_sb3.evaluation.statistics.summarise`: per seed ratios of means, their mean over the seeds,
  two-level bootstrap intervals).
- :class:`SweepSettings`: budgets (episodes, last K, held-out episodes, seeds, preset), the learned
  variants (``interference``: modes or (mode, candidate rule) pairs) and the baselines.
- :func:`training_episodes`: the episodes a training run of a given seed plays, for scoring the
  baselines on them (the paper's online protocol).
"""

from reqiba_sb3.experiments.sweep.aggregation import (
    PER_SEED_COLUMNS,
    SWEEP_COLUMNS,
    aggregate_value,
    aggregate_value_per_seed,
)
from reqiba_sb3.experiments.sweep.backends import (
    BACKENDS,
    Backend,
    ProcessPoolBackend,
    RayBackend,
    SerialBackend,
    make_backend,
)
from reqiba_sb3.experiments.sweep.definitions import NORMALISED_METRICS, PROTOCOLS, SWEEPS, SweepDefinition, get_sweep
from reqiba_sb3.experiments.sweep.points import (
    POINT_RECORD_FIELDS,
    PointSpec,
    plan_points,
    run_point,
    training_episodes,
)
from reqiba_sb3.experiments.sweep.runner import RunReport, SweepResult, run_sweeps
from reqiba_sb3.experiments.sweep.settings import SweepSettings, default_learned
from reqiba_sb3.experiments.sweep.store import DamagedPointError, PointStore

__all__ = [
    "BACKENDS",
    "NORMALISED_METRICS",
    "PER_SEED_COLUMNS",
    "POINT_RECORD_FIELDS",
    "PROTOCOLS",
    "SWEEPS",
    "SWEEP_COLUMNS",
    "Backend",
    "DamagedPointError",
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
    "aggregate_value_per_seed",
    "default_learned",
    "get_sweep",
    "make_backend",
    "plan_points",
    "run_point",
    "run_sweeps",
    "training_episodes",
]
