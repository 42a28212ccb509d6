"""Progress bars that suit where they print (ours).

One style for every command (train, evaluate, sweep, demo, the IPNN and prior trainings), always on standard
error so that standard output holds only the results: in a terminal (or a Jupyter notebook) a live tqdm bar.
Anywhere else (a log file, CI, a pipe) a live bar writes one carriage-return update per step into the file;
there :class:`LogProgress` writes one plain line every 10 % of the total instead, e.g. ``evaluate: 30% (30/100
episodes), 4.1 s elapsed, ~9.6 s left``.

The time left is the remaining units at the rate measured since :meth:`LogProgress.restart_rate` (by default
since the start): a run whose first units are quicker than the rest (DQN's random warm-up steps before
``learning_starts``, with no gradient step) restarts it when the slow part begins, so that its estimate is not
too short (tqdm's live bar smooths its rate over the recent updates instead).

- :func:`progress_bar`: a tqdm-compatible factory (``for x in progress_bar(xs, desc=...)``, or
  ``bar = progress_bar(total=n)`` with ``update``/``set_postfix``/``close``).
- :func:`reqiba_sb3.callbacks.progress.learn_progress_callback`: the same choice for ``model.learn``
  (it needs torch, this module does not).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterable, Iterator, Sized
from typing import IO, Any, TypeVar

from tqdm.auto import tqdm

T = TypeVar("T")

#: Fraction of the total between two lines of :class:`LogProgress`.
LOG_EVERY = 0.1


def is_interactive(file: IO[str] | None) -> bool:
    """Whether a live bar suits ``file``: a terminal, or the output of a Jupyter kernel.

    :param file: the stream the bar would write to (None: standard error, tqdm's default).
    """
    file = sys.stderr if file is None else file
    try:
        if file.isatty():
            return True
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False
    ipython = sys.modules.get("IPython")
    shell = ipython.get_ipython() if ipython is not None and hasattr(ipython, "get_ipython") else None
    return shell is not None and "IPKernelApp" in getattr(shell, "config", {})


def _duration(seconds: float) -> str:
    if seconds < 60:
        return f"{seconds:.1f} s"
    minutes, seconds = divmod(round(seconds), 60)
    return f"{minutes} min {seconds:02d} s" if minutes < 60 else f"{minutes // 60} h {minutes % 60:02d} min"


class LogProgress(Iterable[T]):
    """A tqdm-compatible progress report for logs: one line every ``every`` of ``total``, nothing in between.

    Without a total (an iterable with no ``len`` and no ``total``) it writes one line when closed.

    :param iterable: what to iterate over (optional: else call :meth:`update`).
    :param total: the number of expected updates (default ``len(iterable)``).
    :param desc: the label that starts each line.
    :param unit: what one update counts (``"episode"``; pluralised with an ``s``).
    :param file: where to write (default: standard error).
    :param every: fraction of ``total`` between two lines, in (0, 1].
    :param disable: write nothing.
    :param kwargs: other tqdm arguments, accepted and ignored (``leave``, ``dynamic_ncols``, ...).
    """

    def __init__(
        self,
        iterable: Iterable[T] | None = None,
        *,
        total: float | None = None,
        desc: str | None = None,
        unit: str = "it",
        file: IO[str] | None = None,
        every: float = LOG_EVERY,
        disable: bool = False,
        **kwargs: Any,
    ) -> None:
        if not 0 < every <= 1:
            raise ValueError(f"every={every!r} is invalid: allowed a fraction in (0, 1]")
        if total is None and isinstance(iterable, Sized):
            total = len(iterable)
        self.iterable = iterable
        self.total = total
        self.desc = desc
        self.unit = unit
        self.file = file
        self.every = every
        self.disable = disable
        self.n: float = 0
        self.postfix = ""
        self.start = time.monotonic()
        self._printed_step = 0
        self._closed = False
        self._rate_n: float = 0
        self._rate_start = self.start

    def __iter__(self) -> Iterator[T]:
        if self.iterable is None:
            raise TypeError("LogProgress built without an iterable: call update() instead")
        try:
            for item in self.iterable:
                yield item
                self.update(1)
        finally:
            self.close()

    def __len__(self) -> int:
        return int(self.total or 0)

    def __enter__(self) -> LogProgress[T]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def restart_rate(self) -> None:
        """Measure the rate of the time-left estimate from now on (the units so far ran at another pace)."""
        self._rate_n = self.n
        self._rate_start = time.monotonic()

    def seconds_left(self) -> float | None:
        """The estimated time left (s): the remaining units at the rate since :meth:`restart_rate` (None: no
        total, done, or no unit since)."""
        done = self.n - self._rate_n
        if not self.total or not 0 < self.n < self.total or done <= 0:
            return None
        return (time.monotonic() - self._rate_start) * (self.total - self.n) / done

    def _line(self) -> str:
        elapsed = time.monotonic() - self.start
        units = f"{self.unit}s" if self.n != 1 else self.unit
        n = f"{self.n:g}" if isinstance(self.n, float) else str(self.n)
        head = f"{self.desc}: " if self.desc else ""
        if self.total:
            line = f"{head}{100 * self.n / self.total:.0f}% ({n}/{self.total:g} {units}), {_duration(elapsed)} elapsed"
            left = self.seconds_left()
            if left is not None:
                line += f", ~{_duration(left)} left"
        else:
            line = f"{head}{n} {units} in {_duration(elapsed)}"
        return line + (f", {self.postfix}" if self.postfix else "")

    def _write(self) -> None:
        print(self._line(), file=sys.stderr if self.file is None else self.file, flush=True)

    def update(self, n: float = 1) -> None:
        """Count ``n`` more units; write a line when a new ``every`` of the total is reached."""
        self.n += n
        if self.disable or not self.total:
            return
        step = math.floor(self.n / self.total / self.every + 1e-9)
        if step > self._printed_step:
            self._printed_step = step
            self._write()

    def set_postfix(self, ordered_dict: dict[str, Any] | None = None, refresh: bool = True, **kwargs: Any) -> None:
        """Values appended to the next lines (``val_rmse_db=0.213``), as tqdm's ``set_postfix``."""
        values = {**(ordered_dict or {}), **kwargs}
        self.postfix = ", ".join(f"{k}={v}" for k, v in values.items())

    def set_description(self, desc: str | None = None, refresh: bool = True) -> None:
        """Change the label that starts each line."""
        self.desc = desc

    def refresh(self) -> None:
        """Nothing to redraw (tqdm compatibility)."""

    def close(self) -> None:
        """Write the last line if the last update did not (stopped early, or no total)."""
        if self._closed:
            return
        self._closed = True
        if not self.disable and (not self.total or self.n < self.total) and (self.n or not self.total):
            self._write()


def progress_bar(
    iterable: Iterable[T] | None = None, *, file: IO[str] | None = None, every: float = LOG_EVERY, **kwargs: Any
) -> Any:
    """A live tqdm bar where it suits (:func:`is_interactive`), else a :class:`LogProgress`.

    :param iterable: what to iterate over (optional).
    :param file: where to write (default: standard error, as tqdm).
    :param every: for :class:`LogProgress`: fraction of the total between two lines.
    :param kwargs: tqdm's arguments (``total``, ``desc``, ``unit``, ``disable``, ...).
    :return: a ``tqdm.auto.tqdm`` or a :class:`LogProgress`; both iterate, ``update``, ``set_postfix``
        and ``close``.
    """
    if is_interactive(file):
        return tqdm(iterable, file=sys.stderr if file is None else file, **kwargs)
    return LogProgress(iterable, file=file, every=every, **kwargs)


def restart_rate(bar: Any) -> None:
    """:meth:`LogProgress.restart_rate` of ``bar`` (a tqdm bar smooths its rate itself: nothing to do)."""
    if isinstance(bar, LogProgress):
        bar.restart_rate()
