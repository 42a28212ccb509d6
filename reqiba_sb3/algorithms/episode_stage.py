"""The frozen stage run once per episode instead of once per env step.

:class:`~reqiba_sb3.DoubleDQN` reduces every observation with the frozen IPNN stage when it arrives
from the env (:mod:`reqiba_sb3.policies.frozen_stage`). One call per step spends most of its time
outside the arithmetic (~15 real interferers per candidate row). A ``Reqiba-v0`` episode is built
at reset (:meth:`~reqiba_sb3.envs.ReqibaEnv.episode_batch`), so :class:`EpisodeStageCache` runs the
stage once on all T observations of the episode and then, at each step, takes the row of the
observation that arrived.

It stays the stage's function: a row is used only when the arriving observation's stage inputs
(:attr:`ReqibaExtractor.stage_input_keys`) equal the episode's row (compared exactly), so an
observation that differs (the serving slot of ``candidate_rule="predicted_sinr"`` or ``"lookahead"``
when the serving BS is not among the rule's best, a wrapper that changes observations, an env that is not
``Reqiba-v0``) goes through the stage on its own, as before. The values are those of the stage run
on a batch of T observations instead of one: equal up to float32 rounding (torch's kernels round a
vector's tail differently from its body; about 0.1% of the i_zeta values differ, by one unit in
the last place). This batching is ours.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from reqiba_sb3.policies.frozen_stage import PRECOMPUTED_KEY, FrozenStage, reduce_observations

#: Name of the env method that returns the current episode's observation arrays (``ReqibaEnv.episode_batch``).
EPISODE_BATCH_METHOD = "episode_batch"


@dataclass
class _Episode:
    """One env's current episode: the stage inputs of every step and the stage's output on them."""

    inputs: dict[str, np.ndarray]  # key -> (T, ...)
    output: np.ndarray  # (T, zeta) float32
    hits: int = 0

    @property
    def steps(self) -> int:
        return int(self.output.shape[0])

    def row(self, obs: dict[str, np.ndarray], index: int, t: int) -> np.ndarray | None:
        """The stage's output for ``obs[key][index]`` if it equals row ``t`` of the episode bit for bit (then the
        stage's output on it is the cached one exactly), else None."""
        if not 0 <= t < self.steps:
            return None
        for key, values in self.inputs.items():
            row = np.asarray(obs[key][index])
            if row.shape != values.shape[1:] or row.dtype != values.dtype or row.tobytes() != values[t].tobytes():
                return None
        self.hits += 1
        return self.output[t]


@dataclass
class EpisodeStageCache:
    """Per-env outputs of a frozen stage for the current episodes, and the reduction of arriving observations.

    Use: :meth:`begin` on the observations of a VecEnv reset, then :meth:`arrivals` on what every
    VecEnv step returns. The cache follows each env's step in its episode (0 after a reset, one more
    per step; the terminal observation repeats the last row). With a stage that does not declare
    its inputs (no ``stage_input_keys``) nothing is cached and every observation goes through the
    stage, as without the cache.

    :param stage: the frozen stage (e.g. ``policy.frozen_stage``).
    :param n_envs: number of envs of the VecEnv.
    """

    stage: FrozenStage
    n_envs: int
    #: observations reduced from a cached row / by running the stage on them
    hits: int = 0
    misses: int = 0
    _episodes: list[_Episode | None] = field(default_factory=list)
    _off: list[bool] = field(default_factory=list)
    _rows: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        keys = tuple(getattr(self.stage, "stage_input_keys", ()) or ())
        self.input_keys = keys
        self._episodes = [None] * self.n_envs
        self._off = [not keys] * self.n_envs
        self._rows = [0] * self.n_envs

    def begin(self, env: VecEnv, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The reduced form of the observations ``env.reset()`` returned (every env starts an episode).

        :param env: the VecEnv.
        :param obs: key -> array (n_envs, ...), its raw observations.
        """
        everyone = range(self.n_envs)
        self.start(env, everyone)
        return self.reduce(obs, everyone, self._rows)

    def arrivals(
        self,
        env: VecEnv,
        new_obs: dict[str, np.ndarray],
        dones: np.ndarray,
        terminal: dict[int, dict[str, np.ndarray]],
    ) -> tuple[dict[str, np.ndarray], dict[int, dict[str, np.ndarray]]]:
        """The reduced form of what a VecEnv step returned.

        :param env: the VecEnv (finished envs were reset by it: their new episode is fetched here).
        :param new_obs: key -> array (n_envs, ...), the raw observations of the step.
        :param dones: (n_envs,) episode ends.
        :param terminal: env index -> its raw terminal observation (key -> array, no batch axis), for
            finished envs that have one.
        :return: the reduced ``new_obs``, and env index -> its reduced terminal observation.
        """
        ends = sorted(terminal)
        reduced_ends: dict[int, dict[str, np.ndarray]] = {}
        if ends:
            stacked = {key: np.stack([terminal[i][key] for i in ends]) for key in terminal[ends[0]]}
            reduced = self.reduce(stacked, ends, [self._next_row(i) for i in ends])
            reduced_ends = {i: {key: value[k] for key, value in reduced.items()} for k, i in enumerate(ends)}
        finished = [i for i, done in enumerate(dones) if done]
        for i in range(self.n_envs):
            self._rows[i] += 1
        self.start(env, finished)
        return self.reduce(new_obs, range(self.n_envs), self._rows), reduced_ends

    def _next_row(self, i: int) -> int:
        """The row of env ``i``'s next observation (the last row repeats at the episode's end)."""
        episode = self._episodes[i]
        return self._rows[i] + 1 if episode is None else min(self._rows[i] + 1, episode.steps - 1)

    def start(self, env: VecEnv, indices: Sequence[int]) -> None:
        """Run the stage on the current episode of the envs ``indices`` (whose episode just began).

        An env without :data:`EPISODE_BATCH_METHOD`, or whose previous cached episode never matched an
        observation (e.g. a wrapper changes them), is not cached from then on.

        :param env: the VecEnv.
        :param indices: env indices.
        """
        for i in indices:
            previous = self._episodes[i]
            if previous is not None and previous.hits == 0:
                self._off[i] = True
            self._episodes[i] = None
            self._rows[i] = 0
            if self._off[i]:
                continue
            try:
                (batch,) = env.env_method(EPISODE_BATCH_METHOD, indices=[i])
                inputs = {key: np.asarray(batch[key]) for key in self.input_keys}
            except (AttributeError, KeyError, TypeError):
                self._off[i] = True
                continue
            output = reduce_observations(self.stage, inputs)[PRECOMPUTED_KEY]
            self._episodes[i] = _Episode(inputs, output)

    def reduce(self, obs: dict[str, np.ndarray], envs: Sequence[int], rows: Sequence[int]) -> dict[str, np.ndarray]:
        """The reduced form of a batch of raw observations, ``obs[key][k]`` being env ``envs[k]``'s
        observation expected at row ``rows[k]`` of its episode.

        Observations that match their cached row take it; the others go through the stage together
        (one call, as :func:`~reqiba_sb3.policies.frozen_stage.reduce_observations`).

        :param obs: key -> array (B, ...), raw observations.
        :param envs: env index of each observation, length B.
        :param rows: expected episode row of each observation, length B.
        """
        output: list[np.ndarray | None] = []
        for k, (i, t) in enumerate(zip(envs, rows, strict=True)):
            episode = self._episodes[i]
            output.append(None if episode is None else episode.row(obs, k, t))
        missing = [k for k, value in enumerate(output) if value is None]
        self.hits += len(output) - len(missing)
        self.misses += len(missing)
        if missing:
            computed = reduce_observations(self.stage, {key: value[missing] for key, value in obs.items()})
            for k, value in zip(missing, computed[PRECOMPUTED_KEY], strict=True):
                output[k] = value
        reduced = {key: value for key, value in obs.items() if key not in self.stage.frozen_keys}
        # output is typed list[ndarray | None]: every None was filled in above
        reduced[PRECOMPUTED_KEY] = np.stack(output).astype(np.float32, copy=False)  # type: ignore[arg-type]
        return reduced
