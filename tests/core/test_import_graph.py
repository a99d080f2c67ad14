"""The package's import graph, read from the sources (nothing is imported):
no module imports another that imports it back, directly or around a
circle (issue 11 found api <-> mesher and gui.taskpanel <-> gui.viewproviders),
and ``sizingwb.core`` imports nothing of the layers above it."""

import ast
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _modules():
    mods = {}
    for folder, _, files in os.walk(os.path.join(ROOT, "sizingwb")):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                name = os.path.relpath(path, ROOT)[:-3].replace(os.sep, ".")
                if name.endswith(".__init__"):
                    name = name[:-len(".__init__")]
                mods[name] = path
    return mods


def _graph(mods):
    """Module -> the package modules it imports (at any depth of its code)."""
    graph = {}
    for name, path in mods.items():
        package = name if path.endswith("__init__.py") else name.rsplit(".", 1)[0]
        with open(path) as f:
            tree = ast.parse(f.read())
        deps = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[:len(package.split(".")) - node.level + 1]
                    base = ".".join(parts + ([base] if base else []))
                targets = [base] + [base + "." + a.name for a in node.names]
            else:
                continue
            deps.update(t for t in targets if t in mods and t != name)
        graph[name] = deps
    return graph


def _cycles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_oracle_finds_a_circle():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(g) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circles():
    graph = _graph(_modules())
    assert "sizingwb.errors" in graph["sizingwb.mesher"]
    assert "sizingwb.gui.icons" in graph["sizingwb.gui.taskpanel"]
    assert _cycles(graph) == []


@pytest.mark.parametrize("layer", ["sizingwb.core"])
def test_core_imports_only_core(layer):
    graph = _graph(_modules())
    for name, deps in graph.items():
        if name == layer or name.startswith(layer + "."):
            assert all(d.startswith(layer) for d in deps), (name, deps)
