"""Text from users (file names, labels) made safe for where it is written: one line of printable characters
in a terminal, a cell that a spreadsheet does not run in a CSV file, a cell that does not split a Markdown row.

A model file's name becomes a scheme label, which ``reqiba evaluate`` prints and writes into
``summary.csv`` and ``summary.md``. A name may hold terminal escapes (``\\x1b[2J``), bytes that are not
UTF-8 (lone surrogates once decoded by ``os.fsdecode``, which UTF-8 cannot encode), a formula prefix
(``=HYPERLINK(...)`` runs in a spreadsheet) or a ``|`` (a new Markdown column). These functions are
the one place such text is neutralised (the choices are ours). This module imports nothing from the package.
"""

from __future__ import annotations

import re

__all__ = ["csv_cell", "markdown_cell", "printable"]

#: First characters that make a spreadsheet read a cell as a formula (OWASP's list).
FORMULA_PREFIXES = ("=", "+", "-", "@", "\t", "\r")
_NUMBER = re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$|^[-+]?(?:inf|nan)$", re.I)


def printable(text: str) -> str:
    """``text`` with every character that is not printable escaped (``\\x1b``, ``\\n``, ``\\udcff`` for a
    byte that was not UTF-8), so it prints as one line and encodes as UTF-8.

    :param text: any text.
    """
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def csv_cell(text: str) -> str:
    """A CSV cell of ``text`` (:func:`printable`) that a spreadsheet shows as text: a leading ``'`` when it
    starts with a formula prefix and is not a number.

    :param text: any text.
    """
    out = printable(text)
    if len(out) > 1 and out.startswith(FORMULA_PREFIXES) and not _NUMBER.match(out):
        return "'" + out
    return out


def markdown_cell(text: str) -> str:
    """A Markdown table cell of ``text`` (:func:`printable`) whose ``|`` and ``\\`` are escaped, so it stays
    one cell.

    :param text: any text.
    """
    return printable(text).replace("\\", "\\\\").replace("|", "\\|")
