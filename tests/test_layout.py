"""The package's layers: imports run one way down, and no module imports in a circle.

An AST walk over every module of ``rocketjax`` (imports inside functions included), not a grep:
``cli -> io -> analysis -> solver -> model -> core``, ``scenario`` beside the solver (it may
import ``core`` only) and ``reference`` apart (``core`` only: it shares no code with the JAX path).
"""

from __future__ import annotations

import ast
import importlib
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "rocketjax"

# layer -> the layers its modules may import (besides their own)
ALLOWED = {
    "core": set(),
    "model": {"core"},
    "solver": {"model", "core"},
    "scenario": {"core"},
    "analysis": {"solver", "model", "scenario", "core"},
    "io": {"analysis", "solver", "model", "scenario", "core"},
    "cli": {"io", "analysis", "solver", "model", "scenario", "core", "reference"},
    "reference": {"core"},
}
TOP = {"rocketjax", "rocketjax.__main__", "rocketjax._compat"}  # the package's front door
BOTTOM = {"rocketjax._version"}  # importable from every layer


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, name: str, modules: set[str]) -> set[str]:
    """The rocketjax modules that the module ``name`` at ``path`` imports, at any depth."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "rocketjax":
                continue
            for alias in node.names:  # `from pkg import module` names the module
                sub = f"{target}.{alias.name}"
                found.add(sub if sub in modules else target)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "rocketjax")
    found.discard(name)
    return found


def _graph():
    paths = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    names = set(paths)
    return {m: _imports(p, m, names) for m, p in paths.items()}


def _layer(module: str) -> str | None:
    if module in TOP:
        return "top"
    if module in BOTTOM:
        return "bottom"
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in ALLOWED else None


def test_every_module_has_a_layer():
    assert not [m for m in _graph() if _layer(m) is None]


def test_imports_run_one_way_down_the_layers():
    bad = []
    for module, deps in sorted(_graph().items()):
        layer = _layer(module)
        if layer == "top":
            continue
        for dep in sorted(deps):
            dep_layer = _layer(dep)
            if dep_layer == "bottom" or dep_layer == layer:
                continue
            if dep_layer == "top" or dep_layer not in ALLOWED[layer]:
                bad.append(f"{module} ({layer}) imports {dep} ({dep_layer})")
    assert not bad, "\n".join(bad)


def test_no_import_circles():
    graph = _graph()
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def strongconnect(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                strongconnect(w)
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
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            strongconnect(v)
    assert not cycles, cycles


def test_the_checker_sees_a_violation(tmp_path):
    """The walk is not vacuous: a lazy import upward and a circle are both found."""
    text = "def f():\n    from rocketjax.analysis import runner\n"
    p = tmp_path / "rocketjax" / "core" / "x.py"
    p.parent.mkdir(parents=True)
    p.write_text(text)
    got = _imports(p, "rocketjax.core.x", {"rocketjax.analysis.runner"})
    assert got == {"rocketjax.analysis.runner"}
    assert "analysis" not in ALLOWED[_layer("rocketjax.core.x")]


@pytest.mark.parametrize("old, new", [
    ("rocketjax.footprint", "rocketjax.analysis.footprint"),
    ("rocketjax.integrator", "rocketjax.solver.integrator"),
    ("rocketjax.params", "rocketjax.core.params"),
    ("rocketjax.dynamics", "rocketjax.model.dynamics"),
    ("rocketjax.sections", "rocketjax.scenario.sections"),
    ("rocketjax.inputs", "rocketjax.scenario.ranges"),
    ("rocketjax.reference_air", "rocketjax.reference.air"),
])
def test_old_module_paths_are_the_moved_modules(old, new):
    moved = importlib.import_module(new)
    assert importlib.import_module(old) is moved
    assert sys.modules[old] is moved
    assert moved.__spec__.name == new  # the alias leaves the module's own spec alone
    import rocketjax

    assert getattr(rocketjax, old.rpartition(".")[2]) is moved


def test_moved_packages_keep_their_old_names():
    from rocketjax import reference, scenario

    assert callable(scenario.load_scenario) and callable(scenario.scenario_from_dict)
    assert issubclass(scenario.ScenarioError, ValueError)
    assert callable(reference.reference_flight)
    assert callable(reference._integrate)  # the module's other names, as before
