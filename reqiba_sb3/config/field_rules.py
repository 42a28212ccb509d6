"""What each ``ReqibaConfig`` field accepts: one named rule per field, held in the field's metadata.

A field is declared once, ``name: type = setting(default, rule)``; the config's constructor runs each
field's :meth:`FieldRule.check` (:func:`rule_of`), which refuses a bad value with a
:class:`~reqiba_sb3.common.errors.ReqibaValueError` naming the field, the value and what is allowed, and
returns the value normalised (ints stored as ``int``, floats as ``float``, a rule as its enum).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np

from reqiba_sb3.common.checks import check_number
from reqiba_sb3.common.errors import ReqibaValueError

#: The metadata key of a field's rule.
RULE_KEY = "reqiba_rule"


class FieldRule(Protocol):
    """What one field accepts."""

    def check(self, name: str, value: Any) -> Any:
        """``value`` normalised if the field accepts it.

        :param name: the field, for the message.
        :param value: the value given.
        :raises ReqibaValueError: naming the field, the value and what is allowed.
        """
        ...


@dataclass(frozen=True)
class Number:
    """A real number (``kind="float"``) or an integer in a range (an infinite end is never inclusive).

    :param kind: ``"float"`` or ``"int"``.
    :param low: lower end.
    :param high: upper end.
    :param low_inclusive: whether ``low`` is allowed.
    :param high_inclusive: whether ``high`` is allowed.
    """

    kind: Literal["float", "int"]
    low: float
    high: float = math.inf
    low_inclusive: bool = True
    high_inclusive: bool = False

    def check(self, name: str, value: Any) -> int | float:
        """:func:`~reqiba_sb3.common.checks.check_number` of the range."""
        return check_number(name, value, self.kind, self.low, self.high, self.low_inclusive, self.high_inclusive)


def positive() -> Number:
    """A float in (0, inf)."""
    return Number("float", 0.0, low_inclusive=False)


@dataclass(frozen=True)
class Flag:
    """True or False (NumPy booleans accepted, stored as ``bool``)."""

    def check(self, name: str, value: Any) -> bool:
        """``value`` as a ``bool``."""
        if not isinstance(value, bool | np.bool_):
            raise ReqibaValueError(f"{name}={value!r} is invalid: allowed values are True or False")
        return bool(value)


@dataclass(frozen=True)
class Choice:
    """One of a few names.

    :param values: the allowed names.
    :param parse: turns an allowed name into the stored value (e.g. an enum); None: stored as ``str``.
    """

    values: tuple[str, ...]
    parse: Callable[[str], Any] | None = None

    def check(self, name: str, value: Any) -> Any:
        """``value`` (one of :attr:`values`) as the stored value."""
        if value not in self.values:
            raise ReqibaValueError(f"{name}={value!r} is invalid: allowed values are {list(self.values)}")
        return str(value) if self.parse is None else self.parse(value)


@dataclass(frozen=True)
class OptionalPath:
    """None (the file shipped in the package) or a non-empty path (``os.PathLike`` stored as ``str``)."""

    def check(self, name: str, value: Any) -> str | None:
        """``value`` as a path string, or None."""
        if value is None:
            return None
        if isinstance(value, os.PathLike):
            value = os.fspath(value)
        if not isinstance(value, str) or not value:
            raise ReqibaValueError(
                f"{name}={value!r} is invalid: allowed None (the shipped file) or the path of a weights file"
            )
        return value


def setting(default: Any, rule: FieldRule) -> Any:
    """A dataclass field with its default and its rule (in the field's metadata, :data:`RULE_KEY`).

    :param default: the field's default (the paper's Tables I and II where they give it).
    :param rule: what the field accepts.
    """
    return dataclasses.field(default=default, metadata={RULE_KEY: rule})


def rule_of(field: dataclasses.Field[Any]) -> FieldRule:
    """The rule of a field declared with :func:`setting`."""
    rule: FieldRule = field.metadata[RULE_KEY]
    return rule
