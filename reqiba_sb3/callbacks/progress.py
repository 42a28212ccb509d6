"""Progress of ``model.learn`` in the style of every other command (ours; :mod:`reqiba_sb3.common.progress`).

:class:`LearnProgressCallback` draws the bar of :func:`~reqiba_sb3.common.progress.progress_bar` over the env
steps, on standard error: a live tqdm bar in a terminal, a line every 10 % of the steps in a log or CI. Its
time-left estimate restarts when DQN's warm-up ends (``learning_starts``: random steps without gradient steps,
several times faster than the rest). Pass it in ``callback`` with ``progress_bar=False`` (SB3's own bar draws
with rich, on standard output)::

    model.learn(total_timesteps, callback=[metrics, learn_progress_callback()], progress_bar=False)
"""

from __future__ import annotations

from typing import IO, Any

from stable_baselines3.common.callbacks import BaseCallback

from reqiba_sb3.common.progress import LOG_EVERY, progress_bar, restart_rate


class LearnProgressCallback(BaseCallback):
    """``model.learn`` progress over the env steps (:func:`~reqiba_sb3.common.progress.progress_bar`).

    :param file: where to write (default: standard error).
    :param every: in a log, fraction of the run between two lines.
    """

    def __init__(self, file: IO[str] | None = None, every: float = LOG_EVERY) -> None:
        super().__init__()
        self.file = file
        self.every = every
        self.bar: Any = None
        self._warming_up = False

    def _on_training_start(self) -> None:
        # as SB3's ProgressBarCallback: the steps still to run in this learn() call
        total = self.locals["total_timesteps"] - self.model.num_timesteps
        self.bar = progress_bar(total=total, desc="training", unit="step", file=self.file, every=self.every)
        self._warming_up = self.model.num_timesteps < getattr(self.model, "learning_starts", 0)

    def _on_step(self) -> bool:
        assert self.bar is not None
        self.bar.update(self.training_env.num_envs)
        if self._warming_up and self.model.num_timesteps >= getattr(self.model, "learning_starts", 0):
            self._warming_up = False
            restart_rate(self.bar)  # the gradient steps start: the pace of the rest of the run
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


def learn_progress_callback(file: IO[str] | None = None) -> BaseCallback:
    """The progress callback for ``model.learn(..., callback=[..., learn_progress_callback()], progress_bar=False)``.

    :param file: the stream to write to (default: standard error): a live bar on a terminal, lines elsewhere.
    :return: a :class:`LearnProgressCallback`.
    """
    return LearnProgressCallback(file)
