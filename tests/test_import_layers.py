"""The package's imports run one way: no module imports itself through others (lazy and type-only imports
included), and no package imports one of a higher tier (:data:`TIERS`, CONTRIBUTING.md's Layout).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "reqiba_sb3"


def module_names() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


#: The package's tiers, bottom up: a package imports only packages of lower tiers (and its own modules).
#: ``(root)`` is ``reqiba_sb3/__init__.py``, the facade that names the public API.
TIERS: tuple[tuple[str, ...], ...] = (
    ("common",),
    ("config",),
    ("ipnn",),
    ("envs", "registration"),
    ("policies", "analysis"),
    ("algorithms", "baselines"),
    ("model_files",),
    ("callbacks",),
    ("evaluation", "training"),
    ("experiments", "fleet"),
    ("cli", "zoo", "(root)"),
)


def _all_imports(tree: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement, those under ``if TYPE_CHECKING:`` included."""
    return [node for node in ast.walk(tree) if isinstance(node, ast.Import | ast.ImportFrom)]


def _runtime_imports(tree: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement that can run, at module level or inside functions (lazy imports), but
    not those under ``if TYPE_CHECKING:``."""
    found: list[ast.Import | ast.ImportFrom] = []

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                for other in child.orelse:
                    visit(other)
                continue
            if isinstance(child, ast.Import | ast.ImportFrom):
                found.append(child)
            visit(child)

    visit(tree)
    return found


def import_graph(type_only: bool = False) -> dict[str, set[str]]:
    """Module -> the package modules importing it runs (a module's own parent packages left out:
    they are initialised before it); with ``type_only``, also those it imports for type checking."""
    modules = module_names()

    def targets(name: str) -> set[str]:
        parts = name.split(".")
        return {".".join(parts[:i]) for i in range(1, len(parts) + 1)} & set(modules)

    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        edges: set[str] = set()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in _all_imports(tree) if type_only else _runtime_imports(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    edges |= targets(alias.name)
            elif node.module and node.level == 0:
                edges |= targets(node.module)
                edges |= {f"{node.module}.{a.name}" for a in node.names} & set(modules)
        own = name.split(".")
        graph[name] = edges - {".".join(own[:i]) for i in range(1, len(own) + 1)}
    return graph


def reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen: set[str] = set()
    todo = [start]
    while todo:
        for nxt in graph[todo.pop()] - seen:
            seen.add(nxt)
            todo.append(nxt)
    return seen


@pytest.mark.parametrize("type_only", [False, True], ids=["runtime", "type-only included"])
def test_no_module_imports_itself_through_others(type_only: bool) -> None:
    graph = import_graph(type_only)
    circles = sorted(name for name in graph if name in reachable(graph, name))
    assert circles == [], f"modules on an import circle: {circles}"


def _package(module: str) -> str:
    parts = module.split(".")
    return "(root)" if len(parts) == 1 else parts[1]


def test_every_package_has_a_tier() -> None:
    tiers = {name for tier in TIERS for name in tier}
    missing = sorted({_package(m) for m in module_names()} - tiers)
    assert missing == [], f"packages without a tier in TIERS: {missing}"


def test_no_package_imports_a_higher_or_equal_tier() -> None:
    tier = {name: i for i, names in enumerate(TIERS) for name in names}
    wrong = sorted(
        f"{module} -> {target}"
        for module, targets in import_graph(type_only=True).items()
        for target in targets
        if _package(module) != _package(target) and tier[_package(target)] >= tier[_package(module)]
    )
    assert wrong == [], "imports that run up (or across) the tiers:\n" + "\n".join(wrong)


@pytest.mark.parametrize(
    ("module", "forbidden"),
    [
        ("reqiba_sb3.config", ("reqiba_sb3.ipnn", "reqiba_sb3.envs")),
        ("reqiba_sb3.ipnn.inference", ("reqiba_sb3.envs", "reqiba_sb3.policies")),
        ("reqiba_sb3.envs", ("reqiba_sb3.policies", "reqiba_sb3.evaluation", "reqiba_sb3.baselines")),
    ],
)
def test_the_layers_import_nothing_above_them(module: str, forbidden: tuple[str, ...]) -> None:
    above = sorted(m for m in reachable(import_graph(), module) if m.startswith(forbidden))
    assert above == [], f"{module} imports {above}"


def test_importing_the_config_in_a_fresh_interpreter_loads_no_ipnn_and_no_env() -> None:
    code = (
        "import sys\n"
        "import reqiba_sb3.config\n"
        "assert not [m for m in sys.modules if m.startswith(('reqiba_sb3.ipnn', 'reqiba_sb3.envs'))], sys.modules\n"
        "import reqiba_sb3.ipnn.inference\n"
        "assert not [m for m in sys.modules if m.startswith('reqiba_sb3.envs')], sorted(sys.modules)\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False, cwd=ROOT)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
