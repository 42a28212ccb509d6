"""The entries of a Stable-Baselines3 model ``.zip``, rebuilt without running code from the file.

An SB3 model zip holds ``data`` (JSON; every attribute JSON cannot hold is a cloudpickle, base64
encoded under a ``":serialized:"`` key, next to a JSON description of its first-level attributes),
``*.pth`` entries (``torch.save`` checkpoints: the policy's and optimizer's state dicts, and
``pytorch_variables.pth``) and two text entries. ``BaseAlgorithm.load`` unpickles every
``":serialized:"`` entry it is not given in ``custom_objects``: a crafted file runs any code then.
It reads the ``.pth`` entries with ``torch.load(weights_only=True)`` (torch's restricted unpickler:
tensors and plain containers only; an explicit ``weights_only=True`` is not overridden by
``TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD``).

:func:`rebuild_serialized` returns a replacement for every serialized entry of a model's ``data``
(or raises :class:`ModelFileError` naming the entry), so that ``load(..., custom_objects=...)``
unpickles nothing; :func:`check_torch_entries` statically checks the ``.pth`` entries first. How
each entry is rebuilt (ours; SB3 2.x, DQN family):

=============================== ==============================================================
entry                           rebuilt from
=============================== ==============================================================
observation_space, action_space the caller's spaces (REQIBA: an env built from the stored config),
                                else the JSON description (a Dict of Box spaces, Discrete)
policy_class                    an allow-list of policy classes, identified by the JSON
                                description (module, and the class name in its methods' reprs)
replay_buffer_class             the same, over SB3's replay buffers and ours
policy_kwargs                   its JSON description; classes in it from an allow-list
                                (activations, optimizers, features extractors)
lr_schedule                     ``FloatSchedule(learning_rate)`` (``learning_rate`` a JSON number)
exploration_schedule            ``LinearSchedule`` of the JSON ``exploration_*`` fields
train_freq                      the caller's value, else read statically from the pickle's
                                opcodes (``pickletools``: nothing is built, nothing runs)
_last_obs, _last_original_obs,  None: rollout state, reset by SB3 before training resumes
_last_episode_starts
ep_info_buffer,                 None: episode statistics (SB3 makes new ones in ``learn``)
ep_success_buffer
anything else                   refused (:class:`ModelFileError` naming the file and the entry)
=============================== ==============================================================

``lr_schedule`` and ``exploration_schedule`` are recomputed by ``_setup_model`` anyway; a callable
``learning_rate`` (a pickled schedule) is refused. A ``data`` key ``env`` (SB3 never writes one; a
string there would be ``gym.make``-d on load, which imports a module named by the file) is refused.
"""

from __future__ import annotations

import io
import pickletools
import re
import zipfile
from collections.abc import Mapping
from functools import lru_cache
from typing import Any

from reqiba_sb3.errors import ReqibaFileError

#: Marker key of a cloudpickled entry in SB3's ``data`` JSON.
SERIALIZED_KEY = ":serialized:"
#: Entries reset to None: SB3 state that a loaded model does not need (it is rebuilt before training).
RESET_ENTRIES: tuple[str, ...] = (
    "_last_obs",
    "_last_original_obs",
    "_last_episode_starts",
    "ep_info_buffer",
    "ep_success_buffer",
)
#: ``data`` keys refused even as plain JSON.
FORBIDDEN_KEYS: tuple[str, ...] = ("env",)

_FUNCTION_REPR = re.compile(r"<function ([A-Za-z_][\w.]*)\.[A-Za-z_]\w* at 0x[0-9a-fA-F]+>")
_CLASS_REPR = re.compile(r"<class '([A-Za-z_][\w.]*)'>")
_BOX_REPR = re.compile(
    r"'(?P<key>[^']+)': Box\((?P<low>[-+\w.]+), (?P<high>[-+\w.]+), \((?P<shape>[\d, ]*)\), (?P<dtype>\w+)\)"
)


class ModelFileError(ReqibaFileError):
    """A model file that cannot be loaded safely (the message names the file and the entry)."""


# ---------------------------------------------------------------------------------------- classes
@lru_cache(maxsize=1)
def allowed_classes() -> dict[str, type]:
    """Classes a model file may name (``module.qualname`` -> class): SB3's DQN policies, SB3's and
    reqiba-sb3's replay buffers, features extractors, torch activations and optimizers."""
    import torch as th
    from stable_baselines3.common import buffers, torch_layers
    from stable_baselines3.dqn import policies as dqn_policies

    from reqiba_sb3.algorithms.buffers import FrozenFeatureReplayBuffer, TrimmedReplayBuffer
    from reqiba_sb3.policies.dqn_policy import ReqibaPolicy
    from reqiba_sb3.policies.extractors import ReqibaExtractor

    classes: list[type] = [
        ReqibaPolicy,
        dqn_policies.DQNPolicy,
        dqn_policies.MultiInputPolicy,
        dqn_policies.CnnPolicy,
        buffers.ReplayBuffer,
        buffers.DictReplayBuffer,
        FrozenFeatureReplayBuffer,
        TrimmedReplayBuffer,
        ReqibaExtractor,
        torch_layers.FlattenExtractor,
        torch_layers.CombinedExtractor,
        torch_layers.NatureCNN,
        th.optim.Adam,
        th.optim.AdamW,
        th.optim.SGD,
        th.optim.RMSprop,
    ]
    if hasattr(buffers, "NStepReplayBuffer"):
        classes.append(buffers.NStepReplayBuffer)
    nn = th.nn
    classes += [nn.ReLU, nn.Tanh, nn.ELU, nn.LeakyReLU, nn.GELU, nn.SiLU, nn.Sigmoid, nn.Identity]
    return {f"{c.__module__}.{c.__qualname__}": c for c in classes}


def _class_from_description(description: Mapping[str, Any], entry: str, source: str) -> type:
    """The allowed class a serialized class entry describes (its module and its methods' names)."""
    module = description.get("__module__")
    prefixes = {
        m.group(1) for v in description.values() if isinstance(v, str) for m in [_FUNCTION_REPR.fullmatch(v)] if m
    }
    if not isinstance(module, str) or len(prefixes) != 1:
        raise ModelFileError(
            f"model file {source}: data entry {entry!r} is a pickled class whose JSON description does not name it "
            "(no single '<function Class.method ...>'): it cannot be rebuilt without unpickling it"
        )
    name = f"{module}.{prefixes.pop()}"
    return _allowed_class(name, entry, source)


def _allowed_class(name: str, entry: str, source: str) -> type:
    cls = allowed_classes().get(name)
    if cls is None:
        raise ModelFileError(
            f"model file {source}: data entry {entry!r} names class {name!r}, which is not one reqiba-sb3 loads "
            f"from untrusted files (allowed: {sorted(allowed_classes())}); load the file with DoubleDQN.load(path) "
            "only if you trust it"
        )
    return cls


def _policy_kwargs(description: Mapping[str, Any], source: str) -> dict[str, Any]:
    """``policy_kwargs`` from its JSON description: JSON values as they are, ``<class '...'>`` from the allow-list."""
    out: dict[str, Any] = {}
    for key, value in description.items():
        if key.startswith(":"):
            continue
        if isinstance(value, str) and value.startswith("<"):
            m = _CLASS_REPR.fullmatch(value)
            if m is None:
                raise ModelFileError(
                    f"model file {source}: data entry 'policy_kwargs' holds {key}={value[:80]!r}, an object that "
                    "cannot be rebuilt without unpickling it"
                )
            out[key] = _allowed_class(m.group(1), f"policy_kwargs.{key}", source)
        elif isinstance(value, str) and value[:1] in ("{", "[", "("):
            raise ModelFileError(
                f"model file {source}: data entry 'policy_kwargs' holds {key}={value[:80]!r}, a container with "
                "objects JSON cannot hold: it cannot be rebuilt without unpickling it"
            )
        else:
            out[key] = value
    return out


# ---------------------------------------------------------------------------------------- spaces
def spaces_from_description(data: Mapping[str, Any], source: str) -> tuple[Any, Any]:
    """``(observation_space, action_space)`` from the JSON descriptions SB3 stores next to the pickles.

    Supported: a ``Dict`` of ``Box`` spaces with scalar bounds, and ``Discrete`` (Reqiba-v0's); the
    bounds are those printed in the description (float32 to the digits printed).
    """
    return _dict_space(data.get("observation_space"), source), _discrete_space(data.get("action_space"), source)


def _described(data: Mapping[str, Any], entry: str) -> Mapping[str, Any] | None:
    value = data.get(entry)
    return value if isinstance(value, Mapping) else None


def parse_dict_description(description: Any) -> dict[str, tuple[float, float, tuple[int, ...], str]] | None:
    """key -> (low, high, shape, dtype) of a ``Dict``-of-``Box`` description, or None if not one."""
    if not isinstance(description, Mapping) or "gymnasium.spaces.dict.Dict" not in str(description.get(":type:")):
        return None
    text = description.get("spaces")
    if not isinstance(text, str) or not (text.startswith("{") and text.endswith("}")):
        return None
    items = _BOX_REPR.findall(text)
    rebuilt = "{" + ", ".join(f"'{k}': Box({lo}, {hi}, ({s}), {dt})" for k, lo, hi, s, dt in items) + "}"
    if not items or rebuilt != text:
        return None
    try:
        return {
            k: (float(lo), float(hi), tuple(int(n) for n in s.split(",") if n.strip()), dt)
            for k, lo, hi, s, dt in items
        }
    except ValueError:
        return None


def _dict_space(description: Any, source: str) -> Any:
    import numpy as np
    from gymnasium import spaces

    parsed = parse_dict_description(description)
    if parsed is None:
        raise ModelFileError(
            f"model file {source}: data entry 'observation_space' is not described as a Dict of Box spaces that "
            "reqiba-sb3 can rebuild, and the file carries no scenario config to build it from"
        )
    try:
        return spaces.Dict(
            {k: spaces.Box(lo, hi, shape=shape, dtype=np.dtype(dt)) for k, (lo, hi, shape, dt) in parsed.items()}
        )
    except (TypeError, ValueError) as err:
        raise ModelFileError(f"model file {source}: data entry 'observation_space' is invalid: {err}") from None


def _discrete_space(description: Any, source: str) -> Any:
    from gymnasium import spaces

    n, start = parse_discrete_description(description)
    if n is None:
        raise ModelFileError(
            f"model file {source}: data entry 'action_space' is not described as a Discrete space that reqiba-sb3 "
            "can rebuild"
        )
    return spaces.Discrete(n, start=start)


def parse_discrete_description(description: Any) -> tuple[int | None, int]:
    """``(n, start)`` of a ``Discrete`` description (``(None, 0)`` if it is not one)."""
    if not isinstance(description, Mapping) or "gymnasium.spaces.discrete.Discrete" not in str(
        description.get(":type:")
    ):
        return None, 0
    try:
        n, start = int(str(description["n"])), int(str(description.get("start", 0)))
    except (KeyError, ValueError):
        return None, 0
    return (n, start) if n >= 1 else (None, 0)


def check_spaces_match(data: Mapping[str, Any], observation_space: Any, action_space: Any, source: str) -> None:
    """Refuse spaces whose keys, shapes or dtypes differ from the file's own description of its spaces.

    A description this module cannot parse is not checked (the weights' shapes are checked on load).
    """
    parsed = parse_dict_description(data.get("observation_space"))
    if parsed is not None and hasattr(observation_space, "spaces"):
        want = {k: (shape, dt) for k, (_, _, shape, dt) in parsed.items()}
        have = {k: (tuple(s.shape), str(s.dtype)) for k, s in observation_space.spaces.items()}
        if want != have:
            diff = sorted(k for k in set(want) | set(have) if want.get(k) != have.get(k))
            raise ModelFileError(
                f"model file {source}: the model was saved with observations {want}, its stored scenario gives "
                f"{have} (differing keys {diff}): the file is inconsistent"
            )
    n, _ = parse_discrete_description(data.get("action_space"))
    if n is not None and getattr(action_space, "n", n) != n:
        raise ModelFileError(
            f"model file {source}: the model was saved with {n} actions, its stored scenario gives {action_space.n}: "
            "the file is inconsistent"
        )


# ---------------------------------------------------------------------------------------- train_freq
def train_freq_from_pickle(serialized: str, source: str) -> tuple[int, str]:
    """``(frequency, unit)`` of a pickled ``TrainFreq``, read from its opcodes without unpickling.

    The pickle must mention only the strings ``stable_baselines3.common.type_aliases``, ``TrainFreq``,
    ``TrainFrequencyUnit`` and the unit, and exactly one integer; nothing is built or imported.
    """
    import base64
    import binascii

    allowed_ops = {
        "PROTO", "FRAME", "SHORT_BINUNICODE", "BINUNICODE", "UNICODE", "MEMOIZE", "BINGET", "LONG_BINGET",
        "BINPUT", "LONG_BINPUT", "STACK_GLOBAL", "GLOBAL", "BININT", "BININT1", "BININT2", "TUPLE1", "TUPLE2",
        "TUPLE", "MARK", "REDUCE", "NEWOBJ", "STOP",
    }  # fmt: skip
    names = {"stable_baselines3.common.type_aliases", "TrainFreq", "TrainFrequencyUnit"}
    bad = ModelFileError(
        f"model file {source}: data entry 'train_freq' is not a plain SB3 TrainFreq: it cannot be rebuilt without "
        "unpickling it (pass custom_objects={'train_freq': (n, 'step')} if you know it)"
    )
    try:
        ops = list(pickletools.genops(base64.b64decode(serialized.encode(), validate=True)))
    except (ValueError, binascii.Error, UnicodeError):
        raise bad from None
    ints: list[int] = []
    units: list[str] = []
    for op, arg, _ in ops:
        if op.name not in allowed_ops:
            raise bad
        if op.name == "GLOBAL":
            module, _, name = str(arg).partition(" ")
            if module not in names or name not in names:
                raise bad
        elif isinstance(arg, str) and op.name.endswith("UNICODE"):
            if arg in ("step", "episode"):
                units.append(arg)
            elif arg not in names:
                raise bad
        elif op.name.startswith("BININT"):
            ints.append(int(arg))
    if len(ints) != 1 or len(units) != 1 or ints[0] < 1:
        raise bad
    return ints[0], units[0]


# ---------------------------------------------------------------------------------------- data
def serialized_entries(data: Mapping[str, Any]) -> dict[str, Mapping[str, Any]]:
    """The top-level entries of ``data`` that SB3 would unpickle (those with a ``":serialized:"`` key)."""
    return {k: v for k, v in data.items() if isinstance(v, Mapping) and SERIALIZED_KEY in v}


def rebuild_serialized(
    data: Mapping[str, Any],
    source: str,
    *,
    observation_space: Any = None,
    action_space: Any = None,
    train_freq: tuple[int, str] | None = None,
) -> dict[str, Any]:
    """A ``custom_objects`` mapping that replaces every serialized entry of ``data``.

    :param data: the parsed ``data`` JSON of a model zip.
    :param source: the file's name, for error messages.
    :param observation_space: the model's observation space (None: from the JSON description).
    :param action_space: its action space (None: from the JSON description).
    :param train_freq: ``(frequency, unit)`` (None: read statically from the pickle).
    :raises ModelFileError: for an entry that cannot be rebuilt, naming it.
    """
    for key in FORBIDDEN_KEYS:
        if key in data:
            raise ModelFileError(
                f"model file {source}: data entry {key!r} is not written by SB3 and would be acted on when loading "
                "(an env id is made with gym.make, importing a module): refused"
            )
    entries = serialized_entries(data)
    objects: dict[str, Any] = {}
    if "observation_space" in entries or "action_space" in entries:
        if observation_space is None or action_space is None:
            described = spaces_from_description(data, source)
            observation_space = described[0] if observation_space is None else observation_space
            action_space = described[1] if action_space is None else action_space
    for key, entry in entries.items():
        if key == "observation_space":
            objects[key] = observation_space
        elif key == "action_space":
            objects[key] = action_space
        elif key in ("policy_class", "replay_buffer_class"):
            objects[key] = _class_from_description(entry, key, source)
        elif key == "policy_kwargs":
            objects[key] = _policy_kwargs(entry, source)
        elif key == "lr_schedule":
            objects[key] = _lr_schedule(data, source)
        elif key == "exploration_schedule":
            objects[key] = _exploration_schedule(data, source)
        elif key == "train_freq":
            given = train_freq
            objects[key] = given if given is not None else train_freq_from_pickle(entry[SERIALIZED_KEY], source)
        elif key in RESET_ENTRIES:
            objects[key] = None
        elif key == "learning_rate":
            raise ModelFileError(
                f"model file {source}: data entry 'learning_rate' is a pickled schedule (a callable): it cannot be "
                "rebuilt without unpickling it; load the file with DoubleDQN.load(path) only if you trust it"
            )
        else:
            raise ModelFileError(
                f"model file {source}: data entry {key!r} is a pickled {entry.get(':type:', 'object')} that "
                "reqiba-sb3 does not know how to rebuild without running code from the file: refused (load it with "
                "DoubleDQN.load(path) only if you trust the file)"
            )
    return objects


def _number(data: Mapping[str, Any], key: str, source: str) -> float:
    value = data.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ModelFileError(f"model file {source}: data entry {key!r} is {value!r}: expected a JSON number")
    return float(value)


def _lr_schedule(data: Mapping[str, Any], source: str) -> Any:
    from stable_baselines3.common.utils import FloatSchedule

    if isinstance(data.get("learning_rate"), Mapping):
        raise ModelFileError(
            f"model file {source}: data entry 'learning_rate' is a pickled schedule (a callable): it cannot be "
            "rebuilt without unpickling it; load the file with DoubleDQN.load(path) only if you trust it"
        )
    return FloatSchedule(_number(data, "learning_rate", source))


def _exploration_schedule(data: Mapping[str, Any], source: str) -> Any:
    from stable_baselines3.common.utils import LinearSchedule

    return LinearSchedule(
        _number(data, "exploration_initial_eps", source),
        _number(data, "exploration_final_eps", source),
        _number(data, "exploration_fraction", source),
    )


# ---------------------------------------------------------------------------------------- .pth
def is_torch_entry(name: str) -> bool:
    """Whether SB3's loader reads ``name`` with ``torch.load`` (every ``*.pth`` entry of the zip)."""
    return name.rsplit("/", 1)[-1].endswith(".pth") and not name.endswith("/")


def check_torch_entries(archive: zipfile.ZipFile, source: str) -> None:
    """Refuse ``.pth`` entries that torch's ``weights_only`` loading would not accept, before SB3 reads them.

    Each must be a ``torch.save`` zip checkpoint whose pickle names only globals torch allows for
    ``weights_only`` (``torch.serialization.get_unsafe_globals_in_checkpoint``, a static scan).
    Needs torch >= 2.6 (earlier ``weights_only`` loading had a code-execution hole, CVE-2025-32434).
    """
    import torch

    version = tuple(int(x) for x in re.findall(r"\d+", torch.__version__)[:2])
    if version < (2, 6):
        raise ModelFileError(
            f"loading model file {source} safely needs torch >= 2.6 (weights_only loading), found {torch.__version__}"
        )
    for name in archive.namelist():
        if not is_torch_entry(name):
            continue
        blob = archive.read(name)
        if not blob.startswith(b"PK\x03\x04"):
            raise ModelFileError(
                f"model file {source}: entry {name!r} is not a torch.save zip checkpoint (legacy pickle format): "
                "refused"
            )
        try:
            unsafe = torch.serialization.get_unsafe_globals_in_checkpoint(io.BytesIO(blob))
        except Exception as err:  # any parse failure of an untrusted entry is a refusal
            raise ModelFileError(
                f"model file {source}: entry {name!r} is not a valid torch checkpoint: {err}"
            ) from None
        if unsafe:
            raise ModelFileError(
                f"model file {source}: entry {name!r} names globals {unsafe} that weights-only loading does not "
                "allow (tensors and plain containers only): refused"
            )
