"""The code's structure: no import circles, no private names taken across modules, no long
functions.

Every ``import`` counts: at module level, inside a function, and under ``TYPE_CHECKING`` (a
circle closed by a lazy import is still two modules that each need the other).
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

from tests.conftest import REPO

PACKAGES = {"sims": "hislo.sims", "envs": "hislo.envs", "agents": "hislo.agents"}


def _modules() -> dict[str, Path]:
    """Every module of the three packages by its dotted name."""
    out = {}
    for folder, package in PACKAGES.items():
        for path in sorted((REPO / folder).rglob("*.py")):
            parts = path.relative_to(REPO / folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join((package, *parts))] = path
    return out


def _imports(name: str, path: Path, modules: dict[str, Path]) -> list[tuple[str, list[str]]]:
    """``(module imported, names taken from it)`` for every import in one module."""
    is_package = path.name == "__init__.py"
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".")
                anchor = anchor if is_package else anchor[:-1]
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            names = [alias.name for alias in node.names]
            # `from package import module` imports the module itself.
            for n in names:
                if f"{base}.{n}" in modules:
                    found.append((f"{base}.{n}", []))
            found.append((base, [n for n in names if f"{base}.{n}" not in modules]))
    return [(m, names) for m, names in found if m in modules]


@functools.cache
def _graph() -> tuple[dict[str, set[str]], list[str]]:
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    private = []
    for name, path in modules.items():
        for target, names in _imports(name, path, modules):
            if target != name:
                graph[name].add(target)
            private += [f"{name} imports {n} from {target}" for n in names if n.startswith("_")]
    return graph, private


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_circles_inside_the_package() -> None:
    graph, _ = _graph()
    assert _cycles(graph) == []


def test_no_private_name_is_imported_across_modules() -> None:
    _, private = _graph()
    assert private == []


def test_the_checks_see_a_circle_and_a_private_import() -> None:
    """The checks can fail: a made-up graph with a cycle, and the real graph's edges."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    graph, _ = _graph()
    assert "hislo.sims.maintenance" in graph["hislo.envs.core"]  # edges are found
    assert "hislo.agents.dp.policies" in graph["hislo.agents.belief_observation"]


MAX_FUNCTION_LINES = 120
"""No function (or method) of the package, train.py, the benchmarks or the docs' scripts runs
longer: about 80 is the aim."""


def test_no_function_runs_over_the_limit() -> None:
    files = [*_modules().values(), REPO / "train.py"]
    files += sorted((REPO / "benchmarks").glob("*.py")) + sorted((REPO / "docs").glob("*.py"))
    long = []
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = (node.end_lineno or node.lineno) - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(REPO)}:{node.lineno} {node.name} ({lines})")
    assert long == []
