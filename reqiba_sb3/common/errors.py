"""The project's user-error classes: what a user's input can cause, as opposed to bugs.

The ``reqiba`` command line prints these as one line (exit status 2); every other exception is a
bug and keeps its traceback. Both classes are ``ValueError`` subclasses, so code that catches
``ValueError`` keeps working.

- :class:`ReqibaValueError`: a value the user gave is invalid (a config field, a flag, a
  hyperparameter, an argument of the Python API); the message names the field, the value and
  what is allowed.
- :class:`ReqibaFileError`: a file the user gave cannot be used (a model, IPNN weights, settings,
  a dataset, a sweep point file): missing pieces, damage, sizes over the limits, values of the
  wrong type; the message names the file and what is wrong.
- :class:`ReqibaExtraError`: a feature needs an optional extra that is not installed (``zoo``, ``ray``,
  ``docs``); the message names the feature, the extra and the ``pip install`` line. An ``ImportError``.

This module imports nothing from the package (every module may raise these).
"""

from __future__ import annotations

__all__ = ["ReqibaError", "ReqibaExtraError", "ReqibaFileError", "ReqibaValueError", "shorten"]

#: Longest excerpt of a user's value shown in an error message (characters).
MAX_SHOWN_CHARS = 200


class ReqibaError(Exception):
    """Base class of the errors a user's input can cause (never raised itself)."""


class ReqibaValueError(ReqibaError, ValueError):
    """An invalid value given by the user; the message names the field, the value and what is allowed."""


class ReqibaFileError(ReqibaError, ValueError):
    """A file given by the user cannot be used; the message names the file and what is wrong."""


class ReqibaExtraError(ReqibaError, ImportError):
    """A feature needs an optional extra that is not installed; the message names the extra."""


def shorten(value: object, limit: int = MAX_SHOWN_CHARS) -> str:
    """``repr(value)`` cut to ``limit`` characters (``...`` and the full length marked), for messages.

    :param value: any value (a crafted file may hold a huge one).
    :param limit: most characters kept.
    """
    try:
        text = repr(value)
    except Exception:  # a value whose repr fails still gets a message
        text = f"<{type(value).__name__}>"
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"
