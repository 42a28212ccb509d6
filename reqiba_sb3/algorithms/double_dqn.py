"""Double DQN (van Hasselt et al. 2016) for SB3, with the paper's exploration and target schedule."""

from __future__ import annotations

import inspect
from typing import Any, ClassVar

import numpy as np
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, ReplayBufferSamples, Schedule
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

from reqiba_sb3.algorithms.buffers import FrozenFeatureReplayBuffer
from reqiba_sb3.algorithms.exploration import ExponentialEpsilon
from reqiba_sb3.policies.dqn_policy import ReqibaPolicy

EXPLORATION_SCHEDULES = ("linear", "exponential")


class DoubleDQN(DQN):
    """DQN with Double-DQN targets, an optional per-episode exponential epsilon decay and an
    optional target update every k episodes (paper Algorithm 1, Table II).

    Targets: ``r + discount * (1 - done) * Q_target(s', argmax_a Q_online(s', a))`` (the online net
    selects the next action, the target net scores it); ``discount`` is ``replay_data.discounts``
    when the buffer provides it (n-step returns), else ``gamma``. ``double_q=False`` gives SB3's
    vanilla max target.

    With the REQIBA policy (the default extractor has a frozen IPNN stage) and no
    ``replay_buffer_class`` given, transitions are stored in a :class:`FrozenFeatureReplayBuffer`
    that keeps the frozen stage's output, so the IPNN runs once per transition instead of at every
    gradient step. Set ``cache_frozen_features=False`` to store the raw observations instead
    (same training results, much more memory and time).

    Save/load: use ``DoubleDQN.load``; ``stable_baselines3.DQN.load`` on the same file would
    rebuild a plain DQN, silently dropping the double targets and the episode schedules.

    :param policy: policy class or alias ("ReqibaPolicy", or SB3's DQN aliases).
    :param env: environment.
    :param double_q: use Double-DQN targets (True) or the vanilla max target.
    :param exploration_schedule: "linear" (SB3's, over ``exploration_fraction`` of training) or
        "exponential" (``max(final, initial * exploration_decay**episodes)``, per finished episode).
    :param exploration_decay: per-episode factor of the exponential schedule.
    :param target_update_episodes: if set, copy the online net into the target net every that many
        finished episodes (counted over all envs) instead of every ``target_update_interval`` steps.
    :param cache_frozen_features: store the frozen features stage's output in the replay buffer.
    :param kwargs: every other ``stable_baselines3.DQN`` argument.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {**DQN.policy_aliases, "ReqibaPolicy": ReqibaPolicy}

    def __init__(
        self,
        policy: str | type[BasePolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        *,
        double_q: bool = True,
        exploration_schedule: str = "linear",
        exploration_decay: float = 0.995,
        target_update_episodes: int | None = None,
        cache_frozen_features: bool = True,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        if exploration_schedule not in EXPLORATION_SCHEDULES:
            raise ValueError(
                f"exploration_schedule={exploration_schedule!r} is invalid: allowed {list(EXPLORATION_SCHEDULES)}"
            )
        if target_update_episodes is not None and (
            isinstance(target_update_episodes, bool)
            or not isinstance(target_update_episodes, int)
            or target_update_episodes < 1
        ):
            raise ValueError(f"target_update_episodes={target_update_episodes!r} is invalid: allowed None or >= 1")
        self.double_q = double_q
        self.exploration_schedule_name = exploration_schedule
        self.exploration_decay = exploration_decay
        self.target_update_episodes = target_update_episodes
        self.cache_frozen_features = cache_frozen_features
        self._episodes_finished = 0
        self._episodes_at_last_target_update = 0
        super().__init__(policy, env, learning_rate, _init_setup_model=False, **kwargs)
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ setup
    def _setup_model(self) -> None:
        if self.replay_buffer_class is None and self._policy_has_frozen_stage():
            self.replay_buffer_class = FrozenFeatureReplayBuffer
        super()._setup_model()
        if isinstance(self.replay_buffer, FrozenFeatureReplayBuffer):
            self.replay_buffer.attach(self.q_net.features_extractor)
        self._epsilon = ExponentialEpsilon(
            self.exploration_initial_eps, self.exploration_final_eps, self.exploration_decay
        )
        if self.exploration_schedule_name == "exponential":
            self.exploration_rate = self._epsilon(self._episodes_finished)

    def _policy_has_frozen_stage(self) -> bool:
        """Whether the policy's features extractor will be a REQIBA extractor with a frozen IPNN."""
        from reqiba_sb3.policies.extractors import FROZEN_KEYS, ReqibaExtractor

        spaces_ = getattr(self.observation_space, "spaces", {})
        if not self.cache_frozen_features or not all(k in spaces_ for k in FROZEN_KEYS):
            return False

        default = inspect.signature(self.policy_class.__init__).parameters.get("features_extractor_class")
        extractor_class = self.policy_kwargs.get(
            "features_extractor_class", default.default if default is not None else None
        )
        if not (isinstance(extractor_class, type) and issubclass(extractor_class, ReqibaExtractor)):
            return False
        kwargs = self.policy_kwargs.get("features_extractor_kwargs") or {}
        return kwargs.get("interference", "ipnn") == "ipnn"

    # ------------------------------------------------------------------ schedules
    def _update_info_buffer(self, infos: list[dict[str, Any]], dones: np.ndarray | None = None) -> None:
        # Called once per env step in collect_rollouts, before _on_step: count finished episodes.
        if dones is not None:
            self._episodes_finished += int(np.sum(dones))
        super()._update_info_buffer(infos, dones)

    def _on_step(self) -> None:
        if self.target_update_episodes is None:
            super()._on_step()
        else:
            self._n_calls += 1
            due = self._episodes_finished - self._episodes_at_last_target_update >= self.target_update_episodes
            if due:
                self._episodes_at_last_target_update = self._episodes_finished
                polyak_update(self.q_net.parameters(), self.q_net_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
            self.exploration_rate = self.exploration_schedule(self._current_progress_remaining)
        if self.exploration_schedule_name == "exponential":
            self.exploration_rate = self._epsilon(self._episodes_finished)
        self.logger.record("rollout/exploration_rate", self.exploration_rate)

    # ------------------------------------------------------------------ training
    def td_targets(self, replay_data: ReplayBufferSamples) -> th.Tensor:
        """TD targets (batch, 1) of a replay batch (Double-DQN unless ``double_q=False``)."""
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        with th.no_grad():
            next_q_target = self.q_net_target(replay_data.next_observations)
            if self.double_q:
                next_actions = self.q_net(replay_data.next_observations).argmax(dim=1, keepdim=True)
                next_q = th.gather(next_q_target, dim=1, index=next_actions)
            else:
                next_q = next_q_target.max(dim=1, keepdim=True).values
            return replay_data.rewards + (1 - replay_data.dones) * discounts * next_q

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        losses = []
        for _ in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            target_q_values = self.td_targets(replay_data)
            current_q_values = th.gather(self.q_net(replay_data.observations), dim=1, index=replay_data.actions.long())
            loss = F.smooth_l1_loss(current_q_values, target_q_values)
            losses.append(loss.item())
            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", np.mean(losses))

    # ------------------------------------------------------------------ persistence
    def load_replay_buffer(self, path: Any, truncate_last_traj: bool = True) -> None:
        super().load_replay_buffer(path, truncate_last_traj)
        if isinstance(self.replay_buffer, FrozenFeatureReplayBuffer):
            self.replay_buffer.attach(self.q_net.features_extractor)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_epsilon"]

    @property
    def episodes_finished(self) -> int:
        """Episodes finished during training (all envs)."""
        return self._episodes_finished

