"""Progress of ``model.learn`` that suits where it prints (ours; see :mod:`reqiba_sb3.common.progress`).

:func:`learn_progress_callback` returns Stable-Baselines3's own ``ProgressBarCallback`` (tqdm.rich, what
``learn(progress_bar=True)`` shows) in a terminal, and a :class:`LogProgressCallback` (a line every 10 % of
the env steps) in a log or CI. Pass it in ``callback`` with ``progress_bar=False``::

    model.learn(total_timesteps, callback=[metrics, learn_progress_callback()], progress_bar=False)
"""

from __future__ import annotations

import sys
from typing import IO, Any

from stable_baselines3.common.callbacks import BaseCallback, ProgressBarCallback

from reqiba_sb3.common.progress import LOG_EVERY, LogProgress, is_interactive


class LogProgressCallback(BaseCallback):
    """``model.learn`` progress as :class:`LogProgress` lines: one every 10 % of the env steps.

    :param file: where to write (default: standard output, where SB3's own bar prints).
    :param every: fraction of the run between two lines.
    """

    def __init__(self, file: IO[str] | None = None, every: float = LOG_EVERY) -> None:
        super().__init__()
        self.file = file
        self.every = every
        self.bar: LogProgress[Any] | None = None

    def _on_training_start(self) -> None:
        # as SB3's ProgressBarCallback: the steps still to run in this learn() call
        total = self.locals["total_timesteps"] - self.model.num_timesteps
        out = sys.stdout if self.file is None else self.file
        self.bar = LogProgress(total=total, desc="training", unit="step", file=out, every=self.every)

    def _on_step(self) -> bool:
        assert self.bar is not None
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


def learn_progress_callback(file: IO[str] | None = None) -> BaseCallback:
    """The progress callback for ``model.learn(..., callback=[..., learn_progress_callback()], progress_bar=False)``.

    :param file: the stream to judge and write to (default: standard output, where SB3's bar prints).
    :return: SB3's ``ProgressBarCallback`` in a terminal, else a :class:`LogProgressCallback`.
    """
    if is_interactive(sys.stdout if file is None else file):
        return ProgressBarCallback()
    return LogProgressCallback(file)
