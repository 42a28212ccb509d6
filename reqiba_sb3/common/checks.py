"""Checks of the values a user gives: numbers in a range and integer arguments.

The one place for the type and range checks of the config fields (:mod:`reqiba_sb3.config`), the
hyperparameters (:mod:`reqiba_sb3.algorithms.hyperparams`) and the integer arguments of the Python
API (seeds, counts, sizes). Each refusal is a :class:`~reqiba_sb3.common.errors.ReqibaValueError` naming
the field, the value and what is allowed.

This module imports nothing from the package but :mod:`reqiba_sb3.common.errors`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from reqiba_sb3.common.errors import ReqibaValueError, shorten

__all__ = ["check_int", "check_number", "range_text", "show_number"]

#: Integers with at least this many digits are shown in messages as ``1.00e+400``.
_HUGE_INT = 10**16


def range_text(low: float, high: float, low_inclusive: bool = True, high_inclusive: bool = True) -> str:
    """An interval as text: ``[0, 1]``, ``(0, 90]``, ``[1, inf)`` (an infinite end is never inclusive).

    :param low: lower end.
    :param high: upper end.
    :param low_inclusive: whether ``low`` is allowed.
    :param high_inclusive: whether ``high`` is allowed.
    """
    left = "[" if low_inclusive and math.isfinite(low) else "("
    right = "]" if high_inclusive and math.isfinite(high) else ")"
    return f"{left}{low:g}, {high:g}{right}"


def show_number(value: Any) -> str:
    """A value for a message: integers of 17 digits or more as ``1.00e+400``, floats of magnitude
    >= 1e6 or below 1e-3 with 4 significant digits (``1e+300``), other values as their ``repr`` (cut
    by :func:`~reqiba_sb3.common.errors.shorten` when long)."""
    if isinstance(value, int | np.integer) and not isinstance(value, bool) and abs(int(value)) >= _HUGE_INT:
        digits = str(abs(int(value)))
        return f"{'-' if value < 0 else ''}{digits[0]}.{digits[1:3]}e+{len(digits) - 1}"
    if isinstance(value, float | np.floating) and value != 0 and not 1e-3 <= abs(float(value)) < 1e6:
        return f"{float(value):.4g}"
    return shorten(value)


def check_number(
    name: str,
    value: Any,
    kind: str = "float",
    low: float = -math.inf,
    high: float = math.inf,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
) -> int | float:
    """``value`` as an ``int`` (``kind="int"``) or a ``float``, if it is a real number in the range.

    Integral floats are accepted as integers (YAML and JSON may give ``20.0``); booleans, NaN,
    strings and other types are refused. Python compares ints and floats exactly, so a huge int
    (``10**400``) is range-checked without overflow; a float outside the range, infinities
    included, is refused by the range (an infinite end is never inclusive).

    :param name: the field, for the message (e.g. ``"uav_height_m"``).
    :param value: the value given.
    :param kind: ``"int"`` or ``"float"``.
    :param low: lower end of the allowed range.
    :param high: upper end of the allowed range.
    :param low_inclusive: whether ``low`` is allowed.
    :param high_inclusive: whether ``high`` is allowed.
    :raises ReqibaValueError: ``<name>=<value> is invalid: expected <an integer|a number> in <range>``
        for a value of the wrong type, ``... is out of range: allowed <range>`` for one outside it.
    """
    allowed = range_text(low, high, low_inclusive, high_inclusive)
    what = "an integer" if kind == "int" else "a number"
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ReqibaValueError(f"{name}={shorten(value)} is invalid: expected {what} in {allowed}")
    if isinstance(value, float | np.floating):
        if math.isnan(value):
            raise ReqibaValueError(f"{name}={value!r} is invalid: NaN is not allowed, expected {what} in {allowed}")
        if kind == "int" and math.isfinite(value) and not float(value).is_integer():
            raise ReqibaValueError(f"{name}={value!r} is invalid: expected an integer in {allowed}")
    shown = show_number(value)
    ok_low = value >= low if low_inclusive and math.isfinite(low) else value > low
    ok_high = value <= high if high_inclusive and math.isfinite(high) else value < high
    if not (ok_low and ok_high):
        raise ReqibaValueError(f"{name}={shown} is out of range: allowed {allowed}")
    if kind == "int":
        return int(value)
    try:
        return float(value)
    except OverflowError:
        raise ReqibaValueError(f"{name}={shown} is out of range: too large for a float64 (allowed {allowed})") from None


def check_int(
    name: str,
    value: Any,
    low: int | None = 0,
    high: int | None = None,
    *,
    allow_none: bool = False,
    note: str = "",
) -> Any:
    """``value`` as an ``int`` if it is an integer (Python or NumPy, not a bool, not a float) in
    ``low..high``; ``None`` passes when ``allow_none``.

    For the integer arguments of the Python API (seeds, counts, sizes), which are never floats.

    :param name: the argument, for the message (e.g. ``"seed"``).
    :param value: the value given.
    :param low: smallest value allowed (None: no lower end).
    :param high: largest value allowed (None: no upper end).
    :param allow_none: whether None is allowed (it is returned as is).
    :param note: text appended to the allowed values in the message, e.g. ``"(episodes)"``.
    :raises ReqibaValueError: ``<name>=<value> is invalid: allowed an integer >= <low>`` (or
        ``in <low>..<high>``, ``<= <high>``, preceded by ``None or`` when ``allow_none``).
    """
    if value is None and allow_none:
        return None
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool)
    if ok and low is not None:
        ok = value >= low
    if ok and high is not None:
        ok = value <= high
    if not ok:
        if low is not None and high is not None:
            allowed = f"an integer in {low}..{high}"
        elif low is not None:
            allowed = f"an integer >= {low}"
        else:
            allowed = "an integer" if high is None else f"an integer <= {high}"
        allowed = f"None or {allowed}" if allow_none else allowed
        raise ReqibaValueError(f"{name}={show_number(value)} is invalid: allowed {allowed}{' ' + note if note else ''}")
    return int(value)


#: Largest seed (NumPy's legacy seeding, which SB3's ``set_random_seed`` uses, takes seeds below 2**32).
MAX_SEED = 2**32 - 1


def check_seed(name: str, value: Any, count: int = 1) -> int:
    """``value`` as an ``int`` if it is a seed such that the ``count`` seeds ``value .. value + count - 1``
    (e.g. one per env or per episode) are all in ``0..MAX_SEED``.

    :param name: the argument, for the message.
    :param value: the first seed.
    :param count: how many consecutive seeds are used (>= 1).
    :raises ReqibaValueError: naming the argument, the value and the allowed range.
    """
    count = max(int(count), 1)
    note = "(NumPy seeds are below 2**32)" if count == 1 else f"(the {count} seeds from it must be below 2**32)"
    return int(check_int(name, value, 0, MAX_SEED - count + 1, note=note))
