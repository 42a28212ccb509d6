"""The REQIBA DQN policy: frozen-IPNN features extractor + dueling Q-head (paper Fig. 2)."""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.dqn.policies import DQNPolicy, QNetwork
from torch import nn

from reqiba_sb3.common.errors import ReqibaValueError, shorten
from reqiba_sb3.policies.extractors import ReqibaExtractor
from reqiba_sb3.policies.frozen_stage import FEATURES_KEY, FrozenStage, with_features_key, with_precomputed_key
from reqiba_sb3.policies.optimizers import FlatAdam
from reqiba_sb3.policies.q_networks import DuelingQNetwork, PlainQNetwork, ReqibaQNetwork, hooked

#: Q-network architectures of :class:`ReqibaPolicy`: ours, or the authors' published code's.
ARCHITECTURES = ("ours", "authors")
#: Activation of both output layers of the authors' dueling head (``activation = 'relu'`` in their
#: ``value_output`` and ``adv_output`` layers).
AUTHORS_HEAD: type[nn.Module] = nn.ReLU
_DEFAULTS = {"activation_fn": nn.ReLU, "dueling": True}


def _is_default(name: str, value: Any) -> bool:
    """Whether ``value`` is ReqibaPolicy's default for ``name`` (so it was probably not given)."""
    return name in _DEFAULTS and value is _DEFAULTS[name]


def optimizer_used(
    optimizer_class: type[th.optim.Optimizer], optimizer_kwargs: dict[str, Any] | None
) -> tuple[type[th.optim.Optimizer], dict[str, Any]]:
    """The optimizer class and keywords :class:`ReqibaPolicy` builds for the ones it is given: Adam and AdamW
    get ``foreach=True`` unless ``foreach`` or ``fused`` is given, and Adam then runs as
    :class:`~reqiba_sb3.policies.optimizers.FlatAdam` (the same updates over flat buffers; ours)."""
    kwargs = dict(optimizer_kwargs or {})
    if issubclass(optimizer_class, th.optim.Adam | th.optim.AdamW) and not {"foreach", "fused"} & set(kwargs):
        kwargs["foreach"] = True
        if optimizer_class is th.optim.Adam:
            optimizer_class = FlatAdam
    return optimizer_class, kwargs


class ReqibaPolicy(DQNPolicy):
    """DQN policy with :class:`ReqibaExtractor` (frozen IPNN) and a :class:`DuelingQNetwork`.

    Works with plain ``stable_baselines3.DQN`` (pass the class) and with
    :class:`reqiba_sb3.DoubleDQN` (alias ``"ReqibaPolicy"``). The optimizer holds only the
    trainable parameters: the frozen IPNN is never updated. Once its features extractor is built,
    the policy asks it whether it has a frozen stage (``has_frozen_stage``); if so the policy's
    observation space becomes the env's plus the optional key ``interference_dbm`` (see
    :func:`~reqiba_sb3.policies.frozen_stage.with_precomputed_key`), so that it accepts reduced
    observations (carrying i_zeta) as well as raw ones, and :attr:`frozen_stage` is that extractor.

    :param observation_space: the ``Reqiba-v0`` Dict observation space.
    :param action_space: ``Discrete(zeta)``.
    :param lr_schedule: learning-rate schedule.
    :param net_arch: shared dense widths of the dueling head (default ``[128]``); with
        ``dueling=False`` the widths of a plain MLP head (default ``[128, 64]``).
    :param stream_arch: hidden widths of the value and advantage streams (default ``[64]``).
    :param dueling: use the dueling head (True, the paper) or SB3's plain MLP head.
    :param activation_fn: activation function.
    :param architecture: ``"ours"`` (the other keyword arguments decide) or ``"authors"``: the Q-network of the
        authors' published code (``REQIBAEvaluation.R``): dueling, one shared dense layer and one hidden layer
        per stream, each ``3 * zeta + 2`` units wide (their ``inputNum``, 32 for zeta = 10) and linear, ReLU on
        both output layers (:data:`AUTHORS_HEAD`). With ``"authors"``, ``net_arch``, ``stream_arch``,
        ``activation_fn`` and ``dueling`` must be left out or equal those values.
    :param features_extractor_class: features extractor (default :class:`ReqibaExtractor`).
    :param features_extractor_kwargs: its keyword arguments, e.g. ``{"interference": "none"}``.
    :param normalize_images: unused (vector observations).
    :param optimizer_class: optimizer (Adam).
    :param optimizer_kwargs: optimizer keyword arguments besides the learning rate. With Adam or AdamW
        and neither ``foreach`` nor ``fused`` given, ``foreach=True`` is used: on CPU torch's foreach
        ops run the per-tensor kernels of the default loop, so the updates are bit-identical to it,
        with less Python per step (ours); Adam then runs as :class:`~reqiba_sb3.policies.optimizers.FlatAdam`,
        the same updates over a few flat buffers (ours). Pass ``{"foreach": True}`` for torch's own Adam.

    Speed (ours, same results): :meth:`set_training_mode`, which SB3 calls around every rollout and
    gradient step, flips the flags of a flat list of modules instead of recursing through
    ``nn.Module.train``; :meth:`greedy_actions` is SB3's greedy ``predict`` without its generic
    observation handling.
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
        architecture: str = "ours",
    ) -> None:
        if architecture not in ARCHITECTURES:
            raise ReqibaValueError(f"architecture={shorten(architecture)} is invalid: allowed {list(ARCHITECTURES)}")
        self.architecture = architecture
        self._head_activation_fn: type[nn.Module] | None = None
        if architecture == "authors":
            width = 3 * int(action_space.n) + 2
            given = {
                "net_arch": net_arch,
                "stream_arch": stream_arch,
                "activation_fn": activation_fn,
                "dueling": dueling,
            }
            theirs = {"net_arch": [width], "stream_arch": [width], "activation_fn": nn.Identity, "dueling": True}
            clash = [k for k, v in given.items() if v is not None and v != theirs[k] and not _is_default(k, v)]
            if clash:
                raise ReqibaValueError(
                    f"architecture='authors' sets {clash} itself ({ {k: theirs[k] for k in clash} }): leave them out"
                )
            # theirs is a dict of mixed values, so each value is typed object
            net_arch, stream_arch, activation_fn, dueling = theirs.values()  # type: ignore[assignment]
            self._head_activation_fn = AUTHORS_HEAD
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
        extractor = net_args["features_extractor"]
        if getattr(extractor, "has_frozen_stage", False):
            # observations may carry the frozen stage's output instead of its inputs (replayed ones do),
            # and stored ones the whole extractor's output (FrozenFeatureReplayBuffer)
            space = with_precomputed_key(self.observation_space)
            if getattr(extractor, "feature_cacheable", False):
                space = with_features_key(space, extractor.features_dim)
            self.observation_space = net_args["observation_space"] = space
        if not self.dueling:
            return PlainQNetwork(**net_args).to(self.device)
        return DuelingQNetwork(
            **net_args, stream_arch=self.stream_arch, head_activation_fn=self._head_activation_fn
        ).to(self.device)

    def _build(self, lr_schedule: Schedule) -> None:
        optimizer_class, kwargs = optimizer_used(self.optimizer_class, self.optimizer_kwargs)
        # SB3's _build ends with an optimizer over every parameter, replaced below: of the class used here, so
        # that a FlatAdam run builds no torch Adam (whose first method call imports torch._dynamo, seconds;
        # reqiba_sb3.policies.optimizers). The class given stays the policy's (saved with the model).
        given = self.optimizer_class
        self.optimizer_class = optimizer_class
        try:
            super()._build(lr_schedule)
        finally:
            self.optimizer_class = given
        # Rebuild the optimizer over the trainable parameters only (the IPNN is frozen).
        # a torch.optim.Optimizer subclass, which takes lr (the base class's constructor takes defaults instead)
        self.optimizer = optimizer_class(  # type: ignore[call-arg]
            self.trainable_parameters(), lr=lr_schedule(1), **kwargs
        )
        self._mode_switch: tuple[nn.Module, list[nn.Module], list[nn.Module]] | None = None

    def set_training_mode(self, mode: bool) -> None:
        """SB3's ``set_training_mode`` (the online Q-network's modules take ``mode``, its IPNN stays in
        eval mode, the target network is left alone), by setting each module's ``training`` flag.

        Falls back to SB3's recursion when a module of the Q-network overrides ``train`` (other than
        :class:`ReqibaExtractor`, whose override is the IPNN rule above).
        """
        switch = self._flat_mode_switch()
        if switch is None or not isinstance(mode, bool):  # nn.Module.train refuses a non-bool mode
            super().set_training_mode(mode)
            return
        trained, frozen = switch
        for module in trained:
            module.__dict__["training"] = mode  # what nn.Module.train sets, without its __setattr__
        for module in frozen:
            module.__dict__["training"] = False
        self.__dict__["training"] = mode

    def _flat_mode_switch(self) -> tuple[list[nn.Module], list[nn.Module]] | None:
        """(modules that take the mode, modules kept in eval mode) of the online Q-network, or None
        when SB3's recursion must run (a module with its own ``train``). Cached per Q-network object.

        A module added to the Q-network after the first call is not seen: rebuild the policy instead.
        """
        cached = getattr(self, "_mode_switch", None)
        if cached is not None and cached[0] is self.q_net:
            return cached[1], cached[2]
        frozen: list[nn.Module] = []
        for module in self.q_net.modules():
            if isinstance(module, ReqibaExtractor) and module.ipnn is not None:
                frozen += list(module.ipnn.modules())
        frozen_ids = {id(m) for m in frozen}
        trained = [m for m in self.q_net.modules() if id(m) not in frozen_ids]
        for module in trained:
            own = type(module).train
            if own is not nn.Module.train and not isinstance(module, ReqibaExtractor):
                return None
        self._mode_switch = (self.q_net, trained, frozen)
        return trained, frozen

    def greedy_actions(self, observations: dict[str, np.ndarray]) -> np.ndarray:
        """Greedy actions, shape (B,), of a batch of observations (key -> array with a leading batch
        dimension, raw or reduced): what SB3's ``predict(observations, deterministic=True)`` returns for
        them, computed the same way (the online Q-network in eval mode, under ``no_grad``).

        :param observations: key -> array of shape (B, *space shape) for keys of :attr:`observation_space`.
        """
        self.set_training_mode(False)
        device = self._parameter_device()
        q_net = self.q_net
        with th.no_grad():
            if FEATURES_KEY in observations:  # the extractor's output (DoubleDQN attaches it): all the extractor reads
                features = th.as_tensor(observations[FEATURES_KEY], device=device)
                # forward() would preprocess nothing and the extractor return the float32 features as given
                given = getattr(q_net.features_extractor, "feature_cacheable", False) and features.dtype == th.float32
                if (
                    given
                    and isinstance(q_net, ReqibaQNetwork)
                    and not hooked(q_net)
                    and not hooked(q_net.features_extractor)
                ):
                    return q_net.q_values(features).argmax(dim=1).reshape(-1).cpu().numpy()
                observations = {FEATURES_KEY: observations[FEATURES_KEY]}
            tensors = {key: th.as_tensor(value, device=device) for key, value in observations.items()}
            q_values = q_net(tensors) if hooked(q_net) else q_net.forward(tensors)
        return q_values.argmax(dim=1).reshape(-1).cpu().numpy()

    def _parameter_device(self) -> th.device:
        """SB3's ``self.device`` (the device of the first parameter), remembered until the policy moves."""
        device = self.__dict__.get("_device")
        if device is None:
            device = self.__dict__["_device"] = self.device
        return device

    def _apply(self, *args: Any, **kwargs: Any) -> ReqibaPolicy:
        self.__dict__.pop("_device", None)  # .to(), .cpu(), ... may move the parameters
        return super()._apply(*args, **kwargs)

    @property
    def frozen_stage(self) -> FrozenStage | None:
        """The online Q-network's features extractor if it has a frozen stage (the IPNN), else None.

        What :class:`~reqiba_sb3.DoubleDQN` reduces observations with and hands the replay buffer.
        """
        extractor = self.q_net.features_extractor
        return cast(FrozenStage, extractor) if getattr(extractor, "has_frozen_stage", False) else None

    @property
    def observation_keys(self) -> tuple[str, ...] | None:
        """The observation keys the features extractor reads (its ``used_keys``), None if it does not say."""
        keys = getattr(self.q_net.features_extractor, "used_keys", None)
        return None if keys is None else tuple(keys)

    def trainable_parameters(self) -> list[nn.Parameter]:
        """Parameters of the online Q-network that training updates."""
        return [p for p in self.q_net.parameters() if p.requires_grad]

    def saved_extractor_kwargs(self) -> dict[str, Any]:
        """``features_extractor_kwargs`` that rebuild the extractor without reading a weights file.

        The given ones plus, with an IPNN, ``saved_ipnn``: its architecture, metadata and digest
        (:attr:`ReqibaExtractor.ipnn_record`); the tensors come from the saved state dict. A model
        saved this way loads after its IPNN weights file moved or was deleted.
        """
        kwargs = dict(self.features_extractor_kwargs)
        record = getattr(self.q_net.features_extractor, "ipnn_record", None)
        if record is not None:
            kwargs["saved_ipnn"] = record
        return kwargs

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            stream_arch=self.stream_arch,
            dueling=self.dueling,
            architecture=self.architecture,
            features_extractor_kwargs=self.saved_extractor_kwargs(),
        )
        return data


def features_extractor_of(model: Any) -> BaseFeaturesExtractor | None:
    """The features extractor of an SB3 DQN-family model's online Q-network (``model.policy.q_net``),
    or None when the model has none (another algorithm, or no policy yet).

    :param model: an SB3 algorithm (e.g. :class:`~reqiba_sb3.DoubleDQN`) or anything else.
    """
    q_net = getattr(getattr(model, "policy", None), "q_net", None)
    extractor = getattr(q_net, "features_extractor", None)
    return extractor if isinstance(extractor, BaseFeaturesExtractor) else None
