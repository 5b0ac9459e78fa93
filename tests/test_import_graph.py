"""The import graph of app/ and sim/: no cycles, and sim/ never imports app/.

The graph is read from the source with ``ast`` (nothing is imported). Every import statement counts:
at module level, under ``if TYPE_CHECKING:`` (an annotation-only import is still a dependency: the
two modules cannot be understood, moved or tested apart) and inside functions. A function-level
import that closes a cycle only defers the cycle to run time, so it counts too. A cycle too large to
break at once would be exempted by name in ``EXEMPT`` (see there); there is none.

How an import becomes an edge: ``import a.b.c`` and ``from a.b import c`` (c a module) point at
``a.b.c``; ``from a.b import name`` points at ``a.b``; relative imports are resolved against the
importing module's package. The packages ``a`` and ``a.b`` whose ``__init__`` Python also runs on
the way are not edges (their own imports are: ``__init__`` modules are nodes like any other).
Imports of modules outside app/ and sim/ are ignored, and so is ``importlib.import_module``.
"""
from __future__ import annotations

import ast
from collections import deque
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("app", "sim")

# Cycles known and accepted for now, by their exact set of modules: any other cycle fails the test, and
# so does one of these growing (another module joining it) or disappearing (then delete its entry).
# None today: the last two (the observer registry, the compiled survey flight's result types) are broken.
EXEMPT: set[frozenset[str]] = set()


@dataclass(frozen=True)
class Edge:
    source: str
    target: str
    line: int
    kind: str  # "module" | "TYPE_CHECKING" | "function"

    def __str__(self) -> str:
        where = {"module": "", "TYPE_CHECKING": ", under TYPE_CHECKING", "function": ", inside a function"}[self.kind]
        return f"{self.source} (line {self.line}{where}) -> {self.target}"


def find_modules(root: Path, packages: tuple[str, ...]) -> dict[str, tuple[Path, bool]]:
    """Module name -> (file, is a package ``__init__``) for every .py file under the packages."""
    found = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            is_package = parts[-1] == "__init__"
            if is_package:
                parts.pop()
            found[".".join(parts)] = (path, is_package)
    return found


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.Module):
    """(import node, kind) for every import statement in the module."""
    todo: list[tuple[ast.AST, str]] = [(tree, "module")]
    while todo:
        node, kind = todo.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node, kind
            continue
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            kind = "function"
        if isinstance(node, ast.If) and _is_type_checking(node.test) and kind != "function":
            todo.append((node.test, kind))
            todo.extend((child, "TYPE_CHECKING") for child in node.body)
            todo.extend((child, kind) for child in node.orelse)  # the else branch runs
            continue
        todo.extend((child, kind) for child in ast.iter_child_nodes(node))


def _known(name: str, modules) -> str | None:
    """The longest prefix of ``name`` that is one of ``modules`` (None: an outside module)."""
    while name:
        if name in modules:
            return name
        name = name.rpartition(".")[0]
    return None


def import_edges(root: Path = ROOT, packages: tuple[str, ...] = PACKAGES) -> list[Edge]:
    modules = find_modules(root, packages)
    edges = []
    for name, (path, is_package) in modules.items():
        package = name if is_package else name.rpartition(".")[0]
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node, kind in _imports(tree):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                if node.level:
                    base_parts = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                    base = ".".join(base_parts + ([node.module] if node.module else []))
                else:
                    base = node.module or ""
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            for target in targets:
                known = _known(target, modules)
                if known is not None and known != name:
                    edges.append(Edge(name, known, node.lineno, kind))
    return edges


def strongly_connected(nodes, edges: list[Edge]) -> list[frozenset[str]]:
    """The import cycles: strongly connected components of more than one module (Tarjan)."""
    out_edges: dict[str, list[str]] = {n: [] for n in nodes}
    for e in edges:
        out_edges[e.source].append(e.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[frozenset[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in out_edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(frozenset(component))

    for n in sorted(out_edges):
        if n not in index:
            visit(n)
    return found


def a_cycle(component: frozenset[str], edges: list[Edge]) -> list[Edge]:
    """One shortest cycle through the component's first module, as its edges (for the failure message)."""
    inside = [e for e in edges if e.source in component and e.target in component]
    start = min(component)
    came_by: dict[str, Edge] = {}
    todo = deque([start])
    while todo:
        v = todo.popleft()
        for e in inside:
            if e.source != v:
                continue
            if e.target == start:
                path = [e]
                while path[0].source != start:
                    path.insert(0, came_by[path[0].source])
                return path
            if e.target not in came_by:
                came_by[e.target] = e
                todo.append(e.target)
    raise AssertionError(f"no cycle through {start} in {sorted(component)}")


def describe(component: frozenset[str], edges: list[Edge]) -> str:
    return (f"cycle of {len(component)} modules {sorted(component)}, e.g.\n    "
            + "\n    ".join(str(e) for e in a_cycle(component, edges)))


@lru_cache(maxsize=1)
def project_edges() -> tuple[Edge, ...]:
    return tuple(import_edges())


def test_app_and_sim_have_no_import_cycles():
    modules = find_modules(ROOT, PACKAGES)
    edges = list(project_edges())
    cycles = strongly_connected(modules, edges)
    new = [c for c in cycles if c not in EXEMPT]
    assert not new, "import cycles (break them: the modules that need the other side should depend on an " \
                    "interface or a leaf module):\n" + "\n".join(describe(c, edges) for c in new)
    gone = [sorted(c) for c in EXEMPT if c not in cycles]
    assert not gone, f"exempted cycles no longer exist as listed (remove or update their EXEMPT entry): {gone}"


def test_sim_never_imports_app():
    wrong = [str(e) for e in project_edges() if e.source.split(".")[0] == "sim" and e.target.split(".")[0] == "app"]
    assert not wrong, "sim/ must not import app/:\n" + "\n".join(wrong)


# -- the checker itself, on a made-up package ------------------------------------------------------------

def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_the_checker_sees_every_kind_of_import(tmp_path):
    _write(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg.b import B\n",
        "pkg/b.py": "class B:\n    def f(self):\n        from . import c\n",
        "pkg/c.py": "import pkg.a as a\nfrom pkg.sub import d\nimport numpy\n",
        "pkg/sub/__init__.py": "from ..a import x\n",
        "pkg/sub/d.py": "X = 1\n",
        "pkg/e.py": "from pkg.sub.d import X\ntry:\n    import pkg.c\nexcept ImportError:\n    pass\n",
    })
    edges = import_edges(tmp_path, ("pkg",))
    got = {(e.source, e.target, e.kind) for e in edges}
    assert got == {
        ("pkg.a", "pkg.b", "TYPE_CHECKING"),
        ("pkg.b", "pkg.c", "function"),
        ("pkg.c", "pkg.a", "module"),
        ("pkg.c", "pkg.sub.d", "module"),
        ("pkg.sub", "pkg.a", "module"),
        ("pkg.e", "pkg.sub.d", "module"),
        ("pkg.e", "pkg.c", "module"),
    }
    cycles = strongly_connected(find_modules(tmp_path, ("pkg",)), edges)
    assert cycles == [frozenset({"pkg.a", "pkg.b", "pkg.c"})]
    text = describe(cycles[0], edges)
    assert "pkg.a (line 3, under TYPE_CHECKING) -> pkg.b" in text and "inside a function" in text


def test_the_checker_finds_no_cycle_in_a_layered_package(tmp_path):
    _write(tmp_path, {
        "pkg/__init__.py": "from pkg import top\n",
        "pkg/top.py": "from pkg import mid\nfrom pkg.low import Y\n",
        "pkg/mid.py": "def f():\n    from pkg.low import Y\n",
        "pkg/low.py": "Y = 2\n",
    })
    edges = import_edges(tmp_path, ("pkg",))
    assert len(edges) == 4
    assert strongly_connected(find_modules(tmp_path, ("pkg",)), edges) == []
