"""The one YAML reader of user values: settings files, ``--env``/``--set``/``--hyperparams KEY=VALUE``.

PyYAML implements YAML 1.1, whose float needs a dot: ``8e-13`` and ``1e-4`` are read as strings.
:class:`ReqibaSafeLoader` is ``yaml.SafeLoader`` (no object construction, nothing a file holds can
run code) with the float resolver of YAML 1.2's core schema added, so ``8e-13``, ``1e4``, ``1E+3``
and ``-2.5e-3`` are floats as well as YAML 1.1's ``1.0e-3``, ``.5``, ``.inf`` and ``.nan``.
Everything else resolves as in ``yaml.safe_load`` (``10_000`` is an int, ``yes`` a boolean, ``10**10``
a string: nothing is evaluated).

This module imports neither torch nor the rest of the package (but :mod:`reqiba_sb3.errors`).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import yaml

from reqiba_sb3.errors import ReqibaFileError

__all__ = ["ReqibaSafeLoader", "read_mapping_file", "safe_load", "scalar"]

_FLOAT_TAG = "tag:yaml.org,2002:float"
#: YAML 1.1 floats (PyYAML's) plus YAML 1.2 core-schema floats (an exponent without a dot or sign).
_FLOAT_RE = re.compile(
    r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
    |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)


class ReqibaSafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` whose floats follow YAML 1.2 (``8e-13`` is a float, not a string)."""


# Replace (not append to) SafeLoader's float resolver, in this subclass only.
ReqibaSafeLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != _FLOAT_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
ReqibaSafeLoader.add_implicit_resolver(_FLOAT_TAG, _FLOAT_RE, list("-+0123456789."))


def safe_load(text: str) -> Any:
    """``yaml.safe_load`` with YAML 1.2 floats (:class:`ReqibaSafeLoader`).

    :param text: a YAML (or JSON) document.
    """
    return yaml.load(text, Loader=ReqibaSafeLoader)  # a SafeLoader subclass: constructs plain data only


def scalar(text: str) -> Any:
    """One ``KEY=VALUE`` value: ``"8e-13"`` -> 8e-13, ``"50"`` -> 50, ``"true"`` -> True, ``"abc"`` -> "abc".

    A value that is not valid YAML on its own (e.g. ``"a: b: c"``) is kept as the string given.

    :param text: the text after ``=``.
    """
    try:
        return safe_load(text)
    except yaml.YAMLError:
        return text


def read_mapping_file(path: str | os.PathLike[str], what: str) -> dict[str, Any]:
    """The mapping held by a YAML or JSON file (``.json``: JSON, anything else: YAML 1.2 floats).

    An empty file (or ``null``) is an empty mapping.

    :param path: the file.
    :param what: how the error messages call it, e.g. ``"settings file"``.
    :raises FileNotFoundError: the file does not exist (the message names it).
    :raises ReqibaFileError: the file cannot be read as text, is not valid YAML/JSON, or does not hold a
        mapping (the message names the file, and the line of a syntax error).
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} {p} does not exist" if not p.exists() else f"{what} {p} is not a file")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise ReqibaFileError(f"{what} {p} is not UTF-8 text ({err.reason} at byte {err.start})") from None
    try:
        data = json.loads(text) if p.suffix.lower() == ".json" else safe_load(text)
    except json.JSONDecodeError as err:
        raise ReqibaFileError(
            f"{what} {p} is not valid JSON: {err.msg} at line {err.lineno}, column {err.colno}"
        ) from None
    except yaml.YAMLError as err:
        raise ReqibaFileError(f"{what} {p} is not valid YAML: {_yaml_problem(err)}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ReqibaFileError(f"{what} {p} must hold a mapping (KEY: VALUE lines), got a {type(data).__name__}")
    return data


def _yaml_problem(err: yaml.YAMLError) -> str:
    """One line: the problem and where (1-based line and column)."""
    mark = getattr(err, "problem_mark", None)
    problem = getattr(err, "problem", None) or str(err)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return " ".join(f"{problem}{where}".split())
