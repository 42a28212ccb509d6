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

__all__ = [
    "MAX_MESSAGE_CHARS",
    "MAX_SHOWN_CHARS",
    "MAX_WORD_CHARS",
    "ReqibaError",
    "ReqibaExtraError",
    "ReqibaFileError",
    "ReqibaValueError",
    "cut",
    "one_line",
    "shorten",
]

#: Longest excerpt of a user's value shown in an error message (characters).
MAX_SHOWN_CHARS = 120
#: Longest message of a :class:`ReqibaError` (characters): a longer one keeps its start (the file or field)
#: and its end (what is allowed, the command that fixes it), the middle cut. Values echoed are cut first, to
#: :data:`MAX_SHOWN_CHARS` each (:func:`shorten`), so what a crafted input controls stays under 300 characters;
#: this cap bounds the rest (long paths, lists of allowed names).
MAX_MESSAGE_CHARS = 1000
#: Longest word of a message (characters): a longer one (a value echoed whole) is cut by :func:`one_line`.
MAX_WORD_CHARS = 200
#: Characters of a cut message kept at its end.
_TAIL_CHARS = 300


class ReqibaError(Exception):
    """Base class of the errors a user's input can cause (never raised itself).

    The message is made one line (whitespace runs become one space, control characters escaped) and
    cut to :data:`MAX_MESSAGE_CHARS` (:func:`one_line`): the one place every error message is bounded.
    """

    def __init__(self, *args: object) -> None:
        if args and isinstance(args[0], str):
            args = (one_line(args[0]), *args[1:])
        super().__init__(*args)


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


def cut(text: str, limit: int = MAX_SHOWN_CHARS) -> str:
    """``text`` (a message part, e.g. a library's error message) on one line, cut to ``limit`` characters.

    :param text: any text.
    :param limit: most characters kept.
    """
    flat = " ".join(str(text).split())
    return flat if len(flat) <= limit else f"{flat[:limit]}... ({len(flat)} characters)"


def one_line(message: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``message`` on one printable line of at most ``limit`` characters: whitespace runs become one
    space, other control characters (terminal escapes) are escaped, every word longer than
    :data:`MAX_WORD_CHARS` (a value echoed whole, a crafted path) keeps its first 100 and last 30
    characters, and a longer message keeps its start and its last :data:`_TAIL_CHARS` characters
    around `` ... ``.

    :param message: an error message.
    :param limit: most characters.
    """
    words = message.split()
    if any(len(w) > MAX_WORD_CHARS for w in words):
        words = [w if len(w) <= MAX_WORD_CHARS else f"{w[:100]}...({len(w)} characters)...{w[-30:]}" for w in words]
    flat = " ".join(words)
    if not flat.isprintable():
        flat = "".join(c if c.isprintable() else repr(c)[1:-1] for c in flat)
    if len(flat) <= limit:
        return flat
    head = limit - _TAIL_CHARS - 5
    return f"{flat[:head]} ... {flat[-_TAIL_CHARS:]}"
