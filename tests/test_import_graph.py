"""No library module imports, directly or through others, a module that imports it back.

A static check over every ``import`` in ``boots_trl/`` and ``envs/`` (installed as
``boots_trl.envs``), function-level (lazy) imports included: a lazy import hides a cycle
from the interpreter, not from the reader. ``from package import name`` inside that package
counts as importing the package's ``__init__`` (the pattern that made ``planners/__init__``
and ``planners/boots`` a cycle); from outside, a submodule ``name`` is the module itself. A
package's lazy exports (``_EXPORTS = {"name": "submodule"}``) count as imports of those
submodules.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAZY_TABLES = ("_EXPORTS", "_LAZY")  # the tables a package's __init__ hands to lazy_exports


def _module_files() -> dict[str, Path]:
    files = {}
    for top, prefix in (("boots_trl", ("boots_trl",)), ("envs", ("boots_trl", "envs"))):
        for path in (ROOT / top).rglob("*.py"):
            parts = (*prefix, *path.relative_to(ROOT / top).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            files[".".join(parts)] = path
    return files


def _import_graph() -> dict[str, set[str]]:
    files = _module_files()
    packages = {name for name, path in files.items() if path.name == "__init__.py"}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        package = name if name in packages else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                edges.update(alias.name for alias in node.names if alias.name in files)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*anchor, *([base] if base else [])])
                if base not in files:
                    continue
                inside = base in packages and name.startswith(base + ".")
                for alias in node.names:
                    target = f"{base}.{alias.name}"
                    edges.add(target if target in files and not inside else base)
            elif isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id in LAZY_TABLES for t in node.targets
            ):  # a package's lazy exports (boots_trl.lazy): name -> submodule, as strings
                for item in ast.walk(node.value):
                    if isinstance(item, ast.Constant) and f"{package}.{item.value}" in files:
                        edges.add(f"{package}.{item.value}")
        edges.discard(name)
        graph[name] = edges
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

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
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_checker_sees_the_cycles_it_should():
    graph = {"p": {"p.a"}, "p.a": {"p"}, "p.b": {"p.a"}}
    assert _cycles(graph) == [["p", "p.a"]]
    names = _import_graph()
    assert "boots_trl.planners.boots" in names["boots_trl.planners"]
    assert "boots_trl.models.base" in names["boots_trl.models.fixup"]


def test_library_has_no_import_cycle():
    assert _cycles(_import_graph()) == []


def test_layers_point_downward():
    """The building blocks (agents, models, planners, envs, piecewise) never import the
    trainer or the experiments, the trainer never imports the experiments, and the exact
    maths (piecewise) never imports the MDPs (envs) (lazy imports included)."""
    graph = _import_graph()
    lower = ("agents", "models", "planners", "envs", "piecewise")
    rules = {f"boots_trl.{p}": ("boots_trl.training", "boots_trl.experiments") for p in lower}
    rules["boots_trl.training"] = ("boots_trl.experiments",)
    # the exact maths sits below the MDPs built on it
    rules["boots_trl.piecewise"] += ("boots_trl.envs",)
    upward = [
        f"{module} -> {target}"
        for module, targets in graph.items()
        for layer, above in rules.items()
        if module == layer or module.startswith(layer + ".")
        for target in targets
        if any(target == a or target.startswith(a + ".") for a in above)
    ]
    assert upward == []
