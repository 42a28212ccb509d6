"""Q-networks of the REQIBA policy: the dueling head (Wang et al. 2016) as an SB3 ``QNetwork``,
``Q = V + A - mean(A)``, and SB3's plain MLP head; both feed their first dense layer only the
nonzero feature columns when the extractor can give them (:func:`mlp_on_features`).
"""

from __future__ import annotations

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, create_mlp
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.dqn.policies import QNetwork
from torch import nn
from torch.nn import functional as F

#: Default widths: one shared dense layer, then one hidden layer + the output layer per stream.
DEFAULT_SHARED_ARCH = (128,)
DEFAULT_STREAM_ARCH = (64,)


def first_layer_on_columns(layer: nn.Linear, values: th.Tensor, columns: th.Tensor) -> th.Tensor:
    """``layer(x)`` for an ``x`` given by its possibly nonzero columns: ``x[:, columns] == values``, 0 elsewhere.

    Computes ``values @ layer.weight[:, columns].T + layer.bias``: the dense layer's function (equal
    to float rounding: the dropped columns only add exact zeros) with the dense layer's parameters,
    whose gradient is nonzero only in ``columns`` (as the dense layer's is, the inputs being 0).

    :param layer: the dense layer (``in_features`` = the full width of ``x``).
    :param values: (B, len(columns)).
    :param columns: int64 column indices into ``x``.
    """
    return F.linear(values, layer.weight.index_select(1, columns), layer.bias)


#: What the first dense layer of a REQIBA Q-network reads: the feature vector, or ``(values, columns)``.
Features = th.Tensor | tuple[th.Tensor, th.Tensor]


def features_for(mlp: nn.Sequential, extractor: BaseFeaturesExtractor, obs: PyTorchObs) -> Features:
    """The extractor's output for ``mlp``: ``(values, columns)`` when it can give them, else the vector.

    When the extractor has ``compact_features`` (:class:`ReqibaExtractor` with ``interference="raw"``,
    whose 3 x zeta x xi interferer entries are mostly empty) and ``mlp`` starts with a dense layer,
    that layer gets the nonzero columns only (:func:`first_layer_on_columns`): fewer multiply-adds
    (docs/benchmarks.md), the same function and parameters.

    :param mlp: the layers after the extractor.
    :param extractor: the features extractor.
    :param obs: preprocessed observations.
    """
    compact = getattr(extractor, "compact_features", None)
    if compact is not None and len(mlp) > 0 and isinstance(mlp[0], nn.Linear):
        given = compact(obs)
        if given is not None:
            return given
    return extractor(obs)


def mlp_on_features(mlp: nn.Sequential, features: Features) -> th.Tensor:
    """``mlp(x)`` for the features ``x`` given by :func:`features_for` (exactly ``mlp(x)`` for a vector)."""
    if isinstance(features, tuple):
        return mlp[1:](first_layer_on_columns(mlp[0], *features))
    return mlp(features)


class ReqibaQNetwork(QNetwork):
    """A ``QNetwork`` computed in two steps, :meth:`features` then :meth:`q_values` (``forward`` is both).

    Subclasses name the layers after the extractor (:attr:`first_mlp`) and compute the Q-values
    from its features. The split lets :class:`~reqiba_sb3.DoubleDQN` extract a replay batch's
    features once for the online and the target network when both extractors compute the same
    function (:func:`shares_features`).
    """

    @property
    def first_mlp(self) -> nn.Sequential:
        """The layers right after the features extractor."""
        raise NotImplementedError

    def features(self, obs: PyTorchObs) -> Features:
        """The extractor's features of (raw) observations, for :meth:`q_values`."""
        preprocessed = preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)
        return features_for(self.first_mlp, self.features_extractor, preprocessed)

    def q_values(self, features: Features) -> th.Tensor:
        """Q-values (batch, n_actions) from :meth:`features`."""
        raise NotImplementedError

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """Q-values (batch, n_actions)."""
        return self.q_values(self.features(obs))


def shares_features(a: nn.Module, b: nn.Module) -> bool:
    """Whether ``a.features(obs)`` may serve ``b.q_values`` as well: both are :class:`ReqibaQNetwork`
    whose extractors are the same class and mode, without parameters or buffers (the ablations'
    extractors, which compute the same function by construction; REQIBA's holds an IPNN)."""
    if not (isinstance(a, ReqibaQNetwork) and isinstance(b, ReqibaQNetwork)):
        return False
    ea, eb = a.features_extractor, b.features_extractor
    same_kind = type(ea) is type(eb) and getattr(ea, "interference", None) == getattr(eb, "interference", None)
    return same_kind and ea.features_dim == eb.features_dim and not ea.state_dict() and not eb.state_dict()


class PlainQNetwork(ReqibaQNetwork):
    """SB3's ``QNetwork`` (an MLP head, the same layers and initial weights) whose first dense layer
    reads only the nonzero feature columns when the extractor gives them (:func:`features_for`)."""

    @property
    def first_mlp(self) -> nn.Sequential:
        return self.q_net

    def q_values(self, features: Features) -> th.Tensor:
        """Q-values (batch, n_actions)."""
        return mlp_on_features(self.q_net, features)


class DuelingQNetwork(ReqibaQNetwork):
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
    :param head_activation_fn: activation after the output layer of each stream (None: linear, ours; the
        authors' published code has ReLU on both, so V >= 0 and A >= 0).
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
        head_activation_fn: type[nn.Module] | None = None,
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
        self.head_activation_fn = head_activation_fn
        head = [] if head_activation_fn is None else [head_activation_fn()]
        self.value_stream = nn.Sequential(*create_mlp(latent, 1, self.stream_arch, activation_fn), *head)
        self.advantage_stream = nn.Sequential(
            *create_mlp(latent, n_actions, self.stream_arch, activation_fn), *[type(m)() for m in head]
        )

    @property
    def first_mlp(self) -> nn.Sequential:
        return self.shared

    def streams(self, obs: PyTorchObs) -> tuple[th.Tensor, th.Tensor]:
        """The two stream outputs: value (batch, 1) and advantage (batch, n_actions)."""
        return self._streams(self.features(obs))

    def _streams(self, features: Features) -> tuple[th.Tensor, th.Tensor]:
        latent = mlp_on_features(self.shared, features)
        return self.value_stream(latent), self.advantage_stream(latent)

    def q_values(self, features: Features) -> th.Tensor:
        """Q-values (batch, n_actions) = V + A - mean(A)."""
        value, advantage = self._streams(features)
        return value + advantage - advantage.mean(dim=1, keepdim=True)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(stream_arch=self.stream_arch, head_activation_fn=self.head_activation_fn)
        return data
