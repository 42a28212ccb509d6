"""A model's settings as plain JSON: the algorithm's and the policy's keyword arguments.

A model file (:mod:`reqiba_sb3.model_files`) records how to rebuild its model, generically:

- the algorithm: its class by registered name (:data:`ALGORITHMS`) and every keyword argument of
  its constructor (``DoubleDQN``'s and SB3 ``DQN``'s), read from the model attribute of the same
  name, or of the name :data:`ATTRIBUTE_OF` gives (SB3 keeps a few under another name);
- the policy: its class by registered name (:data:`POLICIES`) and the keyword arguments SB3 saves
  with a policy (``policy._get_constructor_parameters()``, which rebuilds it), minus the spaces
  and the schedule, which the loader derives.

Values are JSON; a class is ``{"class": "<name>"}``, allowed only as the value of a keyword of
:data:`CLASSES` and only one of the classes listed there for that keyword. So a new keyword of
``DoubleDQN`` or ``ReqibaPolicy`` whose value is JSON needs no line here; one whose attribute has
another name needs a line in :data:`ATTRIBUTE_OF`; a class-valued one a line in :data:`CLASSES`
(and a new class a name in its line).

Read back, names are checked against the constructors' signatures and values by the checks of
``reqiba train`` (:func:`~reqiba_sb3.algorithms.hyperparams.check_hyperparams`,
:func:`~reqiba_sb3.algorithms.hyperparams.check_policy_kwargs`); the extractor keywords of
:data:`SCENARIO_KEYWORDS` (which may name a weights file) are replaced by the loaded scenario's
values, so no path from a file is ever opened. The choices of this module are ours.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from enum import Enum
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import DictReplayBuffer, NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.torch_layers import CombinedExtractor, FlattenExtractor
from stable_baselines3.common.type_aliases import TrainFreq
from stable_baselines3.common.utils import ConstantSchedule, FloatSchedule
from stable_baselines3.dqn.policies import DQNPolicy, MultiInputPolicy
from torch import nn

from reqiba_sb3.algorithms import DoubleDQN
from reqiba_sb3.algorithms.buffers import FrozenFeatureReplayBuffer, TrimmedReplayBuffer
from reqiba_sb3.algorithms.hyperparams import check_hyperparams, check_policy_kwargs
from reqiba_sb3.common.errors import ReqibaFileError, ReqibaValueError, shorten
from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.policies import ReqibaExtractor, ReqibaPolicy

#: Algorithms a model file may name (a ``DQN`` loads as a ``DoubleDQN`` with ``double_q=False``: the same
#: algorithm, and the replay buffer bounded by the memory budget).
ALGORITHMS: dict[str, type[DQN]] = {"DoubleDQN": DoubleDQN, "DQN": DQN}
#: Policies a model file may name.
POLICIES: dict[str, type[DQNPolicy]] = {"ReqibaPolicy": ReqibaPolicy, "MultiInputPolicy": MultiInputPolicy}
#: Keyword arguments whose value is a class, and the classes each may name (by ``__name__``).
CLASSES: dict[str, tuple[type, ...]] = {
    "activation_fn": (nn.ReLU, nn.Tanh, nn.LeakyReLU, nn.ELU, nn.GELU, nn.SiLU, nn.Sigmoid, nn.Identity),
    "optimizer_class": (th.optim.Adam, th.optim.AdamW, th.optim.SGD, th.optim.RMSprop),
    "features_extractor_class": (ReqibaExtractor, CombinedExtractor, FlattenExtractor),
    "replay_buffer_class": (
        *(ReplayBuffer, DictReplayBuffer, NStepReplayBuffer, FrozenFeatureReplayBuffer, TrimmedReplayBuffer),
    ),
}
#: Algorithm keyword -> the model attribute that holds it, where the names differ.
ATTRIBUTE_OF: dict[str, str] = {
    "exploration_schedule": "exploration_schedule_name",
    "stats_window_size": "_stats_window_size",
}
#: Algorithm keywords not recorded: the loader sets them (the env, the device, the memory budget, no logging).
NOT_RECORDED = frozenset(
    {"self", "kwargs", "policy", "env", "policy_kwargs", "device", "_init_setup_model"}
    | {"replay_memory_budget", "verbose", "tensorboard_log"}
)
#: Policy keywords not recorded: derived from the env and the algorithm.
POLICY_DERIVED = frozenset({"self", "observation_space", "action_space", "lr_schedule"})
#: ``features_extractor_kwargs`` that the loader replaces with the loaded scenario's values.
SCENARIO_KEYWORDS: dict[str, Callable[[ReqibaConfig], Any]] = {
    "ipnn_weights": lambda config: config.ipnn_weights,
    "config": lambda config: config.to_dict(),
}


# ------------------------------------------------------------------------------------------- to JSON
def to_json(value: Any, name: str) -> Any:
    """``value`` as plain JSON (a class as ``{"class": name}`` when ``name`` is a keyword of :data:`CLASSES`).

    :param value: a keyword argument's value.
    :param name: its keyword (a dotted path inside mappings), for the class rule and messages.
    :raises ReqibaValueError: a value that has no JSON form here.
    """
    keyword = name.rsplit(".", 1)[-1]
    if isinstance(value, type) and value in CLASSES.get(keyword, ()):
        return {"class": value.__name__}
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, TrainFreq):
        return [int(value.frequency), str(value.unit.value)]
    if isinstance(value, FloatSchedule):
        return to_json(value.value_schedule, name)
    if isinstance(value, ConstantSchedule):  # rl-zoo3 passes a constant learning rate as one: its value rebuilds it
        return to_json(value.val, name)
    if isinstance(value, Enum | np.generic):
        return to_json(value.value if isinstance(value, Enum) else value.item(), name)
    if isinstance(value, list | tuple):
        return [to_json(v, f"{name}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, Mapping) and all(isinstance(k, str) for k in value):
        return {k: to_json(v, f"{name}.{k}") for k, v in value.items()}
    raise ReqibaValueError(
        f"{name}={shorten(value)} cannot be recorded in a model file: allowed JSON values and, for "
        f"{sorted(CLASSES)}, the classes reqiba_sb3.model_files.settings.CLASSES lists (save other models with "
        "model.save and load them with DoubleDQN.load, for files you trust)"
    )


def algorithm_keywords(cls: type) -> list[str]:
    """The recorded keyword arguments of an algorithm class: its constructors' up to SB3's ``DQN``."""
    names: set[str] = set()
    for klass in cls.__mro__:
        if "__init__" in vars(klass):
            names.update(inspect.signature(vars(klass)["__init__"]).parameters)
        if klass is DQN:
            break
    return sorted(names - NOT_RECORDED)


def algorithm_record(model: Any) -> dict[str, Any]:
    """``{"class", "kwargs"}`` of a model's algorithm (module docstring)."""
    name = _registered(ALGORITHMS, type(model), "algorithm")
    kwargs = {}
    for key in algorithm_keywords(type(model)):
        attribute = ATTRIBUTE_OF.get(key, key)
        if not hasattr(model, attribute):
            raise ReqibaValueError(
                f"{name} keyword {key!r} is not an attribute of the model: name its attribute in "
                "reqiba_sb3.model_files.settings.ATTRIBUTE_OF"
            )
        kwargs[key] = to_json(getattr(model, attribute), key)
    return {"class": name, "kwargs": kwargs}


def policy_record(policy: Any) -> dict[str, Any]:
    """``{"class", "kwargs"}`` of a model's policy (module docstring)."""
    name = _registered(POLICIES, type(policy), "policy")
    params = policy._get_constructor_parameters()
    return {"class": name, "kwargs": {k: to_json(v, k) for k, v in params.items() if k not in POLICY_DERIVED}}


def _registered(table: Mapping[str, type], cls: type, what: str) -> str:
    for name, registered in table.items():
        if registered is cls:
            return name
    raise ReqibaValueError(f"{what} {cls.__name__} cannot be recorded in a model file: allowed {sorted(table)}")


# ------------------------------------------------------------------------------------------- from JSON
def _from_json(value: Any, name: str, where: str) -> Any:
    if isinstance(value, dict) and set(value) == {"class"}:
        allowed = {c.__name__: c for c in CLASSES.get(name.rsplit(".", 1)[-1], ())}
        if not isinstance(value["class"], str) or value["class"] not in allowed:
            raise ReqibaFileError(
                f"{where}: {name}={shorten(value)} is not allowed: a class may only be the value of "
                f"{sorted(CLASSES)}, one of the classes reqiba_sb3.model_files.settings.CLASSES lists for it"
            )
        return allowed[value["class"]]
    if isinstance(value, dict):
        return {k: _from_json(v, f"{name}.{k}", where) for k, v in value.items()}
    if isinstance(value, list):
        return [_from_json(v, f"{name}[{i}]", where) for i, v in enumerate(value)]
    return value


def _record(raw: Any, table: Mapping[str, type], what: str, where: str) -> tuple[type, dict[str, Any]]:
    """The class and the decoded keyword arguments of an algorithm or policy record."""
    ok = isinstance(raw, dict) and set(raw) == {"class", "kwargs"} and isinstance(raw["kwargs"], dict)
    if not ok or not isinstance(raw["class"], str) or raw["class"] not in table:
        raise ReqibaFileError(
            f"{where}: {what}={shorten(raw)} is invalid: expected {{'class': one of {sorted(table)}, 'kwargs': {{}}}}"
        )
    return table[raw["class"]], {k: _from_json(v, k, where) for k, v in raw["kwargs"].items()}


def _refuse_unknown(names: Any, allowed: Any, what: str, where: str) -> None:
    unknown = sorted(set(names) - set(allowed))
    if unknown:
        raise ReqibaFileError(f"{where}: unknown {what} keyword(s) {shorten(unknown)}: allowed {sorted(allowed)}")


def algorithm_from_record(raw: Any, where: str) -> tuple[type[DoubleDQN], dict[str, Any]]:
    """The algorithm class to build and its checked keyword arguments (``seed`` among them): a file naming
    SB3's ``DQN`` is built as :class:`DoubleDQN` with ``double_q=False`` (the same update, and a bounded buffer).

    :param raw: the ``algorithm`` value of a model file's JSON.
    :param where: the file, for messages.
    :raises ReqibaFileError: an unknown class or keyword, a class where none may be, a bad value.
    """

    cls, kwargs = _record(raw, ALGORITHMS, "algorithm", where)
    _refuse_unknown(kwargs, algorithm_keywords(cls), "algorithm", where)
    seed = kwargs.pop("seed", None)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32):
        raise ReqibaFileError(f"{where}: algorithm seed={shorten(seed)} is invalid: allowed null or 0 <= seed < 2**32")
    try:
        kwargs = {**check_hyperparams(kwargs), "seed": seed}
    except ValueError as err:
        raise ReqibaFileError(f"{where}: algorithm settings: {err}") from None
    return DoubleDQN, ({**kwargs, "double_q": False} if cls is DQN else kwargs)


def policy_from_record(raw: Any, where: str, config: ReqibaConfig) -> tuple[type[DQNPolicy], dict[str, Any]]:
    """The policy class and its checked keyword arguments, the extractor's scenario keywords replaced.

    :param raw: the ``policy`` value of a model file's JSON.
    :param where: the file, for messages.
    :param config: the loaded scenario (:data:`SCENARIO_KEYWORDS` take its values).
    :raises ReqibaFileError: an unknown class or keyword, a class where none may be, a bad value.
    """

    cls, kwargs = _record(raw, POLICIES, "policy", where)
    _refuse_unknown(kwargs, set(inspect.signature(cls).parameters) - POLICY_DERIVED, "policy", where)
    try:
        kwargs = check_policy_kwargs(kwargs)
    except ValueError as err:
        raise ReqibaFileError(f"{where}: policy settings: {err}") from None
    extractor_kwargs = kwargs.get("features_extractor_kwargs") or {}
    extractor_class = kwargs.get("features_extractor_class", ReqibaExtractor)
    allowed = set(inspect.signature(extractor_class.__init__).parameters) - {"self", "observation_space"}
    _refuse_unknown(extractor_kwargs, allowed, "features extractor", where)
    for key in set(extractor_kwargs) & set(SCENARIO_KEYWORDS):
        extractor_kwargs[key] = SCENARIO_KEYWORDS[key](config)
    if extractor_kwargs:
        kwargs["features_extractor_kwargs"] = extractor_kwargs
    return cls, kwargs
