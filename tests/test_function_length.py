"""No function or method of the package is longer than :data:`MAX_LINES` lines (its ``def`` line to its last
line, docstring and comments included): a longer one is split into named helpers."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "reqiba_sb3"
MAX_LINES = 80


def long_functions(source: str, limit: int = MAX_LINES) -> list[tuple[str, int, int]]:
    """(name, first line, length in lines) of every function, method or nested function of ``source`` longer
    than ``limit`` lines."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            assert node.end_lineno is not None
            length = node.end_lineno - node.lineno + 1
            if length > limit:
                found.append((node.name, node.lineno, length))
    return found


SAMPLE = """\
def short():
    a = 1
    return a


class Box:
    def method(self):
        a = 1
        b = 2
        c = 3
        return a + b + c


async def outer():
    def inner():
        a = 1
        b = 2
        return a + b

    return inner()
"""


def test_the_counter_finds_long_functions_methods_and_nested_ones() -> None:
    assert long_functions(SAMPLE, limit=5) == [("outer", 14, 7)]
    assert sorted(long_functions(SAMPLE, limit=4)) == [("method", 7, 5), ("outer", 14, 7)]
    assert sorted(long_functions(SAMPLE, limit=3)) == [("inner", 15, 4), ("method", 7, 5), ("outer", 14, 7)]
    assert long_functions(SAMPLE, limit=7) == []


def test_no_function_of_the_package_is_longer_than_the_limit() -> None:
    too_long = [
        f"{path.relative_to(PACKAGE.parent)}:{line} {name} ({length} lines)"
        for path in sorted(PACKAGE.rglob("*.py"))
        for name, line, length in long_functions(path.read_text(encoding="utf-8"))
    ]
    assert not too_long, f"functions longer than {MAX_LINES} lines (split them into named helpers): {too_long}"
