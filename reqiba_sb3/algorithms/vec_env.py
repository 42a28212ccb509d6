"""``DummyVecEnv`` without the per-step deep copy of the step's ``info`` dicts.

SB3's ``DummyVecEnv.step_wait`` returns ``deepcopy(self.buf_infos)`` so that an env that reuses its
``info`` dict (or the arrays in it) between steps cannot change what an earlier step returned.
``Reqiba-v0`` builds a fresh ``info`` dict, with fresh arrays, at every step and reset, so the copy
only costs time: a large part of a ``Reqiba-v0`` step (five per-candidate arrays and a dozen
entries per step). :class:`ReqibaVecEnv` returns a new list of the same dicts instead: the same
values, as a new list, with no copying; and it copies the observation arrays with ``np.copy``
instead of ``copy.deepcopy`` (ours). :func:`reqiba_sb3.training.make_model` uses it.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn


class ReqibaVecEnv(DummyVecEnv):
    """A ``DummyVecEnv`` whose ``step_wait`` returns the envs' own ``info`` dicts (in a new list)
    instead of deep copies of them.

    Only for envs that return a new ``info`` dict at every ``step`` and ``reset`` and never modify one
    they returned (``Reqiba-v0`` and SB3's ``Monitor`` around it); otherwise use ``DummyVecEnv``.

    Built as a ``DummyVecEnv`` is, from ``env_fns``: functions that build the envs.
    """

    def step_wait(self) -> VecEnvStepReturn:
        # SB3's DummyVecEnv.step_wait (stable-baselines3 2.9; tests/test_sb3_copies.py watches it)
        # with list(...) in place of deepcopy(...) of the infos.
        for env_idx in range(self.num_envs):
            obs, self.buf_rews[env_idx], terminated, truncated, self.buf_infos[env_idx] = self.envs[env_idx].step(
                self.actions[env_idx]
            )
            self.buf_dones[env_idx] = terminated or truncated
            self.buf_infos[env_idx]["TimeLimit.truncated"] = truncated and not terminated
            if self.buf_dones[env_idx]:
                self.buf_infos[env_idx]["terminal_observation"] = obs
                obs, self.reset_infos[env_idx] = self.envs[env_idx].reset()
            self._save_obs(env_idx, obs)
        return (self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones), list(self.buf_infos))

    def _obs_from_buf(self) -> VecEnvObs:
        # SB3's returns deepcopy(self.buf_obs): for a Dict space the same arrays copied, through
        # copy.deepcopy's generic machinery; np.copy does the copying only.
        if isinstance(self.observation_space, spaces.Dict):
            return OrderedDict((key, np.copy(value)) for key, value in self.buf_obs.items())
        return super()._obs_from_buf()
