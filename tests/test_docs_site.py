"""The generated parts of the documentation site: the ReqibaConfig table and the docstring rewriting."""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import math
import pkgutil
import re
import sys
from pathlib import Path
from types import ModuleType

import pytest

import reqiba_sb3
from reqiba_sb3 import ReqibaConfig

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "_hooks"))
from config_table import config_rows, config_table_markdown, param_docs

HOOKS = Path(__file__).resolve().parents[1] / "docs" / "_hooks"

_INTERVAL = re.compile(r"^an? (?:number|integer) in ([\[(])(\S+), (\S+)([\])])$")


def test_the_table_has_one_row_per_field_in_order_with_its_default() -> None:
    rows = config_rows()
    fields = dataclasses.fields(ReqibaConfig)
    assert [r[0] for r in rows] == [f.name for f in fields]
    defaults = ReqibaConfig().to_dict()
    for (name, type_text, default, _, meaning), field in zip(rows, fields, strict=True):
        shown = f"{defaults[name]:g}" if isinstance(defaults[name], float) else repr(defaults[name])
        assert default == shown, name
        assert meaning and type_text.startswith(("float", "int", "bool", "str")), name
        assert field.type == type_text or type_text == f"str ({field.type})", name
    table = config_table_markdown().splitlines()
    assert len(table) == 2 + len(fields) and table[0].startswith("| field | type | default | allowed |")
    assert any("`ipnn_weights` | str \\| None |" in line for line in table)  # the union's bar escaped
    assert any("`candidate_rule` | str (CandidateRule) | `'paper'` |" in line for line in table)


def test_the_documented_ranges_are_what_the_config_accepts() -> None:
    """Each numeric field's documented interval: a value on an open finite bound, or just past a closed one,
    is refused naming the field (the other fields at their defaults)."""
    checked = 0
    for name, _, _, allowed, _ in config_rows():
        match = _INTERVAL.match(allowed)
        if not match:
            continue
        left, low, high, right = match.groups()
        is_int = allowed.startswith("an integer")
        for bound, closed, side in ((float(low), left == "[", -1), (float(high), right == "]", +1)):
            if math.isinf(bound):
                continue
            eps = 1 if is_int else 1e-9 * max(1.0, abs(bound))
            outside = bound + side * (eps if closed else 0)
            with pytest.raises(ValueError, match=rf"^{name}="):
                ReqibaConfig(**{name: int(outside) if is_int else outside})
            checked += 1
    assert checked >= 10


def test_choices_are_listed_and_each_is_accepted() -> None:
    rows = {r[0]: r[3] for r in config_rows()}
    assert rows["fixed_heading"] == "True or False"
    for name in ("initial_association", "candidate_rule"):
        choices = re.findall(r"'(\w+)'", rows[name])
        assert choices
        for choice in choices:
            needs = {"lookahead_steps": 8} if (name, choice) == ("candidate_rule", "lookahead") else {}
            assert getattr(ReqibaConfig(**{name: choice}, **needs), name) == choice


def test_param_docs_joins_continuation_lines() -> None:
    doc = "Intro.\n\n:param a: first\n    line two.\n:param b: only.\n:return: nothing.\n"
    assert param_docs(doc) == {"a": "first line two.", "b": "only."}


# ------------------------------------------------------------------------------ the reST -> Markdown rewriting
griffe = pytest.importorskip("griffe")  # the docs extra
from rst_docstrings import literal_blocks, roles_to_autorefs, simple_tables  # noqa: E402


def test_simple_tables_become_markdown_tables_with_continuation_rows_joined() -> None:
    text = (
        "Intro.\n\n"
        "======  ========  =====\n"
        "key     shape     meaning\n"
        "======  ========  =====\n"
        "``a``   (1,)      first\n"
        "                  and more\n"
        "b       (2, 3)    x | y\n"
        "======  ========  =====\n\n"
        "After."
    )
    assert simple_tables(text).split("\n") == [
        "Intro.",
        "",
        "| key | shape | meaning |",
        "|---|---|---|",
        "| ``a`` | (1,) | first and more |",
        "| b | (2, 3) | x \\| y |",
        "",
        "After.",
    ]


def test_literal_blocks_become_fenced_code() -> None:
    text = "Run it::\n\n    reqiba sweep height\n      --preset fast\n\nThen::\n\nno block here."
    assert literal_blocks(text).split("\n") == [
        "Run it:",
        "",
        "```text",
        "reqiba sweep height",
        "  --preset fast",
        "```",
        "",
        "",
        "Then::",
        "",
        "no block here.",
    ]


def test_roles_become_optional_cross_references() -> None:
    resolved = {"Episode": "reqiba_sb3.baselines.base.Episode"}
    text = roles_to_autorefs(
        "See :class:`Episode` and :func:`~reqiba_sb3.config.variants.learned_label`.", lambda t: resolved.get(t, t)
    )
    assert text == (
        'See <autoref identifier="reqiba_sb3.baselines.base.Episode" optional><code>Episode</code></autoref> and '
        '<autoref identifier="reqiba_sb3.config.variants.learned_label" optional><code>learned_label</code></autoref>.'
    )


def _headline_rows(path: Path) -> list[str]:
    """The table rows between ``<!-- headline-table`` and ``<!-- /headline-table -->`` of a page."""
    text = path.read_text(encoding="utf-8")
    match = re.search(r"<!-- headline-table[^>]*-->\n(.*?)<!-- /headline-table -->", text, re.S)
    assert match, f"{path}: no headline table"
    return [line for line in match.group(1).splitlines() if line.startswith("|")]


def test_the_home_page_shows_the_readme_headline_table() -> None:
    root = Path(__file__).resolve().parents[1]
    readme = _headline_rows(root / "README.md")
    assert len(readme) >= 6 and readme == _headline_rows(root / "docs" / "index.md")
    assert (root / "README.md").read_text(encoding="utf-8").count("\n") <= 200  # a five-minute README


def _site_hooks() -> ModuleType:
    """docs/_hooks/site.py, imported under another name (``site`` is the standard library's)."""
    pytest.importorskip("mkdocs")
    spec = importlib.util.spec_from_file_location("reqiba_docs_site_hooks", HOOKS / "site.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_module_is_on_an_api_page_or_left_out_with_a_reason() -> None:
    hooks = _site_hooks()
    modules = ["reqiba_sb3", *(info.name for info in pkgutil.walk_packages(reqiba_sb3.__path__, "reqiba_sb3."))]
    listed = {m for _, _, names, optional in hooks.API_PAGES for m in names if not optional or m in modules}
    assert not listed - set(modules), "API_PAGES names modules that do not exist"
    on_page = set(listed)
    for name in listed:  # a listed package's page shows what its __all__ re-exports
        package = importlib.import_module(name)
        if hasattr(package, "__path__"):
            on_page |= {getattr(getattr(package, n), "__module__", name) for n in getattr(package, "__all__", ())}

    def left_out(module: str) -> bool:  # "pkg." stands for pkg and every module under it
        return any(module in (k, k.rstrip(".")) or (k.endswith(".") and module.startswith(k)) for k in hooks.NOT_IN_API)

    def gathers_names(module: str) -> bool:  # a package __init__ whose modules are on pages
        return any(shown.startswith(module + ".") for shown in on_page)

    missing = [m for m in modules if m not in on_page and not left_out(m) and not gathers_names(m)]
    assert not missing, f"on no API page (docs/_hooks/site.py: add to API_PAGES or NOT_IN_API): {missing}"
    for key, reason in hooks.NOT_IN_API.items():
        under = [m for m in modules if m in (key, key.rstrip(".")) or (key.endswith(".") and m.startswith(key))]
        assert reason and under, f"NOT_IN_API names {key}, which is no module"
        assert not any(m in on_page for m in under), f"{key} is on a page"


def test_the_contributing_layout_names_every_folder_and_module() -> None:
    """CONTRIBUTING.md's Layout block follows the tree: each package folder as ``name/``, each module by name."""
    root = Path(__file__).resolve().parents[1]
    section = (root / "CONTRIBUTING.md").read_text(encoding="utf-8").split("## Layout", 1)[1].split("\n## ", 1)[0]
    block = section.split("```text", 1)[1].split("```", 1)[0]
    package = root / "reqiba_sb3"
    missing = []
    for path in sorted(package.rglob("*.py")):
        if path.name == "__init__.py":
            if path.parent != package and f"{path.parent.name}/" not in block:
                missing.append(f"{path.parent.relative_to(root)}/")
        elif not re.search(rf"\b{re.escape(path.stem)}\b", block):
            missing.append(str(path.relative_to(root)))
    assert not missing, f"CONTRIBUTING.md's Layout does not name: {missing}"
