"""Shared-policy fleet REQIBA ("experience sharing", paper Section VIII): one DoubleDQN for every UAV.

One :class:`~reqiba_sb3.DoubleDQN` with :class:`~reqiba_sb3.policies.ReqibaPolicy` (its features extractor
:class:`~reqiba_sb3.fleet.extractor.FleetExtractor`) decides every UAV, simultaneously, from each UAV's own
observation (its ``Reqiba-v0`` observation plus the previous step's loads); one replay buffer is fed by every
UAV's transitions. The fleet env reaches SB3 through SuperSuit's ``pettingzoo_env_to_vec_env_v1`` (each agent
one env of a VecEnv) and ``concat_vec_envs_v1`` (``base_class="stable_baselines3"``): they carry the Dict
observation as it is (``gymnasium.vector.utils.concatenate`` over the Dict space) and put the terminal
observation in ``infos``, so they are used as they are, with one small adapter of ours: SB3's ``seed``,
which SuperSuit's SB3 wrapper forwards to an object without one (:func:`shared_vec_env`). What SuperSuit
changes: rewards reach SB3 as float32 (the env's are float64), and the infos of a step that ends the episode
are merged with the next episode's reset
infos (the ``reqiba_episode`` and ``fleet_episode`` entries survive).

Whose: experience sharing is the paper's (Section VIII); the rest (the share features, the VecEnv plumbing) is
ours. Epsilon decay and target updates count finished *agent* episodes (SB3's per-env count): N per fleet episode.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import supersuit as ss
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

from reqiba_sb3.algorithms import DoubleDQN
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.fleet.config import FleetConfig
from reqiba_sb3.fleet.extractor import FleetExtractor
from reqiba_sb3.fleet.parallel import FleetParallelEnv
from reqiba_sb3.fleet.schemes import FleetScheme
from reqiba_sb3.fleet.world import FleetWorld
from reqiba_sb3.training.presets import preset


def shared_vec_env(config: ReqibaConfig, fleet: FleetConfig, n_worlds: int = 1) -> Any:
    """The fleet env as an SB3 VecEnv of ``n_worlds * n_uavs`` envs (SuperSuit's wrappers, in-process).

    :param config: the scenario.
    :param fleet: the fleet fields.
    :param n_worlds: fleet envs run side by side (each its own world).
    """
    vec = ss.pettingzoo_env_to_vec_env_v1(FleetParallelEnv(config, fleet))
    sb3 = ss.concat_vec_envs_v1(vec, n_worlds, num_cpus=0, base_class="stable_baselines3")
    return _seeded(sb3.venv)


def _seeded(concat: Any) -> Any:
    """SuperSuit's ``SB3VecEnvWrapper`` with SB3's ``seed`` (ours): SuperSuit's forwards ``seed`` to its
    ``ConcatVecEnv``, which has none (SuperSuit 3.11), so ``DoubleDQN(seed=...)`` would fail; here ``seed`` is kept
    for the next ``reset``, as SB3's own VecEnvs do, and passed to ``ConcatVecEnv.reset(seed=...)`` (world i gets
    ``seed + i``)."""

    class SeededSB3VecEnv(SB3VecEnvWrapper):
        def __init__(self, venv: Any) -> None:
            super().__init__(venv)
            self._pending_seed: int | None = None

        def seed(self, seed: int | None = None) -> list[int | None]:
            self._pending_seed = seed
            return [seed] * self.num_envs

        def reset(self, seed: int | None = None, options: dict | None = None) -> Any:
            seed = self._pending_seed if seed is None else seed
            self._pending_seed = None
            observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
            return observations

    return SeededSB3VecEnv(concat)


def policy_kwargs(config: ReqibaConfig, interference: str = "ipnn") -> dict[str, Any]:
    """``ReqibaPolicy`` keyword arguments with the fleet extractor for ``config``.

    :param config: the scenario (the extractor checks its IPNN weights against its channel).
    :param interference: the learned variant (``"ipnn"``: REQIBA).
    """
    return {
        "features_extractor_class": FleetExtractor,
        "features_extractor_kwargs": {
            "interference": interference,
            "ipnn_weights": config.ipnn_weights,
            "config": config.to_dict(),
        },
    }


def make_shared_model(
    config: ReqibaConfig,
    fleet: FleetConfig,
    *,
    preset_name: str = "fast",
    seed: int = 0,
    overrides: dict[str, Any] | None = None,
    tensorboard_log: str | None = None,
) -> DoubleDQN:
    """A shared-policy DoubleDQN on the fleet (its VecEnv seeded with ``seed``).

    :param config: the scenario.
    :param fleet: the fleet fields.
    :param preset_name: the hyperparameter preset (:mod:`reqiba_sb3.training.presets`).
    :param seed: the model's and the envs' seed.
    :param overrides: DoubleDQN keyword arguments over the preset's.
    :param tensorboard_log: TensorBoard directory, or None.
    """
    _, kwargs = preset(preset_name)
    env = shared_vec_env(config, fleet)
    return DoubleDQN(
        "ReqibaPolicy",
        env,
        policy_kwargs=policy_kwargs(config),
        seed=seed,
        tensorboard_log=tensorboard_log,
        **{**kwargs, **(overrides or {})},
    )


class SharedPolicyScheme(FleetScheme):
    """A trained shared policy playing every UAV (greedy actions), stepped through the fleet env.

    :param model: anything with SB3's ``predict`` taking a batch of Dict observations (one row per UAV).
    :param label: the name in tables.
    """

    name = "fleet_shared_policy"

    def __init__(self, model: Any, label: str | None = None) -> None:
        self.model = model
        self._label = label or self.name

    @property
    def label(self) -> str:
        return self._label

    def associate(self, world: FleetWorld) -> np.ndarray:
        env = FleetParallelEnv(world.config, world.fleet)
        obs, _ = env.reset(options={"world": world})
        out = np.empty((world.n_uavs, world.n_steps), dtype=np.intp)
        agents = env.possible_agents
        while env.agents:
            t = env.t
            batch = {k: np.stack([obs[a][k] for a in agents]) for k in obs[agents[0]]}
            actions, _ = self.model.predict(batch, deterministic=True)
            obs, _, _, _, infos = env.step({a: int(actions[i]) for i, a in enumerate(agents)})
            out[:, t] = [infos[a]["bs_id"] for a in agents]
        return out
