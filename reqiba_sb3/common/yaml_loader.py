"""The one YAML reader of user values: settings files, ``--env``/``--set``/``--hyperparams KEY=VALUE``.

PyYAML implements YAML 1.1, whose float needs a dot: ``8e-13`` and ``1e-4`` are read as strings.
:class:`ReqibaSafeLoader` is ``yaml.SafeLoader`` (no object construction, nothing a file holds can
run code) with the float resolver of YAML 1.2's core schema added, so ``8e-13``, ``1e4``, ``1E+3``
and ``-2.5e-3`` are floats as well as YAML 1.1's ``1.0e-3``, ``.5``, ``.inf`` and ``.nan``.
Everything else resolves as in ``yaml.safe_load`` (``10_000`` is an int, ``yes`` a boolean, ``10**10``
a string: nothing is evaluated).

Bounds (ours): a file is read within :data:`MAX_FILE_BYTES`; a document whose aliases expand to
more than :data:`MAX_EXPANDED_NODES` nodes (a "billion laughs" file: a few hundred bytes of nested
aliases standing for millions of values), that refers to itself, or that nests deeper than
:data:`MAX_DEPTH` is refused before any value is built. Every error a tag's constructor raises
(``!!float abc``, ``2020-13-45``, an integer of 5000 digits, ``!!timestamp x``, ``!!int 0xZZ``,
``!!bool maybe``) is one ``yaml.YAMLError`` naming the line. The values of a file are plain data,
what JSON holds (strings, integers of at most 64 bits, floats, booleans, null, lists, mappings with
string keys): a date, a set or binary is refused naming its key, so every settings file can be
recorded in a model file. Errors of :func:`read_mapping_file` are one
:class:`~reqiba_sb3.common.errors.ReqibaFileError` naming the file, values cut by
:func:`~reqiba_sb3.common.errors.shorten`.

This module imports neither torch nor the rest of the package (only :mod:`reqiba_sb3.common.errors` and
:mod:`reqiba_sb3.common.file_reading`).
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import yaml

from reqiba_sb3.common.errors import ReqibaFileError, cut, shorten
from reqiba_sb3.common.file_reading import MAX_JSON_DEPTH, MAX_JSON_INT, parse_json, read_bytes, shown_path

__all__ = [
    "MAX_DEPTH",
    "MAX_EXPANDED_NODES",
    "MAX_FILE_BYTES",
    "ReqibaSafeLoader",
    "check_expansion",
    "plain_data_problem",
    "read_mapping_file",
    "safe_load",
    "scalar",
]

#: Largest settings or config file read (bytes).
MAX_FILE_BYTES = 2**20
#: Most nodes a YAML document may stand for once its aliases are expanded.
MAX_EXPANDED_NODES = 100_000
#: Deepest nesting of lists and mappings (as for JSON files).
MAX_DEPTH = MAX_JSON_DEPTH
#: What a tag's constructor raises on a value it cannot read (PyYAML lets them through).
_CONSTRUCTOR_ERRORS = (ValueError, TypeError, AttributeError, OverflowError, IndexError, KeyError, ArithmeticError)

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
    """``yaml.SafeLoader`` whose floats follow YAML 1.2 (``8e-13`` is a float, not a string), and whose
    constructors' errors are ``yaml.YAMLError`` naming the line."""

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except yaml.YAMLError:
            raise
        except _CONSTRUCTOR_ERRORS as err:
            value = node.value if isinstance(node, yaml.ScalarNode) else f"<{type(node).__name__}>"
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"cannot read {node.tag.rsplit(':', 1)[-1]} {shorten(value, 60)}: {cut(str(err), 80)}",
                node.start_mark,
            ) from None


# Replace (not append to) SafeLoader's float resolver, in this subclass only.
ReqibaSafeLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != _FLOAT_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
ReqibaSafeLoader.add_implicit_resolver(_FLOAT_TAG, _FLOAT_RE, list("-+0123456789."))


def safe_load(text: str) -> Any:
    """``yaml.safe_load`` with YAML 1.2 floats (:class:`ReqibaSafeLoader`), its aliases bounded.

    :param text: a YAML (or JSON) document.
    :raises yaml.YAMLError: invalid YAML, or a document over the bounds of the module docstring.
    """
    loader = ReqibaSafeLoader(text)  # a SafeLoader subclass: constructs plain data only
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        check_expansion(node)
        return loader.construct_document(node)
    except RecursionError:
        raise yaml.YAMLError("the document is nested deeper than can be read") from None
    finally:
        loader.dispose()


def check_expansion(root: yaml.Node) -> None:
    """Refuse a node graph standing for more than :data:`MAX_EXPANDED_NODES` nodes, a cyclic one, or
    one nested deeper than :data:`MAX_DEPTH`."""
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    open_nodes: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, closing = stack.pop()
        children = _children(node)
        if closing:
            open_nodes.discard(id(node))
            size[id(node)] = min(MAX_EXPANDED_NODES + 1, 1 + sum(size[id(c)] for c in children))
            nested = isinstance(node, yaml.CollectionNode)
            depth[id(node)] = max((depth[id(c)] for c in children), default=0) + nested
            if depth[id(node)] > MAX_DEPTH:
                raise yaml.YAMLError(f"the document is nested deeper than can be read (allowed <= {MAX_DEPTH} levels)")
        elif id(node) in open_nodes:
            raise yaml.YAMLError("the document refers to itself through an alias")
        elif id(node) not in size:
            open_nodes.add(id(node))
            stack.append((node, True))
            stack.extend((c, False) for c in children)
    if size[id(root)] > MAX_EXPANDED_NODES:
        raise yaml.YAMLError(f"the document's aliases expand to more than {MAX_EXPANDED_NODES} values")


def plain_data_problem(value: Any, where: str = "") -> str | None:
    """What keeps ``value`` from being plain data (JSON's: strings, 64-bit integers, floats, booleans,
    null, lists, mappings with string keys), naming the key; None when it is plain data.

    :param value: a value read from YAML (at most :data:`MAX_DEPTH` deep).
    :param where: the key path so far, for the message.
    """
    if value is None or isinstance(value, str | bool | float):
        return None
    if isinstance(value, int):
        return (
            None
            if abs(value) <= MAX_JSON_INT
            else f"{where or 'the value'}: integer {shorten(value, 40)} does not fit in 64 bits"
        )
    if isinstance(value, list):
        for i, item in enumerate(value):
            problem = plain_data_problem(item, f"{where}[{i}]")
            if problem:
                return problem
        return None
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, str):
                return (
                    f"{where or 'the document'}: key {shorten(key, 60)} is a {type(key).__name__}: allowed string keys"
                )
            problem = plain_data_problem(item, f"{where}.{key}" if where else key)
            if problem:
                return problem
        return None
    return (
        f"{where or 'the value'}={shorten(value, 60)} is a {type(value).__name__}: allowed plain data (strings, "
        "numbers, booleans, null, lists, mappings)"
    )


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return list(node.value) if isinstance(node, yaml.SequenceNode) else []


def scalar(text: str) -> Any:
    """One ``KEY=VALUE`` value: ``"8e-13"`` -> 8e-13, ``"50"`` -> 50, ``"true"`` -> True, ``"abc"`` -> "abc".

    A value that is not valid YAML on its own (e.g. ``"a: b: c"``) is kept as the string given.

    :param text: the text after ``=``.
    """
    try:
        value = safe_load(text)
    except yaml.YAMLError:
        return text
    return text if plain_data_problem(value) else value


def read_mapping_file(path: str | os.PathLike[str], what: str) -> dict[str, Any]:
    """The mapping held by a YAML or JSON file (``.json``: JSON, anything else: YAML 1.2 floats).

    An empty file (or ``null``) is an empty mapping.

    :param path: the file.
    :param what: how the error messages call it, e.g. ``"settings file"``.
    :raises ReqibaFileError: the file does not exist, is over :data:`MAX_FILE_BYTES`, is not UTF-8
        text, is not valid YAML/JSON (or over the bounds of the module docstring), or does not hold
        a mapping (the message names the file, and the line of a syntax error).
    """
    p = Path(path)
    blob = read_bytes(p, MAX_FILE_BYTES, what)
    if p.suffix.lower() == ".json":
        data = parse_json(blob, f"{what} {p}", allow_nan=True)
    else:
        try:
            data = safe_load(blob.decode("utf-8"))
        except UnicodeDecodeError as err:
            raise ReqibaFileError(f"{what} {p} is not UTF-8 text ({err.reason} at byte {err.start})") from None
        except yaml.YAMLError as err:
            raise ReqibaFileError(f"{what} {p} is not valid YAML: {_yaml_problem(err)}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ReqibaFileError(f"{what} {p} must hold a mapping (KEY: VALUE lines), got a {type(data).__name__}")
    problem = plain_data_problem(data)
    if problem:
        raise ReqibaFileError(f"{what} {shown_path(p)}: {problem}")
    return data


def _yaml_problem(err: yaml.YAMLError) -> str:
    """One line: the problem and where (1-based line and column)."""
    mark = getattr(err, "problem_mark", None)
    problem = getattr(err, "problem", None) or str(err)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return " ".join(f"{problem}{where}".split())
