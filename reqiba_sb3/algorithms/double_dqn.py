"""Double DQN (van Hasselt et al. 2016) for SB3, with the exploration and target schedules of the
paper authors' published code (per-episode epsilon decay, target update every k episodes)."""

from __future__ import annotations

import io
import pathlib
from collections.abc import Iterable
from functools import partial
from typing import Any, ClassVar, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, ReplayBufferSamples, Schedule
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.dqn.policies import DQNPolicy
from stable_baselines3.her.her_replay_buffer import HerReplayBuffer
from torch.nn import functional as F

from reqiba_sb3.algorithms.buffers import FrozenFeatureReplayBuffer, TrimmedReplayBuffer
from reqiba_sb3.algorithms.clipping import clip_grad_norm
from reqiba_sb3.algorithms.episode_stage import EpisodeStageCache
from reqiba_sb3.algorithms.exploration import ExponentialEpsilon
from reqiba_sb3.algorithms.target_cache import CountedReplayBuffer, TargetQCache
from reqiba_sb3.config.bounds import check_replay_memory, transition_bytes
from reqiba_sb3.policies.dqn_policy import ReqibaPolicy
from reqiba_sb3.policies.frozen_stage import FrozenStage, is_reduced, reduce_observations
from reqiba_sb3.policies.q_networks import ReqibaQNetwork, shares_features

EXPLORATION_SCHEDULES = ("linear", "exponential")
#: TD losses: SB3's Huber (``smooth_l1_loss``) or the mean squared error of the authors' published code.
LOSSES = ("huber", "mse")
#: Stands for the replay buffer while SB3's _setup_model builds the policy (see DoubleDQN._setup_model).
_BUFFER_AFTER_POLICY = object()


class DoubleDQN(DQN):
    """DQN with Double-DQN targets, an optional per-episode exponential epsilon decay and an
    optional target update every k episodes.

    Whose choices: the decay factor 0.995 and the final epsilon 0.001 are the paper's (Table II), but
    its Algorithm 1 decays epsilon at every step and copies the target net after every episode; the
    per-episode decay and the 5-episode target update are the authors' published code's. The
    Double-DQN roles are van Hasselt's (the paper's Algorithm 1 has the target net pick the next
    action and the online net score it).

    Targets: ``r + discount * (1 - done) * Q_target(s', argmax_a Q_online(s', a))`` (the online net
    selects the next action, the target net scores it); ``discount`` is ``replay_data.discounts``
    when the buffer provides it (n-step returns), else ``gamma``. ``double_q=False`` gives SB3's
    vanilla max target.

    The frozen stage: the policy is built before the replay buffer and says whether its extractor
    has a frozen stage (``policy.frozen_stage``, the REQIBA policy with ``interference="ipnn"``).
    If it has one and no ``replay_buffer_class`` is given, transitions are stored in a
    :class:`FrozenFeatureReplayBuffer` (handed the stage through its keyword arguments), and every
    observation is reduced once, when it arrives from the env: the policy acts on the reduced form
    and the buffer stores it, so the IPNN never runs on replayed samples.
    Set ``cache_frozen_features=False`` to store the raw observations instead (same training
    results to float rounding, much more memory and time: the IPNN then runs in every gradient step).
    With ``Reqiba-v0`` envs the stage runs once per episode on all its observations
    (:class:`~reqiba_sb3.algorithms.episode_stage.EpisodeStageCache`, ours; values equal to the
    per-step ones up to float32 rounding); ``frozen_stage_per_episode=False`` runs it once per step.
    When the buffer also stores the extractor's whole output (``FrozenFeatureReplayBuffer.stores_features``,
    the default with REQIBA's own scaling), it is attached to the observations as they arrive, once: the next
    action and the stored transition read it, and gradient steps skip the extractor (the same values).
    Without a frozen stage (the ablations ``interference="none"`` and ``"raw"``) and no
    ``replay_buffer_class`` given, transitions go to a :class:`TrimmedReplayBuffer` holding only the
    keys the extractor reads, sampled without the all-zero interferer slots (the same samples).

    Save/load: use ``DoubleDQN.load``; ``stable_baselines3.DQN.load`` on the same file would
    rebuild a plain DQN, silently dropping the double targets and the episode schedules. A saved
    model carries its IPNN (tensors in the state dict, architecture and metadata in
    ``policy_kwargs``): it loads without the IPNN weights file.

    :param policy: policy class or alias ("ReqibaPolicy", or SB3's DQN aliases).
    :param env: environment.
    :param double_q: use Double-DQN targets (True) or the vanilla max target.
    :param exploration_schedule: "linear" (SB3's, over ``exploration_fraction`` of training) or
        "exponential" (``max(final, initial * exploration_decay**episodes)``, per finished episode).
    :param exploration_decay: per-episode factor of the exponential schedule.
    :param target_update_episodes: if set, copy the online net into the target net every that many
        finished episodes (counted over all envs) instead of every ``target_update_interval`` steps.
    :param cache_frozen_features: store the frozen features stage's output in the replay buffer.
    :param frozen_stage_per_episode: with ``cache_frozen_features``, run the stage once per episode
        (True) or once per env step (False).
    :param cache_target_q: keep the target network's Q-values of stored transitions until the target
        network or the transition changes (:class:`~reqiba_sb3.algorithms.target_cache.TargetQCache`,
        ours; the same TD targets with fewer target passes). Used with the buffers DoubleDQN picks,
        without ``VecNormalize`` and with dense features (not the "raw" ablation, whose first layer
        reads the columns nonzero in the batch).
    :param loss: TD loss over the batch: ``"huber"`` (SB3's DQN default, ours) or ``"mse"`` (the authors'
        published code compiles its network with ``loss = 'mse'``).
    :param replay_memory_budget: if set (bytes), refuse with a ``ValueError`` a replay buffer whose
        transitions would need more, before allocating it (``reqiba train`` and
        :func:`reqiba_sb3.training.make_model` pass :data:`reqiba_sb3.config.bounds.MEMORY_BUDGET_BYTES`);
        None: no bound, as in SB3.
    :param kwargs: every other ``stable_baselines3.DQN`` argument.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {**DQN.policy_aliases, "ReqibaPolicy": ReqibaPolicy}

    def __init__(
        self,
        policy: str | type[DQNPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-3,
        *,
        double_q: bool = True,
        exploration_schedule: str = "linear",
        exploration_decay: float = 0.995,
        target_update_episodes: int | None = None,
        cache_frozen_features: bool = True,
        frozen_stage_per_episode: bool = True,
        cache_target_q: bool = True,
        loss: str = "huber",
        replay_memory_budget: int | None = None,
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
        if loss not in LOSSES:
            raise ValueError(f"loss={loss!r} is invalid: allowed {list(LOSSES)}")
        self.loss = loss
        self.double_q = double_q
        self.exploration_schedule_name = exploration_schedule
        self.exploration_decay = exploration_decay
        self.target_update_episodes = target_update_episodes
        self.cache_frozen_features = cache_frozen_features
        self.frozen_stage_per_episode = frozen_stage_per_episode
        self._stage_cache: EpisodeStageCache | None = None
        self.cache_target_q = cache_target_q
        self._target_cache: TargetQCache | None = None
        self.replay_memory_budget = replay_memory_budget
        self._episodes_finished = 0
        self._episodes_at_last_target_update = 0
        super().__init__(policy, env, learning_rate, _init_setup_model=False, **kwargs)
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ setup
    def _setup_model(self) -> None:
        # SB3 builds the replay buffer before the policy; the frozen stage belongs to the policy, so
        # the buffer is built here, after it. A placeholder makes SB3 skip its own buffer; SB3 still
        # picks the default class, and nothing it does before the policy draws random numbers, so
        # the policy's initial weights are those of plain SB3. (tests/test_sb3_copies.py fails when
        # SB3's _setup_model changes: this placeholder and _make_replay_buffer follow it.)
        chosen_class = self.replay_buffer_class
        build_buffer = self.replay_buffer is None
        if build_buffer:
            self.replay_buffer = _BUFFER_AFTER_POLICY  # type: ignore[assignment]  # a placeholder, not a buffer
        super()._setup_model()
        stage: FrozenStage | None = getattr(self.policy, "frozen_stage", None)
        keys: tuple[str, ...] | None = getattr(self.policy, "observation_keys", None)
        if chosen_class is None and stage is not None and self.cache_frozen_features:
            self.replay_buffer_class = FrozenFeatureReplayBuffer
        elif chosen_class is None and stage is None and keys is not None:
            self.replay_buffer_class = TrimmedReplayBuffer
        if build_buffer:
            self.replay_buffer = self._make_replay_buffer(stage, keys)
        self._epsilon = ExponentialEpsilon(
            self.exploration_initial_eps, self.exploration_final_eps, self.exploration_decay
        )
        if self.exploration_schedule_name == "exponential":
            self.exploration_rate = self._epsilon(self._episodes_finished)

    def _make_replay_buffer(self, stage: FrozenStage | None, keys: tuple[str, ...] | None) -> ReplayBuffer:
        """The replay buffer, built as SB3's ``OffPolicyAlgorithm._setup_model`` builds it, plus the
        policy's frozen stage (:class:`FrozenFeatureReplayBuffer`) or read keys (:class:`TrimmedReplayBuffer`)."""
        assert self.replay_buffer_class is not None  # set by SB3's _setup_model
        kwargs = self.replay_buffer_kwargs.copy()  # a local copy: neither the env nor the stage is saved
        if issubclass(self.replay_buffer_class, HerReplayBuffer):
            kwargs["env"] = self.env
        if issubclass(self.replay_buffer_class, FrozenFeatureReplayBuffer) and "frozen_stage" not in kwargs:
            if stage is None:
                raise ValueError(
                    "replay_buffer_class=FrozenFeatureReplayBuffer needs a policy with a frozen stage "
                    f"(ReqibaPolicy with interference='ipnn'); {type(self.policy).__name__} has none"
                )
            kwargs["frozen_stage"] = stage
        if issubclass(self.replay_buffer_class, TrimmedReplayBuffer) and "keys" not in kwargs:
            kwargs["keys"] = keys
        if self.replay_memory_budget is not None:
            stored_space = getattr(self.replay_buffer_class, "stored_space", None)  # ours; SB3's store the env's space
            space = self.observation_space if stored_space is None else stored_space(self.observation_space, **kwargs)
            check_replay_memory(self.buffer_size, transition_bytes(space), self.n_envs, self.replay_memory_budget)
        return self.replay_buffer_class(
            self.buffer_size,
            self.observation_space,
            self.action_space,
            device=self.device,
            n_envs=self.n_envs,
            optimize_memory_usage=self.optimize_memory_usage,
            **kwargs,
        )

    @property
    def _rollout_stage(self) -> FrozenStage | None:
        """The stage observations are reduced with as they arrive from the env, if they are (else None).

        They are when the buffer stores reduced observations and no ``VecNormalize`` sits in between
        (SB3 then stores the un-normalised observations, which the buffer reduces itself).
        """
        if not isinstance(self.replay_buffer, FrozenFeatureReplayBuffer) or self._vec_normalize_env is not None:
            return None
        return getattr(self.policy, "frozen_stage", None)

    def _episode_stage(self, stage: FrozenStage) -> EpisodeStageCache | None:
        """The per-episode cache of ``stage``'s outputs (None with ``frozen_stage_per_episode=False``)."""
        if not self.frozen_stage_per_episode:
            return None
        cache = self._stage_cache
        if cache is None or cache.stage is not stage or cache.n_envs != self.n_envs:
            cache = self._stage_cache = EpisodeStageCache(stage, self.n_envs)
        return cache

    # ------------------------------------------------------------------ rollouts
    def _setup_learn(self, *args: Any, **kwargs: Any) -> tuple[int, BaseCallback]:
        result = super()._setup_learn(*args, **kwargs)
        stage, last = self._rollout_stage, self._last_obs
        if stage is not None and isinstance(last, dict) and not is_reduced(last):  # a stage needs Dict observations
            cache = self._episode_stage(stage)
            if cache is None:
                last = reduce_observations(stage, last)
            else:  # observations of a reset: every env begins an episode
                last = cache.begin(self._vec_env(), last)
            (self._last_obs,) = self._attach_features(last)
        return result

    def _vec_env(self) -> VecEnv:
        """The training env (SB3 types it optional: set once learning starts, where this is called)."""
        assert self.env is not None
        return self.env

    def _attach_features(self, *batches: dict[str, np.ndarray]) -> list[dict[str, np.ndarray]]:
        """Batches of reduced observations plus the extractor's output (:data:`FEATURES_KEY`) when the buffer
        stores it (:meth:`FrozenFeatureReplayBuffer.with_features`, one call for all): computed once as they
        arrive, then read by the next action (the extractor returns them as they are) and stored with the
        transition (ours; the same values as the extractor run on them later)."""
        buffer = self.replay_buffer
        if not isinstance(buffer, FrozenFeatureReplayBuffer) or not buffer.stores_features:
            return list(batches)
        return buffer.with_features(*batches)

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's DQN ``predict`` (epsilon-greedy unless ``deterministic``), drawing the same random
        numbers; a batch of Dict observations (every array with a leading batch axis) goes through
        :meth:`ReqibaPolicy.greedy_actions` instead of SB3's generic observation handling."""
        greedy = getattr(self.policy, "greedy_actions", None)
        batch = _batch_size(observation, self.policy.observation_space) if greedy is not None else None
        if greedy is None or batch is None:
            return super().predict(observation, state, episode_start, deterministic)
        if not deterministic and np.random.rand() < self.exploration_rate:  # noqa: NPY002  (SB3's draw)
            return np.array([self.action_space.sample() for _ in range(batch)]), state
        return greedy(observation), state

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        # Reduce the new observations once: the policy acts on them at the next step and they are
        # the next transition's observations. Terminal observations (replacing the reset ones as
        # next observations of finished episodes) are reduced together.
        stage = self._rollout_stage
        if stage is None or not isinstance(new_obs, dict):
            super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
            return
        finished = [i for i, done in enumerate(dones) if done and infos[i].get("terminal_observation") is not None]
        cache = self._episode_stage(stage)
        if cache is None:
            new_obs = reduce_observations(stage, new_obs)
            reduced_ends: dict[int, dict[str, np.ndarray]] = {}
            if finished:
                ends = [infos[i]["terminal_observation"] for i in finished]
                terminal = reduce_observations(stage, {k: np.stack([end[k] for end in ends]) for k in ends[0]})
                reduced_ends = {i: {k: v[row] for k, v in terminal.items()} for row, i in enumerate(finished)}
        else:
            ends_by_env = {i: infos[i]["terminal_observation"] for i in finished}
            new_obs, reduced_ends = cache.arrivals(self._vec_env(), new_obs, dones, ends_by_env)
        new_obs, reduced_ends = self._arrivals_with_features(new_obs, reduced_ends)
        # SB3's _store_transition (tests/test_sb3_copies.py watches it) for Dict observations without
        # VecNormalize (there is none when observations are reduced here), with the terminal
        # observations put into a copy of the rows they replace instead of a deepcopy of all of them:
        # the reduced observations are new arrays, which the buffer copies.
        self._last_original_obs = self._last_obs
        next_obs = new_obs
        if reduced_ends:
            next_obs = {key: value.copy() for key, value in new_obs.items()}
            for i, terminal_obs in reduced_ends.items():
                for key in next_obs:
                    next_obs[key][i] = terminal_obs[key]
        # SB3's ReplayBuffer.add is typed for arrays; this buffer is a DictReplayBuffer (reduced Dict observations)
        replay_buffer.add(self._last_original_obs, next_obs, buffer_action, reward, dones, infos)  # type: ignore[arg-type]
        self._last_obs = new_obs

    def _arrivals_with_features(
        self, new_obs: dict[str, np.ndarray], ends: dict[int, dict[str, np.ndarray]]
    ) -> tuple[dict[str, np.ndarray], dict[int, dict[str, np.ndarray]]]:
        """:meth:`_attach_features` for a step's reduced observations and its terminal observations (env index
        -> one observation), in one call."""
        if not ends:
            (new_obs,) = self._attach_features(new_obs)
            return new_obs, ends
        order = sorted(ends)
        new_obs, stacked = self._attach_features(new_obs, {k: np.stack([ends[i][k] for i in order]) for k in new_obs})
        return new_obs, {i: {key: value[row] for key, value in stacked.items()} for row, i in enumerate(order)}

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
    def td_targets(self, replay_data: ReplayBufferSamples, next_q_target: th.Tensor | None = None) -> th.Tensor:
        """TD targets (batch, 1) of a replay batch (Double-DQN unless ``double_q=False``).

        :param replay_data: the batch.
        :param next_q_target: the target network's Q-values (batch, n_actions) of its next
            observations, if already known (:class:`TargetQCache`); else computed here.
        """
        discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
        with th.no_grad():
            if shares_features(self.q_net, self.q_net_target):  # extract the batch's features once
                q_net, q_net_target = cast(ReqibaQNetwork, self.q_net), cast(ReqibaQNetwork, self.q_net_target)
                features = q_net.features(replay_data.next_observations)
                if next_q_target is None:
                    next_q_target = q_net_target.q_values(features)
                next_q_online = partial(q_net.q_values, features)
            else:
                if next_q_target is None:
                    next_q_target = self.q_net_target(replay_data.next_observations)
                next_q_online = partial(self.q_net, replay_data.next_observations)
            if self.double_q:
                next_actions = next_q_online().argmax(dim=1, keepdim=True)
                next_q = th.gather(next_q_target, dim=1, index=next_actions)
            else:
                next_q = next_q_target.max(dim=1, keepdim=True).values
            return replay_data.rewards + (1 - replay_data.dones) * discounts * next_q

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        # the gradient norm is clipped over the optimizer's parameters, those that get gradients (SB3
        # passes all of the policy's; the others have none, so the norm and the clipping are the same)
        trainable = [p for group in self.policy.optimizer.param_groups for p in group["params"]]
        cache = self._target_q_cache(batch_size)
        losses = []
        assert self.replay_buffer is not None  # built by _setup_model
        for _ in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            next_q_target = None if cache is None else cache.target_q(self.q_net_target)
            target_q_values = self.td_targets(replay_data, next_q_target)
            current_q_values = th.gather(self.q_net(replay_data.observations), dim=1, index=replay_data.actions.long())
            if self.loss == "mse":
                loss = F.mse_loss(current_q_values, target_q_values)
            else:
                loss = F.smooth_l1_loss(current_q_values, target_q_values)
            losses.append(loss.item())
            self.policy.optimizer.zero_grad()
            loss.backward()
            clip_grad_norm(trainable, self.max_grad_norm)
            self.policy.optimizer.step()
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", np.mean(losses))

    def _target_q_cache(self, batch_size: int) -> TargetQCache | None:
        """The cache of target Q-values for this buffer and batch size, or None when it is not used."""
        buffer = self.replay_buffer
        extractor = getattr(self.q_net_target, "features_extractor", None)
        usable = (
            self.cache_target_q
            and self._vec_normalize_env is None
            and hasattr(buffer, "write_count")
            and getattr(extractor, "interference", None) != "raw"
        )
        if not usable:
            self._target_cache = None
            return None
        cache = self._target_cache
        if cache is None or cache.buffer is not buffer or cache.batch_size != batch_size:
            # usable: the buffer counts its writes; DQN accepts Discrete action spaces only
            n_actions = int(cast(spaces.Discrete, self.action_space).n)
            cache = self._target_cache = TargetQCache(cast(CountedReplayBuffer, buffer), n_actions, batch_size)
        return cache

    # ------------------------------------------------------------------ persistence
    def save(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        exclude: Iterable[str] | None = None,
        include: Iterable[str] | None = None,
    ) -> None:
        """SB3's ``save``; with the REQIBA policy the saved ``policy_kwargs`` carry the IPNN's record.

        ``features_extractor_kwargs["saved_ipnn"]`` (architecture, metadata, SHA-256 of the tensors;
        see :meth:`ReqibaPolicy.saved_extractor_kwargs`) lets ``load`` rebuild the IPNN from the
        zip's state dict, without the weights file the model was trained with.
        """
        if isinstance(self.policy, ReqibaPolicy):
            extractor_kwargs = self.policy.saved_extractor_kwargs()
            self.policy_kwargs = {**self.policy_kwargs, "features_extractor_kwargs": extractor_kwargs}
        super().save(path, exclude=exclude, include=include)

    def load_replay_buffer(self, path: Any, truncate_last_traj: bool = True) -> None:
        super().load_replay_buffer(path, truncate_last_traj)
        if isinstance(self.replay_buffer, FrozenFeatureReplayBuffer):
            stage: FrozenStage | None = getattr(self.policy, "frozen_stage", None)
            self.replay_buffer.set_frozen_stage(stage)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_epsilon", "_stage_cache", "_target_cache"]

    @property
    def episodes_finished(self) -> int:
        """Episodes finished during training (all envs)."""
        return self._episodes_finished


def _batch_size(observation: Any, space: spaces.Space) -> int | None:
    """B when ``observation`` is a dict of arrays of shape (B, *shape) for keys of the Dict ``space``, else None."""
    if not isinstance(observation, dict) or not isinstance(space, spaces.Dict) or not observation:
        return None
    sizes = set()
    subspaces = space.spaces
    for key, value in observation.items():
        sub = subspaces.get(key)
        if sub is None or not isinstance(value, np.ndarray) or value.shape[1:] != sub.shape:
            return None
        sizes.add(value.shape[0] if value.ndim else -1)
    return sizes.pop() if len(sizes) == 1 and -1 not in sizes else None
