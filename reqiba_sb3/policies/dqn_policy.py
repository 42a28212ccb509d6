"""The REQIBA DQN policy: frozen-IPNN features extractor + dueling Q-head (paper Fig. 2)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.dqn.policies import DQNPolicy, QNetwork
from torch import nn

from reqiba_sb3.policies.extractors import PRECOMPUTED_KEY, ReqibaExtractor
from reqiba_sb3.policies.q_networks import DuelingQNetwork


def with_precomputed_key(observation_space: spaces.Space) -> spaces.Dict:
    """The Reqiba-v0 Dict space plus the optional precomputed interference key (dBm, (zeta,)).

    The policy may then be fed either raw observations (the IPNN runs) or replayed ones that carry
    the frozen stage's output instead of the interferer matrices (SB3 preprocesses the keys an
    observation has, looking each one up in the policy's space).
    """
    if not isinstance(observation_space, spaces.Dict):
        raise ValueError(f"observation_space must be a gymnasium.spaces.Dict, got {type(observation_space).__name__}")
    if PRECOMPUTED_KEY in observation_space.spaces:
        return observation_space
    zeta = observation_space["signal_power_dbm"].shape
    extra = spaces.Box(-np.inf, np.inf, shape=zeta, dtype=np.float32)
    return spaces.Dict({**observation_space.spaces, PRECOMPUTED_KEY: extra})


class ReqibaPolicy(DQNPolicy):
    """DQN policy with :class:`ReqibaExtractor` (frozen IPNN) and a :class:`DuelingQNetwork`.

    Works with plain ``stable_baselines3.DQN`` (pass the class) and with
    :class:`reqiba_sb3.DoubleDQN` (alias ``"ReqibaPolicy"``). The optimizer holds only the
    trainable parameters: the frozen IPNN is never updated. With the IPNN extractor, the policy's
    observation space is the env's plus the optional key ``interference_dbm`` (see
    :func:`with_precomputed_key`), so that replayed observations may carry the cached i_zeta.

    :param observation_space: the ``Reqiba-v0`` Dict observation space.
    :param action_space: ``Discrete(zeta)``.
    :param lr_schedule: learning-rate schedule.
    :param net_arch: shared dense widths of the dueling head (default ``[128]``); with
        ``dueling=False`` the widths of a plain MLP head (default ``[128, 64]``).
    :param stream_arch: hidden widths of the value and advantage streams (default ``[64]``).
    :param dueling: use the dueling head (True, the paper) or SB3's plain MLP head.
    :param activation_fn: activation function.
    :param features_extractor_class: features extractor (default :class:`ReqibaExtractor`).
    :param features_extractor_kwargs: its keyword arguments, e.g. ``{"interference": "none"}``.
    :param normalize_images: unused (vector observations).
    :param optimizer_class: optimizer (Adam).
    :param optimizer_kwargs: optimizer keyword arguments besides the learning rate.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        stream_arch: list[int] | None = None,
        dueling: bool = True,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = ReqibaExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = False,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ) -> None:
        extractor_kwargs = features_extractor_kwargs or {}
        if (
            issubclass(features_extractor_class, ReqibaExtractor)
            and extractor_kwargs.get("interference", "ipnn") == "ipnn"
        ):
            observation_space = with_precomputed_key(observation_space)
        # Set before DQNPolicy.__init__, which builds the networks.
        self.dueling = dueling
        self.stream_arch = stream_arch
        if net_arch is None:
            net_arch = [128] if dueling else [128, 64]
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )

    def make_q_net(self) -> QNetwork:
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        if not self.dueling:
            return QNetwork(**net_args).to(self.device)
        return DuelingQNetwork(**net_args, stream_arch=self.stream_arch).to(self.device)

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)
        # Rebuild the optimizer over the trainable parameters only (the IPNN is frozen).
        self.optimizer = self.optimizer_class(  # type: ignore[call-arg]
            self.trainable_parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )

    def trainable_parameters(self) -> list[nn.Parameter]:
        """Parameters of the online Q-network that training updates."""
        return [p for p in self.q_net.parameters() if p.requires_grad]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(stream_arch=self.stream_arch, dueling=self.dueling)
        return data
