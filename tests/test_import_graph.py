"""The bake's scene modules import each other without a circle: the manifest reads the imported scene
(bake/scene_import.py), the format readers know only bake/scene_records.py, never the manifest.

Every import statement counts, at module level or inside a function (a lazy import is still a
dependency); the graph is read from the source with ``ast``, nothing is imported.
"""

from __future__ import annotations

import ast
from pathlib import Path

BAKE = Path(__file__).resolve().parents[1] / "bake"
#: The format readers: none may import the manifest.
FORMAT_READERS = ("gltf", "obj_mtl")


def _graph() -> dict[str, set[str]]:
    graph = {}
    for path in BAKE.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("bake."):
                deps.add(node.module.split(".")[1])
            elif isinstance(node, ast.ImportFrom) and node.module == "bake":
                deps.update(alias.name for alias in node.names)
            elif isinstance(node, ast.Import):
                deps.update(alias.name.split(".")[1] for alias in node.names if alias.name.startswith("bake."))
        graph[path.stem] = deps
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` as a list of modules (first = last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        stack.append(module)
        for dep in sorted(graph.get(module, ())):
            if dep not in graph:
                continue
            if state.get(dep) == 1:
                return stack[stack.index(dep):] + [dep]
            if dep not in state:
                found = visit(dep)
                if found:
                    return found
        stack.pop()
        state[module] = 2
        return None

    for module in sorted(graph):
        if module not in state:
            found = visit(module)
            if found:
                return found
    return None


def test_the_cycle_finder_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_the_bake_modules_import_each_other_without_a_circle():
    graph = _graph()
    assert {"manifest", "scene_import", "scene_records", *FORMAT_READERS} <= set(graph)
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))
    for reader in FORMAT_READERS:
        assert "manifest" not in graph[reader] and "scene_import" not in graph[reader], reader
    assert graph["scene_records"] & {"manifest", "scene_import", *FORMAT_READERS} == set()
