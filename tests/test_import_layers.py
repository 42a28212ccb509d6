"""The package's imports run one way: no module imports itself through others, lazy imports included.

The layers, bottom up: ``errors``, ``checks``, ``config_bounds``, ``config`` (a value object) <-
``ipnn.weights``, ``ipnn.inference`` (the IPNN file, torch-free) <- ``envs`` <- everything else
(``ipnn.dataset`` and ``ipnn.training`` simulate with the env's channel, so they sit above it).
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


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules importing it runs (a module's own parent packages left out:
    they are initialised before it)."""
    modules = module_names()

    def targets(name: str) -> set[str]:
        parts = name.split(".")
        return {".".join(parts[:i]) for i in range(1, len(parts) + 1)} & set(modules)

    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        edges: set[str] = set()
        for node in _runtime_imports(ast.parse(path.read_text(encoding="utf-8"))):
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


def test_no_module_imports_itself_through_others() -> None:
    graph = import_graph()
    circles = sorted(name for name in graph if name in reachable(graph, name))
    assert circles == [], f"modules on an import circle: {circles}"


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
