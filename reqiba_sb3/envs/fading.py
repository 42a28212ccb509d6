"""Nakagami-m fast fading of every link (the paper's Appendix), an option of ``Reqiba-v0``.

With ``config.fading == "nakagami"`` the power received from BS i at step t is multiplied by an
independent power gain ``H[t, i] ~ Gamma(m, 1/m)`` (unit mean: the squared envelope of a Nakagami-m
amplitude), with ``m = nakagami_m_los`` on line-of-sight links and ``nakagami_m_nlos`` otherwise.
The formula is the paper's Appendix; the default shapes (10 LoS, 1 NLoS) are the authors'
published code's. The gains multiply the directional SINR of every link (serving and interferers);
the observations (omni powers, distances, LoS) stay fade-free: the UAV cannot see the fading.

The gains of both channel types are drawn for every (step, BS) pair when the episode is generated,
so the draw does not need the (lazily computed) line of sight; the link's LoS then picks one of the
two. Every link's gain is still one independent Gamma(m, 1/m) draw of its own type.

Stream (ours). The gains come from a generator seeded with the episode generator's state after
the world is drawn (:func:`fading_generator`), which reads that state without advancing it. So the
episode generator's own sequence is the same with and without fading: the same seed gives the same
base stations, buildings, trajectory, initial association and every later episode, and only the
SINRs differ. Runs with and without fading are thus paired world by world, and a config without
fading is today's env bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reqiba_sb3.common.errors import ReqibaValueError
from reqiba_sb3.config import ReqibaConfig

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FadingGains:
    """Power gains (linear, unit mean) of one episode's links, indexed ``[t, i]`` (step, BS).

    :param los: the gain of each link if it is line-of-sight, shape (T, N).
    :param nlos: the gain of each link if it is non-line-of-sight, shape (T, N).
    """

    los: FloatArray
    nlos: FloatArray

    def __post_init__(self) -> None:
        for name in ("los", "nlos"):
            a = np.array(getattr(self, name), dtype=np.float64)
            if a.ndim != 2 or not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ReqibaValueError(
                    f"fading gains ({name}) must be a finite (T, N) array of power gains >= 0, got shape {a.shape}"
                )
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if self.los.shape != self.nlos.shape:
            raise ReqibaValueError(f"fading gains: los {self.los.shape} and nlos {self.nlos.shape} shapes differ")

    @classmethod
    def of_links(cls, gains: ArrayLike) -> FadingGains:
        """Given per-link gains (whatever each link's channel type), shape (T, N)."""
        g = np.asarray(gains, dtype=np.float64)
        return cls(g, g)

    @property
    def shape(self) -> tuple[int, int]:
        """(T, N)."""
        return (int(self.los.shape[0]), int(self.los.shape[1]))

    def for_links(self, los: ArrayLike) -> FloatArray:
        """The gain of every link given its line of sight, shape (T, N).

        :param los: True where the link is line-of-sight, shape (T, N).
        """
        return np.where(np.asarray(los, dtype=bool), self.los, self.nlos)

    def at_steps(self, steps: ArrayLike) -> FadingGains:
        """The gains of some steps only (rows ``steps``), e.g. for a scenario of those positions."""
        idx = np.asarray(steps, dtype=np.intp)
        return FadingGains(self.los[idx], self.nlos[idx])


#: Last word of the fading generator's seed (keeps its stream apart from any other use of a state).
_STREAM_TAG = 0x4E414B41  # "NAKA"


def fading_generator(rng: np.random.Generator) -> np.random.Generator:
    """A generator seeded with ``rng``'s current state, which is read, not advanced.

    :param rng: the episode's generator (any NumPy bit generator).
    """
    words: list[int] = []

    def collect(value: object) -> None:
        if isinstance(value, dict):
            for v in value.values():
                collect(v)
        elif isinstance(value, int | np.integer):
            words.append(int(value) & ((1 << 256) - 1))
        elif isinstance(value, np.ndarray):
            words.extend(int(x) for x in value.ravel().astype(np.uint64))

    collect(rng.bit_generator.state)
    return np.random.default_rng(np.random.SeedSequence([*words, _STREAM_TAG]))


def sample_gains(config: ReqibaConfig, shape: tuple[int, int], rng: np.random.Generator) -> FadingGains | None:
    """The gains of one episode (LoS gains first, then NLoS, from :func:`fading_generator` of ``rng``),
    or None without fading; ``rng`` itself is not advanced.

    :param config: supplies ``fading``, ``nakagami_m_los`` and ``nakagami_m_nlos``.
    :param shape: (T, N): steps and base stations.
    :param rng: the episode's generator.
    """
    if config.fading == "none":
        return None
    m_los, m_nlos = config.nakagami_m_los, config.nakagami_m_nlos
    stream = fading_generator(rng)
    los = stream.gamma(m_los, 1.0 / m_los, size=shape)
    nlos = stream.gamma(m_nlos, 1.0 / m_nlos, size=shape)
    return FadingGains(los, nlos)
