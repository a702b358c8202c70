"""The package's import graph (read from the source with `ast`, nothing is imported): no
import cycle, every `tifish` import names a module or a name that exists, no module over 400
lines (DESIGN.md: a module is readable in one sitting)."""
from __future__ import annotations

import ast
import pkgutil
from pathlib import Path

import tifish

ROOT = Path(tifish.__file__).resolve().parent
MAX_LINES = 400


def _modules() -> dict[str, Path]:
    """Every module of the package by dotted name, with its source file."""
    found = {"tifish": ROOT / "__init__.py"}
    for info in pkgutil.walk_packages([str(ROOT)], prefix="tifish."):
        folder = Path(info.module_finder.path)
        leaf = info.name.rsplit(".", 1)[1]
        found[info.name] = folder / leaf / "__init__.py" if info.ispkg else folder / f"{leaf}.py"
    return found


MODULES = _modules()


def _imports(name: str, path: Path) -> list[tuple[str, str | None, bool]]:
    """The `tifish` imports of one module: (module, imported name or None, at module level).
    `from a.b import c` gives ("a.b", "c", ...); a relative import is resolved against the
    module's package. Module level: anywhere but inside a function body (a class body or an
    `if` at the top runs on import too)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = []

    def visit(node: ast.AST, top: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import):
                found.extend((a.name, None, top) for a in child.names if _ours(a.name))
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    parts = package.split(".")
                    base = ".".join(parts[:len(parts) - child.level + 1] + ([base] if base else []))
                if _ours(base):
                    found.extend((base, a.name, top) for a in child.names)
            visit(child, top and not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                         ast.Lambda)))

    visit(tree, True)
    return found


def _ours(module: str) -> bool:
    return module == "tifish" or module.startswith("tifish.")


def _defines(path: Path) -> set[str]:
    """Names bound at the top of a module (assignments, defs, classes, imports) and the names
    its module-level `__getattr__` answers (the lazy exports of a package)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
            if node.name == "__getattr__":
                names |= {c.value for c in ast.walk(node)
                          if isinstance(c, ast.Constant) and isinstance(c.value, str)}
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        else:
            for target in ast.walk(node):
                if isinstance(target, ast.Name) and isinstance(target.ctx, ast.Store):
                    names.add(target.id)
    return names


def _target(module: str, name: str | None) -> str:
    """The module an import runs: `from a import b` runs `a.b` when that is a submodule."""
    if name is not None and f"{module}.{name}" in MODULES:
        return f"{module}.{name}"
    return module


def _graph(module_level_only: bool) -> dict[str, set[str]]:
    """Imports between the package's modules (only those at module level, or all). An import
    of `a.b.c` also runs `a` and `a.b`, but a package's own modules importing it are not a
    cycle (Python loads the package first), so only the named module is an edge."""
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for name, path in MODULES.items():
        for module, imported, top in _imports(name, path):
            target = _target(module, imported)
            if (top or not module_level_only) and target != name \
                    and not name.startswith(target + "."):
                graph[name].add(target)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of a directed graph (depth-first search), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_cycle_finder_finds_a_cycle_and_only_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_walk_sees_the_whole_package():
    on_disk = {p for p in ROOT.rglob("*.py")}
    assert set(MODULES.values()) == on_disk


def test_no_import_cycle_at_module_level():
    """A cycle here fails on import, depending on which module is imported first."""
    graph = _graph(module_level_only=True)
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])


def test_no_import_cycle_even_through_function_level_imports():
    """A function-level import only hides a cycle: the two modules are still one idea cut in
    two (`run_loop` <-> `simulate` and `kernels.reduce` <-> `kernels.stencil` were)."""
    graph = _graph(module_level_only=False)
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])


def test_every_tifish_import_names_something_that_exists():
    """Module and function level alike: a function-level import of a moved module would fail
    only when that function first runs."""
    missing = []
    for name, path in MODULES.items():
        for module, imported, _ in _imports(name, path):
            if module not in MODULES:
                missing.append(f"{name}: {module}")
            elif imported is not None and _target(module, imported) == module \
                    and imported not in _defines(MODULES[module]):
                missing.append(f"{name}: {module}.{imported}")
    assert missing == []


def test_no_module_over_400_lines():
    long = {name: n for name, path in MODULES.items()
            if (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert long == {}
