"""The shape of the source tree: no import circle and no oversized file in ``ddpi_mav/`` or ``sitl_stub/``.

The import graph is read with ``ast`` (nothing is imported): module-level and function-level imports
(``TYPE_CHECKING`` blocks too), ``import a.b`` (which runs ``a`` then ``a.b``), ``from a import b``
(``a.b`` when ``b`` is a submodule) and relative imports. A module's import of one of its own ancestor
packages is left out: Python initialises those before the module anyway.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("ddpi_mav", "sitl_stub")
MAX_LINES = 330

Graph = dict[str, set[str]]


def module_files(root: Path = ROOT, packages: tuple[str, ...] = PACKAGES) -> dict[str, Path]:
    """Dotted module name -> source file, for every ``.py`` file of ``packages`` (a package is its ``__init__``)."""
    modules = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def _with_packages(name: str) -> list[str]:
    """``a.b.c`` -> ``a``, ``a.b``, ``a.b.c``: what importing ``a.b.c`` initialises."""
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts) + 1)]


def imported_names(tree: ast.AST, module: str, is_package: bool) -> set[str]:
    """Every dotted name an import statement anywhere in ``tree`` (of ``module``) may initialise."""
    package = module if is_package else module.rpartition(".")[0]
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                names.update(_with_packages(alias.name))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base_parts = parts[:len(parts) - node.level + 1] + ([node.module] if node.module else [])
                base = ".".join(p for p in base_parts if p)
            else:
                base = node.module or ""
            names.update(_with_packages(base))
            names.update(f"{base}.{alias.name}" for alias in node.names)  # a submodule, if one has that name
    return names


def import_graph(modules: dict[str, Path]) -> Graph:
    """Module -> the modules of ``modules`` it imports, without its own ancestor packages."""
    graph: Graph = {}
    for module, path in modules.items():
        names = imported_names(ast.parse(path.read_text(), str(path)), module, path.name == "__init__.py")
        graph[module] = {n for n in names if n in modules and n != module and not module.startswith(n + ".")}
    return graph


def find_cycle(graph: Graph) -> list[str] | None:
    """One import circle ``[a, b, ..., a]`` of ``graph``, or None (depth-first search, iterative)."""
    state: dict[str, int] = {}  # 1 = on the current path, 2 = finished
    for start in sorted(graph):
        if state.get(start):
            continue
        path, stack = [start], [iter(sorted(graph[start]))]
        state[start] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif not state.get(nxt):
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted(graph.get(nxt, ()))))
    return None


def test_the_cycle_finder_finds_a_circle_and_only_a_circle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"x": {"y"}, "y": {"x"}}) == ["x", "y", "x"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set(), "d": {"a", "c"}}) is None  # a diamond is no circle


def test_the_graph_follows_every_kind_of_import(tmp_path):
    files = {
        "pkg/__init__.py": "",
        "pkg/a.py": "import pkg.sub.deep\n",  # initialises pkg.sub too
        "pkg/b.py": "def f():\n    from pkg import a\n",  # a submodule, imported in a function
        "pkg/e.py": "g = 1\n",
        "pkg/sub/__init__.py": "from . import c\n",
        "pkg/sub/c.py": "from pkg.sub import deep\n",
        "pkg/sub/deep.py": "from ..e import g\nimport pkg\nfrom pkg import sub\n",  # ancestors left out
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    graph = import_graph(module_files(tmp_path, ("pkg",)))
    assert graph == {"pkg": set(), "pkg.a": {"pkg.sub", "pkg.sub.deep"}, "pkg.b": {"pkg.a"}, "pkg.e": set(),
                     "pkg.sub": {"pkg.sub.c"}, "pkg.sub.c": {"pkg.sub.deep"}, "pkg.sub.deep": {"pkg.e"}}
    assert find_cycle(graph) is None
    (tmp_path / "pkg/e.py").write_text("import pkg.b\n")
    cycle = find_cycle(import_graph(module_files(tmp_path, ("pkg",))))
    assert cycle == ["pkg.a", "pkg.sub", "pkg.sub.c", "pkg.sub.deep", "pkg.e", "pkg.b", "pkg.a"]


def test_no_import_circle():
    graph = import_graph(module_files())
    assert len(graph) > 100  # both packages were read
    cycle = find_cycle(graph)
    assert cycle is None, "import circle: " + " -> ".join(cycle or ())


@pytest.mark.parametrize("package", PACKAGES)
def test_no_source_file_over_330_lines(package):
    files = [p for p in module_files().values() if p.relative_to(ROOT).parts[0] == package]
    assert files
    long = {str(p.relative_to(ROOT)): n for p in files if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"files over {MAX_LINES} lines (split them by responsibility): {long}"
