"""The look-ahead reads the world through a Protocol: no import circle in ``reqiba_sb3.envs``, type-only
imports included, and the Scenario has every member the look-ahead reads."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np

from reqiba_sb3.config import ReqibaConfig
from reqiba_sb3.envs import Scenario
from reqiba_sb3.envs.lookahead import LookaheadWorld, PointWorld

ENVS = Path(__file__).resolve().parents[1] / "reqiba_sb3" / "envs"


def envs_import_graph() -> dict[str, set[str]]:
    """Module of ``reqiba_sb3.envs`` -> the modules of ``reqiba_sb3.envs`` it imports anywhere in its file
    (module level, functions, and ``if TYPE_CHECKING:`` blocks alike)."""
    names = {p.stem for p in ENVS.glob("*.py") if p.stem != "__init__"}
    graph: dict[str, set[str]] = {}
    for name in names:
        edges: set[str] = set()
        for node in ast.walk(ast.parse((ENVS / f"{name}.py").read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module:
                if node.module.startswith("reqiba_sb3.envs."):
                    edges.add(node.module.split(".")[2])
                elif node.module == "reqiba_sb3.envs":
                    edges |= {alias.name for alias in node.names} & names
            elif isinstance(node, ast.Import):
                edges |= {a.name.split(".")[2] for a in node.names if a.name.startswith("reqiba_sb3.envs.")}
        graph[name] = edges - {name}
    return graph


def test_no_import_circle_in_envs_type_only_imports_included() -> None:
    graph = envs_import_graph()
    assert "scenario" not in graph["lookahead"]

    def reaches(start: str) -> set[str]:
        seen: set[str] = set()
        todo = [start]
        while todo:
            for nxt in graph.get(todo.pop(), set()) - seen:
                seen.add(nxt)
                todo.append(nxt)
        return seen

    circles = sorted(name for name in graph if name in reaches(name))
    assert circles == [], f"envs modules on an import circle: {circles}"


def protocol_members(protocol: type) -> set[str]:
    return {n for n in vars(protocol) if not n.startswith("_")}


def test_the_scenario_has_what_the_lookahead_reads() -> None:
    cfg = ReqibaConfig(episode_steps=10, area_m=3000.0, lookahead_steps=4, candidate_rule="lookahead")
    sc = Scenario.generate(cfg, np.random.default_rng(0))
    assert protocol_members(LookaheadWorld) == {
        "config", "trajectory", "headings", "n_steps", "n_bs", "predicted_sinr", "at_points"
    }  # fmt: skip
    for name in protocol_members(LookaheadWorld):
        assert hasattr(sc, name), name
    world = sc.at_points(sc.trajectory[:3] + 1.0)
    for name in protocol_members(PointWorld):
        assert np.shape(getattr(world, name)) == (3, sc.n_bs), name
