"""Exploration-rate schedules for :class:`reqiba_sb3.DoubleDQN`."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ExponentialEpsilon:
    """Per-episode exponential decay (paper Table II): ``max(final, initial * decay**episodes)``.

    :param initial: epsilon before the first finished episode.
    :param final: floor.
    :param decay: factor applied at every finished episode, in (0, 1].
    """

    initial: float = 1.0
    final: float = 0.001
    decay: float = 0.995

    def __post_init__(self) -> None:
        if not 0.0 < self.decay <= 1.0:
            raise ValueError(f"exploration_decay={self.decay!r} is out of range: allowed (0, 1]")
        if not 0.0 <= self.final <= self.initial <= 1.0:
            raise ValueError(
                f"exploration_final_eps={self.final!r}, exploration_initial_eps={self.initial!r}: "
                "allowed 0 <= final <= initial <= 1"
            )

    def __call__(self, episodes: int) -> float:
        """Epsilon after ``episodes`` finished episodes."""
        return max(self.final, self.initial * self.decay**episodes)
