"""Dueling Q-network (Wang et al. 2016) as an SB3 ``QNetwork``: ``Q = V + A - mean(A)``."""

from __future__ import annotations

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, create_mlp
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.dqn.policies import QNetwork
from torch import nn

#: Default widths: one shared dense layer, then one hidden layer + the output layer per stream.
DEFAULT_SHARED_ARCH = (128,)
DEFAULT_STREAM_ARCH = (64,)


class DuelingQNetwork(QNetwork):
    """Action-value network with a dueling head (paper Section IV.C.2).

    ``features -> shared dense layers -> {value stream -> V (1), advantage stream -> A (n_actions)}``,
    combined as ``Q = V + A - mean_a(A)``. With the defaults each stream has two dense layers
    (``stream_arch`` hidden widths plus its output layer).

    :param observation_space: observation space.
    :param action_space: action space (``Discrete``).
    :param features_extractor: the features extractor.
    :param features_dim: its output size.
    :param net_arch: widths of the shared dense layers (default ``[128]``).
    :param stream_arch: hidden widths of each stream before its output layer (default ``[64]``).
    :param activation_fn: activation after every hidden dense layer.
    :param normalize_images: passed to SB3 (unused for vector observations).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        net_arch: list[int] | None = None,
        stream_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
    ) -> None:
        net_arch = list(DEFAULT_SHARED_ARCH if net_arch is None else net_arch)
        # QNetwork.__init__ sets up the SB3 parts and builds a plain MLP head (self.q_net) that this
        # network replaces. It is built with torch's RNG forked, so the dueling layers below draw the
        # same initial weights as if it had never been built, and then dropped.
        with th.random.fork_rng(devices=[]):
            super().__init__(
                observation_space,
                action_space,
                features_extractor=features_extractor,
                features_dim=features_dim,
                net_arch=net_arch,
                activation_fn=activation_fn,
                normalize_images=normalize_images,
            )
        del self.q_net
        self.stream_arch = list(DEFAULT_STREAM_ARCH if stream_arch is None else stream_arch)
        n_actions = int(self.action_space.n)
        shared = create_mlp(features_dim, -1, self.net_arch, activation_fn)  # -1: no output layer
        self.shared = nn.Sequential(*shared)
        latent = self.net_arch[-1] if self.net_arch else features_dim
        self.value_stream = nn.Sequential(*create_mlp(latent, 1, self.stream_arch, activation_fn))
        self.advantage_stream = nn.Sequential(*create_mlp(latent, n_actions, self.stream_arch, activation_fn))

    def streams(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """The two stream outputs: value (batch, 1) and advantage (batch, n_actions)."""
        latent = self.shared(self.extract_features(obs, self.features_extractor))
        return self.value_stream(latent), self.advantage_stream(latent)

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """Q-values (batch, n_actions) = V + A - mean(A)."""
        value, advantage = self.streams(obs)
        return value + advantage - advantage.mean(dim=1, keepdim=True)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(stream_arch=self.stream_arch)
        return data
