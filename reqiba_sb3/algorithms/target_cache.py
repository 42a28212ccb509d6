"""Target-network Q-values of the replay buffer's next observations, kept until they change.

Every gradient step of :class:`~reqiba_sb3.DoubleDQN` scores its batch's next observations with the
target network. That network changes only at target updates (every 5 episodes with the paper's
schedule, i.e. every 500 env steps at T = 100), and a stored transition only when its slot is
written again; in between, the same transitions are scored again and again (at the ``paper``
preset each step samples 2048 of 10 000 stored transitions). :class:`TargetQCache` keeps each
stored transition's target Q-values and recomputes only those that are stale: written since, or
computed with other target parameters (an exact comparison with a snapshot of them, so any change
is seen, whoever makes it).

Stale values are recomputed in forward passes of exactly ``batch_size`` rows (the batch's stale
transitions, then other stale ones, then repeats), the size of the uncached forward pass. A
row's Q-values do not depend on the other rows of a forward pass of a given size (checked:
``tests/test_fast_paths.py`` trains the same short runs with and without the cache and compares
the parameters), so the TD targets are those of the uncached computation. With the replay ratios
of the presets about a third of the target passes remain. When a row's values are also the same in
a pass of :data:`SMALL_PASS_ROWS` rows as in a pass of ``batch_size`` rows (true of the BLAS builds
measured here for every pass of 4 to 2048 rows; checked bit for bit once per cache on stored rows,
and else not used), the passes have that size: at the ``paper`` preset a transition is new at every
env step and a batch meets one of the few newest about every third step, which then costs a pass of
64 rows instead of 2048. This cache is ours.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch as th
from torch import nn

from reqiba_sb3.policies.frozen_stage import FEATURES_KEY

#: Rows of a refresh pass when that gives the values of a ``batch_size`` pass (``TargetQCache._pass_size``).
SMALL_PASS_ROWS = 64


class CountedReplayBuffer(Protocol):
    """What :class:`TargetQCache` reads of a replay buffer: SB3's ``DictReplayBuffer`` attributes and the write
    counts of ours (:class:`~reqiba_sb3.algorithms.FrozenFeatureReplayBuffer`,
    :class:`~reqiba_sb3.algorithms.TrimmedReplayBuffer`)."""

    buffer_size: int
    n_envs: int
    pos: int
    full: bool
    next_observations: dict[str, np.ndarray]
    #: writes per slot, shape (buffer_size,)
    write_count: np.ndarray
    #: the rows ``slot * n_envs + env`` of the last sample
    last_sampled_rows: np.ndarray


class TargetQCache:
    """Target Q-values (n_actions,) of every (slot, env) row of a replay buffer that counts its writes.

    :param buffer: a replay buffer with ``write_count`` (writes per slot, shape (buffer_size,)),
        ``last_sampled_rows`` (the rows ``slot * n_envs + env`` of its last sample) and Dict
        ``next_observations`` (:class:`~reqiba_sb3.algorithms.FrozenFeatureReplayBuffer`,
        :class:`~reqiba_sb3.algorithms.TrimmedReplayBuffer`).
    :param n_actions: number of actions.
    :param batch_size: rows per forward pass of the target network (the training batch size).
    """

    def __init__(self, buffer: CountedReplayBuffer, n_actions: int, batch_size: int) -> None:
        self.buffer = buffer
        self.batch_size = int(batch_size)
        rows = buffer.buffer_size * buffer.n_envs
        self.values = th.zeros((rows, n_actions))
        #: the slot's write count when the row's value was computed (-1: never)
        self._stamp = np.full(rows, -1, dtype=np.int64)
        self._snapshot: list[th.Tensor] | None = None
        #: whether refresh passes of SMALL_PASS_ROWS rows give the values of batch_size passes (None: not checked yet)
        self._small_pass: bool | None = None
        self._tensors: list[th.Tensor] = []
        self._tensors_of: nn.Module | None = None
        #: rows computed by the target network, and rows served (statistics)
        self.computed_rows = 0
        self.served_rows = 0

    def target_q(self, q_net_target: nn.Module) -> th.Tensor:
        """The target Q-values (B, n_actions) of the buffer's last sample, as ``q_net_target`` gives them.

        :param q_net_target: the target network.
        """
        self._check_parameters(q_net_target)
        rows = self.buffer.last_sampled_rows
        n_envs = self.buffer.n_envs
        written = self.buffer.write_count if n_envs == 1 else np.repeat(self.buffer.write_count, n_envs)
        stale = self._stamp[rows] != written[rows]
        if stale.any():
            self._refresh(q_net_target, np.unique(rows[stale]), written)
        self.served_rows += rows.size
        return self.values[th.as_tensor(rows)]

    def _check_parameters(self, q_net_target: nn.Module) -> None:
        """Forget every value when the target network's tensors differ from those they were computed with."""
        if self._tensors_of is not q_net_target:  # its parameters and buffers (listed once per network)
            self._tensors = [*q_net_target.parameters(), *q_net_target.buffers()]
            self._tensors_of = q_net_target
            self._snapshot = None
        tensors, snapshot = self._tensors, self._snapshot
        same = (
            snapshot is not None
            and len(tensors) == len(snapshot)
            and all(th.equal(now, then) for now, then in zip(tensors, snapshot, strict=True))
        )
        if not same:
            self._stamp[:] = -1
            self._snapshot = [tensor.detach().clone() for tensor in tensors]

    def _pass_size(self, q_net_target: nn.Module, stored: dict[str, np.ndarray], filled: int) -> int:
        """Rows per refresh pass of a few stale rows: :data:`SMALL_PASS_ROWS` when a row's Q-values in a pass
        of that many rows are those of a pass of ``batch_size`` rows (checked bit for bit once, on stored rows),
        else ``batch_size``."""
        if self._small_pass is None:
            small = SMALL_PASS_ROWS
            if self.batch_size <= small or filled < self.batch_size:
                return self.batch_size  # decided once enough rows are stored for a whole pass
            rows = np.arange(self.batch_size)
            with th.no_grad():

                def q(chunk: np.ndarray) -> th.Tensor:
                    return q_net_target({key: th.as_tensor(value.take(chunk, axis=0)) for key, value in stored.items()})

                whole = q(rows)
                checked = min(4, self.batch_size // small) * small  # whole small passes within the batch
                parts = th.cat([q(rows[start : start + small]) for start in range(0, checked, small)])
            self._small_pass = bool(th.equal(parts, whole[:checked]))
        return SMALL_PASS_ROWS if self._small_pass else self.batch_size

    def _refresh(self, q_net_target: nn.Module, needed: np.ndarray, written: np.ndarray) -> None:
        """Compute ``needed`` (and other stale filled rows, up to whole forward passes of ``batch_size``)."""
        buffer = self.buffer
        filled = (buffer.buffer_size if buffer.full else buffer.pos) * buffer.n_envs
        others = np.flatnonzero(self._stamp[:filled] != written[:filled])
        others = others[~np.isin(others, needed)]
        stored = {key: value.reshape(-1, *value.shape[2:]) for key, value in buffer.next_observations.items()}
        if FEATURES_KEY in stored:  # the extractor's output, stored: what the target network reads (the same values)
            stored = {FEATURES_KEY: stored[FEATURES_KEY]}
        size = self.batch_size  # one pass of a whole batch for many stale rows, a small one for a few
        if needed.size <= SMALL_PASS_ROWS and self._pass_size(q_net_target, stored, filled) == SMALL_PASS_ROWS:
            size = SMALL_PASS_ROWS
        passes = -(-needed.size // size)
        rows = np.concatenate([needed, others[: passes * size - needed.size]])
        padded = np.concatenate([rows, np.full(passes * size - rows.size, rows[0])])
        with th.no_grad():
            for start in range(0, padded.size, size):
                chunk = padded[start : start + size]
                obs = {key: th.as_tensor(value.take(chunk, axis=0)) for key, value in stored.items()}
                q_values = q_net_target(obs)
                real = min(size, rows.size - start)
                self.values[th.as_tensor(chunk[:real])] = q_values[:real]
        self._stamp[rows] = written[rows]
        self.computed_rows += padded.size
