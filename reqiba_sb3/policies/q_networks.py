"""Q-networks of the REQIBA policy: the dueling head (Wang et al. 2016) as an SB3 ``QNetwork``,
``Q = V + A - mean(A)``, and SB3's plain MLP head; both feed their first dense layer only the
nonzero feature columns when the extractor can give them (:func:`mlp_on_features`).
"""

from __future__ import annotations

from typing import Any, cast

import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import is_image_space, preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, create_mlp
from stable_baselines3.common.type_aliases import PyTorchObs
from stable_baselines3.dqn.policies import QNetwork
from torch import nn
from torch.nn import functional as F
from torch.nn.modules import module as torch_module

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
    return extractor.forward(obs) if not hooked(extractor) else extractor(obs)


def hooked(module: nn.Module) -> bool:
    """Whether calling ``module`` runs hooks (its own or torch's global ones), i.e. does more than ``forward``."""
    return bool(
        module._forward_hooks
        or module._forward_pre_hooks
        or module._backward_hooks
        or module._backward_pre_hooks
        or torch_module._global_forward_hooks
        or torch_module._global_forward_pre_hooks
        or torch_module._global_backward_hooks
        or torch_module._global_backward_pre_hooks
    )


def run_sequential(mlp: nn.Sequential, x: th.Tensor) -> th.Tensor:
    """``mlp(x)``: the layers' operations one after the other, as ``nn.Sequential`` calls them, without
    ``nn.Module.__call__`` per layer when no hook is registered (the same operations, so the same
    values and autograd graph; ours). ``nn.Linear`` and ``nn.ReLU`` layers (exactly those classes) run as
    ``F.linear`` on the layer's current weight and bias and ``F.relu``, what their ``forward`` does, without
    its frame and attribute look-ups; any other layer through its ``forward``. A pass of the dueling head
    is measurably faster than through the modules' ``forward`` (docs/benchmarks.md; a greedy
    action at every env step, 3-4 passes per gradient step). With a hook anywhere it is ``mlp(x)``.

    :param mlp: a ``nn.Sequential`` of layers.
    :param x: its input.
    """
    layers = list(mlp._modules.values())
    if hooked(mlp) or any(hooked(layer) for layer in layers):
        return mlp(x)
    for layer in layers:
        kind = type(layer)
        if kind is nn.Linear:
            parameters = layer._parameters
            # _parameters is typed dict[str, Parameter | None]; a Linear's holds its weight (the bias may be None)
            x = F.linear(x, parameters["weight"], parameters["bias"])  # type: ignore[arg-type]
        elif kind is nn.ReLU:
            # kind is nn.ReLU, whose inplace is a bool (mypy reads it through nn.Module.__getattr__)
            x = F.relu(x, inplace=layer.inplace)  # type: ignore[arg-type]
        else:
            x = layer.forward(x)
    return x


def mlp_on_features(mlp: nn.Sequential, features: Features) -> th.Tensor:
    """``mlp(x)`` for the features ``x`` given by :func:`features_for` (exactly ``mlp(x)`` for a vector)."""
    if isinstance(features, tuple):
        # nn.Sequential.__getitem__ is typed Sequential | Module for slices and indices alike
        return run_sequential(cast(nn.Sequential, mlp[1:]), first_layer_on_columns(cast(nn.Linear, mlp[0]), *features))
    return run_sequential(mlp, features)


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
        """The extractor's features of (raw) observations, for :meth:`q_values`.

        SB3's ``preprocess_obs`` first, except when it would return every tensor as it is (a Dict of
        float32 tensors, each for a ``Box`` space that is not an image: ``Tensor.float()`` is then the
        tensor itself), which ``Reqiba-v0`` observations are.
        """
        if not self._preprocess_is_identity(obs):
            obs = preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)
        return features_for(self.first_mlp, self.features_extractor, obs)

    def _preprocess_is_identity(self, obs: PyTorchObs) -> bool:
        """Whether SB3's ``preprocess_obs(obs, self.observation_space)`` returns ``obs``'s tensors unchanged."""
        space = self.observation_space
        plain = self.__dict__.get("_plain_box_keys")
        if plain is None or plain[0] is not space:
            keys: frozenset[str] = frozenset()
            if isinstance(space, spaces.Dict):
                boxes = space.spaces.items()
                keys = frozenset(k for k, s in boxes if isinstance(s, spaces.Box) and not is_image_space(s))
            plain = self.__dict__["_plain_box_keys"] = (space, keys)
        if not isinstance(obs, dict):
            return False
        keys = plain[1]
        return all(key in keys and value.dtype == th.float32 for key, value in obs.items())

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
    return same_kind and ea.features_dim == eb.features_dim and _stateless(ea) and _stateless(eb)


def _stateless(module: nn.Module) -> bool:
    """Whether ``module`` has no parameters and no buffers (an empty ``state_dict()``, without building one)."""
    return next(module.parameters(), None) is None and next(module.buffers(), None) is None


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
        return run_sequential(self.value_stream, latent), run_sequential(self.advantage_stream, latent)

    def q_values(self, features: Features) -> th.Tensor:
        """Q-values (batch, n_actions) = V + A - mean(A)."""
        value, advantage = self._streams(features)
        return value + advantage - advantage.mean(dim=1, keepdim=True)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(stream_arch=self.stream_arch, head_activation_fn=self.head_activation_fn)
        return data
