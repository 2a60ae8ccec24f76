"""The architecture, checked from the source: layers, package faces, no import cycles.

The import graph is read with :mod:`ast` from every module of ``models/``, ``problems/`` and
``optimizer/``: each ``import`` and ``from ... import`` at module level or inside a function
(a function-local import still ties the two modules together; it only hides the tie).
``from package import name`` counts as importing ``package.name`` when that is a module; a
string that names a module (``importlib.import_module(MODULE_VERBS[verb])``, a package
face's ``_EXPORTS``) counts as importing it, since the text imports it by that name, unless it
is compared with (``__spec__.name in (...)``). Imports under ``if TYPE_CHECKING:`` are left
out: they never run.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("models", "problems", "optimizer")
#: each layer may import the layers before it, never those after
LAYERS = {"models": 0, "problems": 1, "optimizer": 2}


def module_files() -> dict[str, Path]:
    """Module name -> its file, for every module of the three packages."""
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules that module ``name`` imports, anywhere in its text."""
    is_package = path.name == "__init__.py"
    found: set[str] = set()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skipped = {id(inner) for node in ast.walk(tree) if _type_checking_block(node) or isinstance(node, ast.Compare)
               for inner in ast.walk(node) if inner is not node}
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".") if is_package else name.split(".")[:-1]
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base for alias in node.names]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in modules:
            targets = [node.value]
        else:
            continue
        for target in targets:
            while target and target not in modules:  # `import a.b.c` also runs a and a.b
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def _type_checking_block(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"


@functools.cache  # read once per process: the five tests below ask for the same graph of the same files
def import_graph() -> dict[str, set[str]]:
    modules = module_files()
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as [a, b, ..., a], or None (depth-first search, three colours)."""
    edges = graph
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_cycle_finder_finds_a_cycle_and_only_one():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


@pytest.mark.slow
def test_imports_are_read_inside_functions_too():
    graph = import_graph()
    # optimizer.api imports the registry only inside solve() (so that the face stays light)
    assert "optimizer.solvers" in graph["optimizer.api"]


def test_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize("package", PACKAGES)
@pytest.mark.slow
def test_layers_import_only_downwards(package):
    graph = import_graph()
    upward = sorted(f"{name} imports {target}" for name, targets in graph.items() if name.split(".")[0] == package
                    for target in targets if LAYERS[target.split(".")[0]] > LAYERS[package])
    assert not upward, "; ".join(upward)


def uncommented_local_imports(path: Path) -> list[str]:
    """The functions of a module whose local imports say nothing of why they are local.

    A function's first import (in its own body, not in a nested function) carries a comment
    on its line or on the line above; the comment speaks for the function's other imports."""
    lines = path.read_text(encoding="utf-8").splitlines()
    found = []
    for fn in ast.walk(ast.parse("\n".join(lines))):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        nested = {id(node) for inner in ast.walk(fn) if inner is not fn
                  and isinstance(inner, ast.FunctionDef | ast.AsyncFunctionDef) for node in ast.walk(inner)}
        imports = [node for node in ast.walk(fn)
                   if isinstance(node, ast.Import | ast.ImportFrom) and id(node) not in nested]
        if not imports:
            continue
        first = min(node.lineno for node in imports)
        if "#" not in lines[first - 1] and "#" not in lines[first - 2]:
            found.append(f"{path.relative_to(ROOT)}:{first} ({fn.name})")
    return found


@pytest.mark.slow
def test_function_local_imports_say_why():
    """Imports inside functions only for slow or optional dependencies (matplotlib, pyarrow,
    Dask, numba, the solvers a verb does not run), each saying so; the rest at the top."""
    found = [where for path in sorted((ROOT / "optimizer").rglob("*.py")) for where in uncommented_local_imports(path)]
    assert not found, "function-local imports without a comment saying why: " + ", ".join(found)


def test_every_package_has_a_face_with_a_docstring():
    for package in PACKAGES:
        for folder in sorted(p for p in (ROOT / package).rglob("*") if p.is_dir() and any(p.glob("*.py"))):
            init = folder / "__init__.py"
            assert init.exists(), f"{folder.relative_to(ROOT)} has no __init__.py"
            assert ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))), \
                f"{init.relative_to(ROOT)} has no docstring"
