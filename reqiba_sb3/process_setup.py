"""What every ``reqiba`` process sets up before it works: the one place that decides it (ours).

:func:`set_up_process` runs first in the ``reqiba`` command (:mod:`reqiba_sb3.cli`), in the sweeps'
worker processes (:mod:`reqiba_sb3.experiments.backends`) and in the rl-zoo entry point
(:mod:`reqiba_sb3.zoo`): glibc's allocator tuned (:func:`reqiba_sb3.allocator.tune_allocator`) and
NumPy's BLAS on one thread (:func:`reqiba_sb3.threads.limit_blas_threads`). Both are process-wide and
change nothing computed, only its speed (docs/benchmarks.md); importing the package does neither.
A program of your own that builds ``Reqiba-v0`` may call it once for the same.
"""

from __future__ import annotations

from reqiba_sb3.allocator import tune_allocator
from reqiba_sb3.threads import limit_blas_threads


def set_up_process() -> dict[str, bool]:
    """Tune glibc's allocator and run BLAS on one thread, for the whole process.

    :return: ``{"allocator_tuned": ..., "one_blas_thread": ...}``, whether each took effect (False where
        there is no glibc ``mallopt`` or no BLAS library was found).
    """
    return {"allocator_tuned": tune_allocator(), "one_blas_thread": limit_blas_threads(1)}
