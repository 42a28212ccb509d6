"""Compare a documented output with the output of a real run (tests/test_docs_examples.py).

The rule (also in docs/contributing_docs.md):

- Lines are compared one by one, trailing spaces and leading/trailing blank lines ignored; a run of spaces
  matches any run of spaces (a table column widens with its numbers), and a run of three or more dashes any
  run of dashes (a Markdown table's rule line).
- A number matches when the run's number, rounded to the decimals the page prints, equals the page's: the
  page's precision is the comparison's (``0.656`` matches 0.6557; ``853.4`` does not match 853.2).
- A field that differs from run to run (a timing, a path with a date) is named by the output block's
  ``varies`` directive: a regular expression; what it matches on the page matches whatever it matches in
  the run (``varies '[\\d.]+ s'``).
- A line that is exactly ``...`` matches any number of lines (left out on the page, as in doctest).
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Sequence

NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.]*\w)")
_NUMBER_GROUP = r"([-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)"
ELLIPSIS = "..."


def _normalised(text: str) -> list[str]:
    lines = [line.rstrip() for line in text.replace("\r\n", "\n").split("\n")]
    while lines and not lines[0]:
        lines.pop(0)
    while lines and not lines[-1]:
        lines.pop()
    return lines


def _literal(text: str) -> str:
    """Regex of documented literal text: runs of spaces and of dashes flexible."""
    out = []
    for part in re.split(r"( +|-{3,})", text):
        if not part:
            continue
        if part.startswith(" "):
            out.append(" *")
        elif part.startswith("---"):
            out.append("-{3,}")
        else:
            out.append(re.escape(part))
    return "".join(out)


def _line_pattern(line: str, varies: Sequence[str]) -> tuple[re.Pattern[str], list[str]]:
    """A regex of one documented line and the documented numbers it captures, in order."""
    spans: list[tuple[int, int, str]] = []  # (start, end, regex) of the varying fields
    for pattern in varies:
        for m in re.finditer(pattern, line):
            if m.end() > m.start() and not any(s < m.end() and m.start() < e for s, e, _ in spans):
                spans.append((m.start(), m.end(), f"(?:{pattern})"))
    spans.sort()
    regex, numbers, pos = [], [], 0
    for start, end, field in [*spans, (len(line), len(line), "")]:
        text = line[pos:start]
        at = 0
        for m in NUMBER.finditer(text):
            regex.append(_literal(text[at : m.start()]))
            regex.append(_NUMBER_GROUP)
            numbers.append(m.group())
            at = m.end()
        regex.append(_literal(text[at:]))
        regex.append(field)
        pos = end
    return re.compile("".join(regex)), numbers


def _decimals(number: str) -> int:
    mantissa = re.split("[eE]", number)[0]
    return len(mantissa.split(".")[1]) if "." in mantissa else 0


def _numbers_match(documented: str, actual: str) -> bool:
    if documented == actual:
        return True
    try:
        doc, got = float(documented), float(actual)
    except ValueError:
        return False
    if re.search("[eE]", documented):
        exp = int(re.split("[eE]", documented)[1])
        return round(got / 10.0**exp, _decimals(documented)) == round(doc / 10.0**exp, _decimals(documented))
    return round(got, _decimals(documented)) == round(doc, _decimals(documented))


def _line_matches(line: str, actual: str, varies: Sequence[str]) -> bool:
    pattern, numbers = _line_pattern(line, varies)
    m = pattern.fullmatch(actual)
    return m is not None and all(_numbers_match(d, a) for d, a in zip(numbers, m.groups(), strict=True))


def _match(doc: list[str], got: list[str], varies: Sequence[str]) -> bool:
    """Whether the documented lines match the run's, ``...`` lines matching any number of lines."""
    if not doc:
        return not got
    if doc[0] == ELLIPSIS:
        return any(_match(doc[1:], got[i:], varies) for i in range(len(got) + 1))
    return bool(got) and _line_matches(doc[0], got[0], varies) and _match(doc[1:], got[1:], varies)


def output_mismatch(documented: str, actual: str, varies: Sequence[str] = ()) -> str | None:
    """None if the run's output matches the documented one (the rule above), else a unified diff (page -> run).

    :param documented: the output the page shows.
    :param actual: the output of the run.
    :param varies: regular expressions of the fields that differ from run to run.
    """
    doc, got = _normalised(documented), _normalised(actual)
    if _match(doc, got, varies):
        return None
    diff = difflib.unified_diff(doc, got, "documented", "this run", lineterm="", n=2)
    return "\n".join(diff)
