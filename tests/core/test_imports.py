"""No import cycles among the project's modules: every import statement under addon/
(at the top of a module or inside a function, relative or absolute) is an edge, and
the graph of those edges has no cycle. Read from the source, so modules that need
bpy are checked without it."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "addon"


def _module_name(path):
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules():
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(name, package, level, known):
    """The project module an import names, or None for one from outside."""
    if level:
        base = package.split(".")
        if level > 1:
            base = base[: -(level - 1)]
        name = ".".join(base + ([name] if name else []))
    return name if name in known else None


def imports(name, path, known):
    """The project modules ``name`` (at ``path``) imports, anywhere in its source."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = _resolve(alias.name, package, 0, known)
                if target:
                    out.add(target)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node.module or "", package, node.level, known)
            for alias in node.names:
                # "from . import dof" names a submodule; "from .params import Param" a module.
                sub = _resolve(f"{node.module or ''}.{alias.name}".lstrip("."), package,
                               node.level, known) if node.level else _resolve(
                    f"{node.module}.{alias.name}", package, 0, known)
                target = sub or base
                if target and target != name:
                    out.add(target)
    return out


def graph():
    known = _modules()
    return {name: imports(name, path, known) for name, path in known.items()}


def find_cycle(edges):
    """One cycle of ``edges`` as a list of names (first repeated last), or None."""
    state = {}
    stack = []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = "done"
        return None

    for node in sorted(edges):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_graph_sees_relative_and_function_level_imports():
    edges = graph()
    assert "addon.core.params" in edges["addon.core.dof"]  # from .params import ...
    assert "addon.core.effects" in edges["addon.core.pipeline"]  # from . import effects
    assert "addon.core.pipeline" in edges["addon.scene.camera"]  # inside a function
    assert len(edges) > 100


def test_find_cycle_finds_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a"}}) is None
    assert find_cycle({"a": {"a"}}) == ["a", "a"]


def test_no_import_cycles():
    cycle = find_cycle(graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)
