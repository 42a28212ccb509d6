"""Checks of the DoubleDQN keyword arguments and ReqibaPolicy kwargs before a model is built (by
``reqiba train``, the sweeps, and the model-file loader, which checks the settings a file records).

:func:`check_hyperparams` refuses an unknown name (listing the allowed ones) and a value of the
wrong type or range (naming it and what is allowed); :func:`warn_if_untrained` warns
(:class:`NoTrainingWarning`) when a run would end before its first gradient step. The replay
buffer's size is checked by :class:`reqiba_sb3.DoubleDQN`, which decides what the buffer stores
(:func:`reqiba_sb3.config.bounds.check_replay_memory`).
"""

from __future__ import annotations

import inspect
import math
import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from reqiba_sb3.algorithms import DoubleDQN
from reqiba_sb3.algorithms.double_dqn import EXPLORATION_SCHEDULES, LOSSES
from reqiba_sb3.common.checks import check_number, range_text
from reqiba_sb3.common.errors import ReqibaValueError, shorten
from reqiba_sb3.policies.dqn_policy import ARCHITECTURES, ReqibaPolicy

#: Keyword arguments that ``make_model``/``train`` set themselves, and where to set them instead.
RESERVED: dict[str, str] = {
    "policy": "the policy is ReqibaPolicy",
    "env": "the env is Reqiba-v0 built from the scenario config",
    "seed": "use --seed (train(seed=...))",
    "tensorboard_log": "use --tensorboard-log (train(tensorboard_log=...))",
    "policy_kwargs": "use the settings file's policy_kwargs (train(policy_kwargs=...))",
    "verbose": "train(verbose=...)",
    "replay_memory_budget": "the replay buffer is bounded by reqiba_sb3.config.bounds.MEMORY_BUDGET_BYTES",
}
_IGNORED_PARAMETERS = {"self", "kwargs", "_init_setup_model"}


class NoTrainingWarning(UserWarning):
    """A training run that will end before its first gradient step (its model stays untrained)."""


def allowed_hyperparams() -> list[str]:
    """Names accepted as DoubleDQN overrides: DoubleDQN's and SB3 DQN's keyword arguments, minus
    :data:`RESERVED`."""
    # Imported where used: SB3 and torch, which importing this module must not (``reqiba_sb3.cli.args``
    # reads the allowed names without torch: the torch-free import).
    from stable_baselines3 import DQN

    names: set[str] = set()
    for cls in (DoubleDQN, DQN):
        names.update(inspect.signature(cls.__init__).parameters)
    return sorted(names - _IGNORED_PARAMETERS - set(RESERVED))


def _number(
    kind: str, low: float, high: float, low_inc: bool = True, high_inc: bool = True
) -> Callable[[str, Any], Any]:
    """Checker of an int or float in a range (:func:`reqiba_sb3.common.checks.check_number`; integral floats,
    as YAML may give, are accepted as ints)."""
    allowed = f"{'an integer' if kind == 'int' else 'a number'} in {range_text(low, high, low_inc, high_inc)}"

    def check(name: str, value: Any) -> Any:
        try:
            return check_number(name, value, kind, low, high, low_inc, high_inc)
        except ReqibaValueError:
            raise _invalid(name, value, allowed) from None

    return check


def _boolean(name: str, value: Any) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise _invalid(name, value, "true or false")
    return bool(value)


def _learning_rate(name: str, value: Any) -> Any:
    if callable(value):  # an SB3 schedule, from Python
        return value
    return _number("float", 0.0, math.inf, False, False)(name, value)


def _train_freq(name: str, value: Any) -> Any:
    allowed = 'an integer >= 1 (env steps) or [n, "step"] / [n, "episode"] with n >= 1'
    if isinstance(value, list | tuple):
        if len(value) != 2 or value[1] not in ("step", "episode"):
            raise _invalid(name, value, allowed)
        try:
            n = _number("int", 1, math.inf)(name, value[0])
        except ReqibaValueError:
            raise _invalid(name, value, allowed) from None
        return (n, str(value[1]))
    try:
        return _number("int", 1, math.inf)(name, value)
    except ReqibaValueError:
        raise _invalid(name, value, allowed) from None


def _gradient_steps(name: str, value: Any) -> int:
    allowed = "an integer >= 0, or -1 (as many gradient steps as env steps)"
    try:
        steps = _number("int", -1, math.inf)(name, value)
    except ReqibaValueError:
        raise _invalid(name, value, allowed) from None
    return int(steps)


def _optional_episodes(name: str, value: Any) -> int | None:
    if value is None:
        return None
    try:
        return int(_number("int", 1, math.inf)(name, value))
    except ReqibaValueError:
        raise _invalid(name, value, "null (update every target_update_interval steps) or an integer >= 1") from None


def _optional_class(name: str, value: Any) -> Any:
    if value is not None and not isinstance(value, type):
        raise _invalid(name, value, "null or a replay buffer class (from Python)")
    return value


def _optional_mapping(name: str, value: Any) -> Any:
    if value is not None and not isinstance(value, Mapping):
        raise _invalid(name, value, "null or a mapping of keyword arguments")
    return None if value is None else dict(value)


def _schedule(name: str, value: Any) -> str:

    if value not in EXPLORATION_SCHEDULES:
        raise _invalid(name, value, f"one of {list(EXPLORATION_SCHEDULES)}")
    return str(value)


def _loss(name: str, value: Any) -> str:

    if value not in LOSSES:
        raise _invalid(name, value, f"one of {list(LOSSES)}")
    return str(value)


def _device(name: str, value: Any) -> Any:
    import torch

    allowed = '"auto", "cpu" or "cuda[:N]" (SB3 falls back to the CPU without CUDA), or "mps" where available'
    if isinstance(value, torch.device):
        value = str(value)
    if not isinstance(value, str):
        raise _invalid(name, value, allowed)
    if value != "auto":
        try:
            kind = torch.device(value).type
        except (RuntimeError, ValueError, TypeError):
            raise _invalid(name, value, allowed) from None
        mps = getattr(torch.backends, "mps", None)
        if kind not in ("cpu", "cuda") and not (kind == "mps" and mps is not None and mps.is_available()):
            raise _invalid(name, value, allowed)  # meta, xla, mps without its backend, ...: tracebacks later
    return value


_INF = math.inf
#: Largest minibatch (ours): a batch of 2**16 default observations takes about 100 MB per copy.
MAX_BATCH_SIZE = 2**16
#: Most layers and widest layer of ``net_arch`` / ``stream_arch`` (ours; the networks' bytes are then measured
#: on the meta device against the memory budget, :mod:`reqiba_sb3.model_files.size`).
MAX_LAYERS = 64
MAX_WIDTH = 2**20
#: Largest n-step return horizon (ours): far above any discount's useful horizon.
MAX_N_STEPS = 10_000
#: name -> checker(name, value) -> normalised value. SB3's own constraints, made explicit.
CHECKS: dict[str, Callable[[str, Any], Any]] = {
    "learning_rate": _learning_rate,
    "buffer_size": _number("int", 1, _INF),
    "learning_starts": _number("int", 0, _INF),
    "batch_size": _number("int", 1, MAX_BATCH_SIZE),
    "tau": _number("float", 0.0, 1.0, False, True),
    "gamma": _number("float", 0.0, 1.0),
    "train_freq": _train_freq,
    "gradient_steps": _gradient_steps,
    "replay_buffer_class": _optional_class,
    "replay_buffer_kwargs": _optional_mapping,
    "optimize_memory_usage": _boolean,
    "n_steps": _number("int", 1, MAX_N_STEPS),
    "target_update_interval": _number("int", 1, _INF),
    "exploration_fraction": _number("float", 0.0, 1.0, False, True),
    "exploration_initial_eps": _number("float", 0.0, 1.0),
    "exploration_final_eps": _number("float", 0.0, 1.0),
    "max_grad_norm": _number("float", 0.0, _INF, False, False),
    "stats_window_size": _number("int", 1, _INF),
    "device": _device,
    "double_q": _boolean,
    "exploration_schedule": _schedule,
    "exploration_decay": _number("float", 0.0, 1.0, False, True),
    "target_update_episodes": _optional_episodes,
    "cache_frozen_features": _boolean,
    "frozen_stage_per_episode": _boolean,
    "cache_target_q": _boolean,
    "loss": _loss,
}


def check_hyperparams(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Validated and normalised DoubleDQN keyword arguments (ints as int, ``train_freq`` lists as tuples).

    :param kwargs: a preset's keyword arguments with the user's overrides.
    :raises ReqibaValueError: an unknown or reserved name (listing the allowed ones), or a value of the
        wrong type or range (naming the name, the value and what is allowed).
    """
    reserved = sorted(set(kwargs) & set(RESERVED))
    if reserved:
        raise ReqibaValueError(
            "; ".join(f"hyperparameter {name!r} cannot be overridden: {RESERVED[name]}" for name in reserved)
        )
    allowed = allowed_hyperparams()
    unknown = sorted(set(kwargs) - set(allowed))
    if unknown:
        raise ReqibaValueError(f"unknown DoubleDQN hyperparameter(s) {unknown}: allowed {allowed}")
    out = {}
    for name, value in kwargs.items():
        check = CHECKS.get(name)
        out[name] = value if check is None else check(name, value)
    initial = out.get("exploration_initial_eps", 1.0)
    final = out.get("exploration_final_eps", 0.05)
    if final > initial:
        raise ReqibaValueError(
            f"hyperparameters exploration_final_eps={final!r} and exploration_initial_eps={initial!r} are invalid: "
            "allowed exploration_final_eps <= exploration_initial_eps"
        )
    return out


#: ``ReqibaPolicy`` keyword arguments that a settings file or ``train(policy_kwargs=...)`` may give.
def allowed_policy_kwargs() -> list[str]:
    """Names of ``ReqibaPolicy``'s keyword arguments (minus the spaces and schedule SB3 passes)."""

    params = inspect.signature(ReqibaPolicy.__init__).parameters
    return sorted(set(params) - {"self", "observation_space", "action_space", "lr_schedule"})


def check_policy_kwargs(policy_kwargs: Mapping[str, Any] | None) -> dict[str, Any]:
    """Validated ``ReqibaPolicy`` keyword arguments (unknown names and wrong layer sizes refused).

    :param policy_kwargs: the kwargs, or None.
    """
    if policy_kwargs is None:
        return {}
    if not isinstance(policy_kwargs, Mapping):
        raise _invalid("policy_kwargs", policy_kwargs, "a mapping of ReqibaPolicy keyword arguments")
    allowed = allowed_policy_kwargs()
    unknown = sorted(set(policy_kwargs) - set(allowed))
    if unknown:
        raise ReqibaValueError(
            f"unknown ReqibaPolicy keyword argument(s) {unknown} in policy_kwargs: allowed {allowed}"
        )
    out = dict(policy_kwargs)
    for name in ("net_arch", "stream_arch"):
        value = out.get(name)
        ok = value is None or (
            isinstance(value, list | tuple)
            and len(value) <= MAX_LAYERS
            and all(isinstance(w, int | np.integer) and not isinstance(w, bool) and 1 <= w <= MAX_WIDTH for w in value)
        )
        if not ok:
            raise _invalid(
                f"policy_kwargs {name}", value, f"null or a list of at most {MAX_LAYERS} layer widths in 1..{MAX_WIDTH}"
            )
    for name in ("optimizer_kwargs", "features_extractor_kwargs"):
        if out.get(name) is not None and not isinstance(out[name], Mapping):
            raise _invalid(f"policy_kwargs {name}", out[name], "null or a mapping of keyword arguments")
    if "dueling" in out:
        out["dueling"] = _boolean("policy_kwargs dueling", out["dueling"])
    if "architecture" in out:
        if out["architecture"] not in ARCHITECTURES:
            raise _invalid("policy_kwargs architecture", out["architecture"], f"one of {list(ARCHITECTURES)}")
    extractor_kwargs = out.get("features_extractor_kwargs")
    if extractor_kwargs is not None and not isinstance(extractor_kwargs, Mapping):
        raise _invalid("policy_kwargs features_extractor_kwargs", extractor_kwargs, "a mapping")
    for name in ("features_extractor_class", "activation_fn", "optimizer_class"):
        if name in out and not isinstance(out[name], type):
            raise _invalid(f"policy_kwargs {name}", out[name], "a class (from Python)")
    return out


def warn_if_untrained(kwargs: Mapping[str, Any], episodes: int, episode_steps: int, n_envs: int) -> bool:
    """Warn (:class:`NoTrainingWarning`) if ``episodes`` end before the first gradient step.

    SB3 trains after a rollout of ``train_freq`` steps (per env) once more than ``learning_starts``
    env steps have been taken; the last rollout ends at the first multiple of its length at or
    after the run's total.

    :param kwargs: the checked DoubleDQN keyword arguments (with the preset's).
    :param episodes: training episodes (summed over envs).
    :param episode_steps: steps per episode T.
    :param n_envs: parallel envs.
    :return: True if a warning was issued.
    """
    total = episodes * episode_steps
    starts = int(kwargs.get("learning_starts", 100))
    freq = kwargs.get("train_freq", 4)
    n, unit = freq if isinstance(freq, tuple) else (int(freq), "step")
    rollout = n * (episode_steps if unit == "episode" else 1) * n_envs
    last = -(-total // rollout) * rollout
    if int(kwargs.get("gradient_steps", 1)) == 0:
        reason = "gradient_steps=0"
    elif last <= starts:
        needed = starts // episode_steps + 1
        reason = (
            f"{total} env steps ({episodes} episodes x {episode_steps} steps) do not pass learning_starts={starts}; "
            f"train for at least {needed} episodes or lower learning_starts"
        )
    else:
        return False
    warnings.warn(
        f"no gradient step will happen ({reason}): the saved model is untrained", NoTrainingWarning, stacklevel=3
    )
    return True


def _invalid(name: str, value: Any, allowed: str) -> ReqibaValueError:
    where = name if name.startswith("policy_kwargs") else f"hyperparameter {name}"
    return ReqibaValueError(f"{where}={shorten(value)} is invalid: allowed {allowed}")
