"""Where sweep points run: in this process, in a local process pool, or on a Ray cluster.

A backend maps a picklable, module-level function over a list of items and yields
``(index, result)`` pairs as the calls finish (in completion order); a call that raised yields its
exception instead of a result, so one failed point does not stop the others. Workers only compute:
they return everything they produced (records, file contents) and the caller writes the files, so
a Ray worker on another machine needs no shared file system.

- :class:`SerialBackend`: one call after the other in this process.
- :class:`ProcessPoolBackend`: ``concurrent.futures.ProcessPoolExecutor`` with ``spawn`` workers
  (safe with torch; each worker runs torch with one thread). Workers die with the process that
  started them, even when it is SIGKILLed (:func:`exit_with_parent`), so no orphan keeps computing.
- :class:`RayBackend`: Ray tasks of one CPU each, on a local Ray instance or an existing cluster
  (``address``); needs the optional extra ``reqiba-sb3[ray]``.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import multiprocessing
import os
import signal
import sys
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, TypeVar

from reqiba_sb3.common.checks import check_int
from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.common.extras import require
from reqiba_sb3.common.process import set_up_process

T = TypeVar("T")
R = TypeVar("R")

#: Backend names accepted by :func:`make_backend`.
BACKENDS = ("local", "ray")


class Backend(ABC):
    """Runs ``fn(item)`` for every item and yields ``(index, result or exception)`` as calls finish."""

    #: Name used in logs.
    name: str = "backend"

    @abstractmethod
    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[tuple[int, R | BaseException]]:
        """Yield ``(i, fn(items[i]))`` in completion order; an exception raised by a call is yielded
        in place of its result.

        :param fn: a module-level (picklable) function.
        :param items: its arguments, one call each (picklable).
        """

    def close(self) -> None:  # noqa: B027 - optional hook, most backends hold nothing
        """Release the workers (default: nothing)."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def describe(self) -> str:
        """One line for logs."""
        return self.name


class SerialBackend(Backend):
    """Every call in this process, one after the other (``--workers 1``)."""

    name = "serial"

    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[tuple[int, R | BaseException]]:
        for i, item in enumerate(items):
            try:
                result: R | BaseException = fn(item)
            except Exception as err:  # reported by the caller; KeyboardInterrupt still stops the sweep
                result = err
            yield i, result

    def describe(self) -> str:
        return "serial (this process)"


#: Linux ``prctl`` option: signal to receive when the parent dies (``<linux/prctl.h>``).
_PR_SET_PDEATHSIG = 1
#: How often a worker checks that its parent is still alive (s).
PARENT_POLL_S = 1.0


def exit_with_parent(parent_pid: int, poll_s: float = PARENT_POLL_S) -> None:
    """Make this process end when process ``parent_pid`` (its parent) ends, however the parent died.

    On Linux the kernel sends SIGKILL at the parent's death (``prctl(PR_SET_PDEATHSIG)``); everywhere a
    daemon thread also polls ``os.getppid()`` every ``poll_s`` seconds and exits the process when it
    changes (an orphan is re-parented). Either way no worker outlives a SIGKILLed sweep.

    :param parent_pid: pid of the process that started this one.
    :param poll_s: polling period (s).
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the death signal was armed
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="reqiba-parent-watch", daemon=True).start()


def _init_worker(parent_pid: int) -> None:
    """Pool worker start-up: die with the parent; glibc's allocator tuned; one BLAS and one torch thread
    (small networks and matrices; several processes share the cores)."""
    exit_with_parent(parent_pid)
    set_up_process()  # as the reqiba command (one BLAS thread: NumPy is loaded, OMP_NUM_THREADS is too late for it)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    # Imported where used: after OMP_NUM_THREADS is set (torch reads it on import), and torch is what
    # importing this module must not load (the torch-free import).
    import torch

    torch.set_num_threads(1)


class ProcessPoolBackend(Backend):
    """A local pool of ``workers`` processes started with ``spawn``.

    :param workers: number of worker processes (>= 1).
    """

    name = "local"

    def __init__(self, workers: int) -> None:
        self.workers = _checked_workers(workers)

    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[tuple[int, R | BaseException]]:
        if not items:
            return
        context = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(items)),
            mp_context=context,
            initializer=_init_worker,
            initargs=(os.getpid(),),
        )
        futures: dict[Future[R], int] = {}
        try:
            futures = {pool.submit(fn, item): i for i, item in enumerate(items)}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in sorted(done, key=futures.__getitem__):
                    err = future.exception()
                    yield futures[future], (err if err is not None else future.result())
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def describe(self) -> str:
        return f"local process pool ({self.workers} worker{'s' if self.workers > 1 else ''}, spawn)"


class RayBackend(Backend):
    """Ray tasks (one CPU each).

    If Ray is already initialised (e.g. by the caller, or a test), that instance is used and left
    running. Otherwise ``ray.init(address=address)`` connects to a cluster when ``address`` is given
    ("auto", "ray://host:10001", "host:6379"), or starts a local instance with ``num_cpus`` CPUs and
    no dashboard; the backend shuts down what it started in :meth:`close`.

    :param address: Ray cluster address, or None for a local instance.
    :param num_cpus: CPUs of the local instance (None: all cores); ignored with ``address``.
    """

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        ray = require("ray", "ray", "--backend ray")
        self._ray = ray
        self._started = False
        if num_cpus is not None:
            _checked_workers(num_cpus)
        if not ray.is_initialized():
            if address:
                ray.init(address=address, logging_level="warning")
            else:
                ray.init(num_cpus=num_cpus, include_dashboard=False, logging_level="warning")
            self._started = True

    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Iterator[tuple[int, R | BaseException]]:
        ray = self._ray
        remote = ray.remote(num_cpus=1, max_retries=0)(fn)
        refs = {remote.remote(item): i for i, item in enumerate(items)}
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    try:
                        result: Any = ray.get(ref)
                    except ray.exceptions.RayTaskError as err:
                        cause = getattr(err, "cause", None)
                        result = cause if isinstance(cause, BaseException) else err
                    except ray.exceptions.RayError as err:  # worker died, object lost, ...
                        result = err
                    yield refs[ref], result
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
        self._started = False

    def describe(self) -> str:
        resources = self._ray.cluster_resources()
        return f"ray ({int(resources.get('CPU', 0))} CPUs, {len(self._ray.nodes())} node(s))"


def make_backend(name: str = "local", workers: int | None = None, address: str | None = None) -> Backend:
    """The backend called ``name``.

    :param name: "local" (``workers`` processes; 1 runs in this process) or "ray".
    :param workers: local worker processes, or the CPUs of a local Ray instance (default: all cores).
    :param address: Ray cluster address (only with "ray").
    """
    if name not in BACKENDS:
        raise ReqibaValueError(f"backend={name!r} is unknown: allowed {list(BACKENDS)}")
    if address is not None and name != "ray":
        raise ReqibaValueError(f"address={address!r} is only used by backend='ray', not backend={name!r}")
    if name == "ray":
        return RayBackend(address=address, num_cpus=workers)
    n = default_workers() if workers is None else _checked_workers(workers)
    return SerialBackend() if n == 1 else ProcessPoolBackend(n)


def default_workers() -> int:
    """Number of usable cores (the default ``--workers``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _checked_workers(workers: int) -> int:
    return check_int("workers", workers, 1)
