"""Griffe extension: the reStructuredText of our docstrings, rewritten to Markdown for mkdocstrings.

Our docstrings are Sphinx style (``:param:`` fields, parsed by mkdocstrings' ``docstring_style: sphinx``) and
use three more reStructuredText constructs, which Markdown would show as raw text:

- roles (``:class:`Episode```, ``:func:`~reqiba_sb3.config.variants.learned_label```) become optional
  cross-references: a link where the target is in the API reference, plain code otherwise (no warning);
  names are resolved in the scope of the object that holds the docstring;
- literal blocks (a paragraph ending in ``::`` followed by an indented block) become fenced code blocks;
- simple tables (``=====  =====`` borders) become Markdown tables;
- ``#:`` comments above a module or class attribute become its docstring (as Sphinx's autodoc reads them).

The source files are not changed; only what mkdocstrings renders.
"""

from __future__ import annotations

import functools
import html
import re
import textwrap
from collections.abc import Callable
from pathlib import Path

import griffe

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|data|mod|attr|obj|exc|const):`(~?)([\w.]+)(\(\))?`")
_BORDER = re.compile(r"^\s*=+(?: +=+)+\s*$")


class _Resolver:
    """Full paths of the names that docstrings mention, seen from the object that holds the docstring."""

    def __init__(self, pkg: griffe.Module) -> None:
        self.pkg = pkg
        self.by_name: dict[str, list[str]] = {}
        stack: list[griffe.Object] = [pkg]
        while stack:
            obj = stack.pop()
            self.by_name.setdefault(obj.name, []).append(obj.path)
            stack.extend(m for m in obj.members.values() if not m.is_alias)

    def canonical(self, path: str) -> str | None:
        """The path where ``path`` is defined (through re-exports), or None if the package has no such object."""
        if path == self.pkg.path:
            return path
        if not path.startswith(self.pkg.path + "."):
            return None
        try:
            found = self.pkg[path[len(self.pkg.path) + 1 :]]
            return found.final_target.path if found.is_alias else found.path
        except (KeyError, griffe.AliasResolutionError, griffe.CyclicAliasError):
            return None

    def __call__(self, obj: griffe.Object, target: str) -> str:
        """``target`` resolved in ``obj``'s scope, else the one object of the package with that name, else
        ``target`` itself (an optional reference that renders as plain code)."""
        first, _, rest = target.partition(".")
        try:
            scoped = obj.resolve(first)
            scoped = f"{scoped}.{rest}" if rest else scoped
        except (griffe.NameResolutionError, KeyError):
            scoped = target
        if found := self.canonical(scoped):
            return found
        same_name = self.by_name.get(target.rsplit(".", 1)[-1], [])
        return same_name[0] if len(same_name) == 1 else target


def roles_to_autorefs(text: str, resolve: Callable[[str], str]) -> str:
    """Sphinx roles in ``text`` as optional autorefs links (``resolve`` maps a target to its full path)."""

    def replace(match: re.Match[str]) -> str:
        short, target = match.group(1), match.group(2)
        title = target.rsplit(".", 1)[-1] if short else target
        identifier = html.escape(resolve(target), quote=True)
        return f'<autoref identifier="{identifier}" optional><code>{html.escape(title)}</code></autoref>'

    return _ROLE.sub(replace, text)


def comment_docstring(attr: griffe.Object) -> str | None:
    """The ``#:`` comment lines just above an attribute (Sphinx's doc comments), or None."""
    path, collection = attr.filepath, attr.lines_collection
    lines = collection[path] if isinstance(path, Path) and path in collection else None
    if not lines or attr.lineno is None:
        return None
    doc: list[str] = []
    i = attr.lineno - 2
    while i >= 0 and lines[i].strip().startswith("#:"):
        doc.insert(0, lines[i].strip()[2:].strip())
        i -= 1
    return "\n".join(doc) or None


def literal_blocks(text: str) -> str:
    """reStructuredText literal blocks (``para::`` + an indented block) as fenced code blocks."""
    lines = text.split("\n")
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.rstrip().endswith("::") or _BORDER.match(line):
            out.append(line)
            i += 1
            continue
        indent = len(line) - len(line.lstrip())
        j = i + 1
        while j < len(lines) and not lines[j].strip():
            j += 1
        end = j
        while end < len(lines) and (not lines[end].strip() or len(lines[end]) - len(lines[end].lstrip()) > indent):
            end += 1
        while end > j and not lines[end - 1].strip():
            end -= 1
        if end == j:  # no indented block follows: not a literal block
            out.append(line)
            i += 1
            continue
        head = line.rstrip()[:-2].rstrip()
        if head.strip():
            out.append(head + (":" if not line.rstrip()[:-2].endswith(" ") else ""))
        block = textwrap.dedent("\n".join(lines[j:end]))
        pad = " " * indent
        out += ["", f"{pad}```text", *(f"{pad}{b}" if b else "" for b in block.split("\n")), f"{pad}```", ""]
        i = end
    return "\n".join(out)


def _cells(line: str, starts: list[int]) -> list[str]:
    bounds = [*starts[1:], None]
    return [line[start:end].strip() for start, end in zip(starts, bounds, strict=True)]


def simple_tables(text: str) -> str:
    """reStructuredText simple tables as Markdown tables (continuation rows joined to their row)."""
    lines = text.split("\n")
    out: list[str] = []
    i = 0
    while i < len(lines):
        if not _BORDER.match(lines[i]):
            out.append(lines[i])
            i += 1
            continue
        border = lines[i]
        indent = border[: len(border) - len(border.lstrip())]
        starts = [m.start() for m in re.finditer(r"=+", border)]
        rows: list[list[str]] = []
        header_rows = 0
        j = i + 1
        while j < len(lines):
            if _BORDER.match(lines[j]):
                if j + 1 >= len(lines) or not lines[j + 1].strip():
                    break
                header_rows = len(rows)
            elif lines[j].strip():
                cells = _cells(lines[j], starts)
                if rows and not cells[0]:
                    rows[-1] = [f"{a} {b}".strip() for a, b in zip(rows[-1], cells, strict=True)]
                else:
                    rows.append(cells)
            j += 1
        header_rows = header_rows or 1
        header = [" ".join(col).strip() for col in zip(*rows[:header_rows], strict=True)]
        table = ["| " + " | ".join(header) + " |", "|" + "---|" * len(starts)]
        table += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows[header_rows:]]
        out += [indent + t for t in table]
        i = j + 1
    return "\n".join(out)


def markdown_docstring(text: str, resolve: Callable[[str], str]) -> str:
    """One docstring rewritten: tables, then literal blocks, then roles (not inside code blocks)."""
    text = literal_blocks(simple_tables(text))
    parts = re.split(r"(```text\n.*?\n\s*```)", text, flags=re.DOTALL)
    return "".join(p if p.startswith("```") else roles_to_autorefs(p, resolve) for p in parts)


class RstDocstrings(griffe.Extension):
    """Rewrite every docstring of a loaded package (see the module docstring)."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: object) -> None:
        resolver = _Resolver(pkg)
        stack: list[griffe.Object] = [pkg]
        while stack:
            obj = stack.pop()
            if obj.docstring is None and obj.is_attribute and (doc := comment_docstring(obj)):
                obj.docstring = griffe.Docstring(doc, lineno=obj.lineno, parent=obj)
            if obj.docstring is not None:
                obj.docstring.value = markdown_docstring(obj.docstring.value, functools.partial(resolver, obj))
            stack.extend(m for m in obj.members.values() if not m.is_alias)
