"""The table of every ``ReqibaConfig`` field, generated at build time (``<!-- reqiba: config-table -->``).

Each row comes from the code, so the table cannot drift from it:

- name, type and default: ``dataclasses.fields(ReqibaConfig)`` (a field stored as a ``str`` enum, given by its
  name: ``str (CandidateRule)``);
- allowed values: what the config's own check says when handed a value no field accepts
  (:func:`allowed_text`; the first thing to adapt if the checks move or gain a function that describes them);
- description: the field's ``:param name:`` entry in the ``ReqibaConfig`` docstring.
"""

from __future__ import annotations

import dataclasses
import enum
import re
from typing import Any

_PARAM = re.compile(r"^\s*:param (\w+):\s*(.*)$")
_ALLOWED = re.compile(r"(?:expected|allowed(?: values are)?)\s+(.+)$")
_HEADER = ("field", "type", "default", "allowed", "meaning")


class _NoValue:
    """A value of no field's type (so every field's check refuses it)."""

    def __repr__(self) -> str:
        return "<no value>"


def allowed_text(name: str) -> str:
    """The allowed values of one field, as the config's check states them in its error message.

    :param name: a ``ReqibaConfig`` field.
    :raises RuntimeError: if the check accepts the probe or its message names no allowed values (then adapt
        this function to the checks).
    """
    from reqiba_sb3.config import ReqibaConfig

    try:
        ReqibaConfig(**{name: _NoValue()})
    except ValueError as err:
        message = str(err)
    else:
        raise RuntimeError(f"ReqibaConfig accepted {name}=<no value>: adapt allowed_text() to its checks")
    match = _ALLOWED.search(message)
    if match is None:
        raise RuntimeError(f"the check of {name} names no allowed values ({message!r}): adapt allowed_text()")
    return match.group(1)


def param_docs(docstring: str) -> dict[str, str]:
    """The ``:param name: text`` entries of a docstring, continuation lines joined."""
    docs: dict[str, str] = {}
    current = None
    for line in docstring.splitlines():
        match = _PARAM.match(line)
        if match:
            current = match.group(1)
            docs[current] = match.group(2).strip()
        elif current and line.strip() and not line.strip().startswith(":"):
            docs[current] += " " + line.strip()
        else:
            current = None
    return docs


def _default_text(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return repr(value)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def config_rows() -> list[tuple[str, str, str, str, str]]:
    """One (field, type, default, allowed, meaning) row per ``ReqibaConfig`` field, in declaration order.

    :raises RuntimeError: if a field has no ``:param:`` entry in the ``ReqibaConfig`` docstring.
    """
    from reqiba_sb3.config import ReqibaConfig

    docs = param_docs(ReqibaConfig.__doc__ or "")
    rows = []
    for field in dataclasses.fields(ReqibaConfig):
        if field.name not in docs:
            raise RuntimeError(f"ReqibaConfig field {field.name!r} has no ':param {field.name}:' in the docstring")
        type_text = field.type if isinstance(field.type, str) else getattr(field.type, "__name__", str(field.type))
        if isinstance(field.default, enum.StrEnum):  # given by name, stored as the enum
            type_text = f"str ({type(field.default).__name__})"
        rows.append((field.name, type_text, _default_text(field.default), allowed_text(field.name), docs[field.name]))
    return rows


def config_table_markdown() -> str:
    """The Markdown table of :func:`config_rows`."""
    lines = ["| " + " | ".join(_HEADER) + " |", "|" + "---|" * len(_HEADER)]
    for name, type_text, default, allowed, meaning in config_rows():
        cells = (f"`{name}`", type_text, f"`{default}`", allowed, meaning)
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines)
