"""Rules of the package's source that a linter does not check: each ``# type: ignore`` names its error code and
its reason, no ``noqa`` line re-exports names, and a module that imports inside a function says why once."""

from __future__ import annotations

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "reqiba_sb3"
IGNORE = re.compile(r"#\s*type:\s*ignore(\[[a-z-]+(?:,\s*[a-z-]+)*\])?(.*)$")
WHY_INNER = "Imported where used"


def ignores_without_reason(source: str) -> list[int]:
    """Lines of ``source`` with a ``# type: ignore`` that names no code, or has no reason: a comment after it on
    its line, or a comment line just above it or above the run of ``type: ignore`` lines it ends."""
    lines = source.splitlines()
    bad = []
    for i, line in enumerate(lines):
        found = IGNORE.search(line)
        if found is None:
            continue
        code, after = found.group(1), found.group(2).strip()
        j = i - 1
        while j >= 0 and IGNORE.search(lines[j]) and not lines[j].strip().startswith("#"):
            j -= 1
        above = lines[j].strip() if j >= 0 else ""
        if code is None or not (after.startswith("#") or above.startswith("#")):
            bad.append(i + 1)
    return bad


def inner_imports_without_reason(source: str) -> bool:
    """Whether ``source`` imports inside a function body without one comment naming why (``Imported where used``)."""
    tree = ast.parse(source)
    inner = [
        node
        for fn in ast.walk(tree)
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef)
        for node in ast.walk(fn)
        if isinstance(node, ast.Import | ast.ImportFrom)
    ]
    return bool(inner) and WHY_INNER not in source


def test_the_checkers_find_what_they_look_for() -> None:
    assert ignores_without_reason("x = 1  # type: ignore\n") == [1]
    assert ignores_without_reason("x = 1  # type: ignore[assignment]\n") == [1]
    assert ignores_without_reason("x = 1  # type: ignore[assignment]  # a str here\n") == []
    assert ignores_without_reason("# SB3 types it as float\nx = 1  # type: ignore[assignment]\n") == []
    assert ignores_without_reason("# why\nx = 1  # type: ignore[misc]\ny = 2  # type: ignore[misc]\n") == []
    assert ignores_without_reason("x = 0\ny = 2  # type: ignore[misc]\n") == [2]
    assert inner_imports_without_reason("def f():\n    import torch\n")
    assert not inner_imports_without_reason("def f():\n    # Imported where used: torch\n    import torch\n")
    assert not inner_imports_without_reason("import torch\n")


def test_every_type_ignore_names_its_code_and_reason() -> None:
    bad = [
        f"{path.relative_to(PACKAGE.parent)}:{line}"
        for path in sorted(PACKAGE.rglob("*.py"))
        for line in ignores_without_reason(path.read_text(encoding="utf-8"))
    ]
    assert not bad, f"# type: ignore without [code] or a reason: {bad}"


def test_no_noqa_re_exports() -> None:
    bad = [
        f"{path.relative_to(PACKAGE.parent)}:{n}"
        for path in sorted(PACKAGE.rglob("*.py"))
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if re.search(r"noqa:\s*F401", line)
    ]
    assert not bad, f"re-exports through noqa (import the names from their module instead): {bad}"


def test_a_module_importing_inside_functions_says_why() -> None:
    bad = [
        str(path.relative_to(PACKAGE.parent))
        for path in sorted(PACKAGE.rglob("*.py"))
        if inner_imports_without_reason(path.read_text(encoding="utf-8"))
    ]
    assert not bad, f"imports inside functions without a '{WHY_INNER}: <reason>' comment: {bad}"
