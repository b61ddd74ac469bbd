"""The import graph of the package shows the pipeline: no cycle, no import from a later stage, and
a function-level import only where deferring it saves measured start-up time (said in a comment).

Layers, lowest first (a module imports only from its own package or from lower layers):
foundations (``lbmsk._version``, ``errors``, ``conventions``, ``resources``, ``_deprecation``, ``_validate``) <
``signal`` < ``model`` < ``io`` < ``muscle`` < ``dynamics`` < ``codegen`` < ``kinematics`` =
``optimisation`` < ``experiments`` = ``control`` < ``outputs`` < ``report`` < ``batch`` < ``cli`` =
``examples``. Imports under ``if TYPE_CHECKING:`` are annotations only and not counted.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

import lbmsk

PACKAGE = Path(lbmsk.__file__).resolve().parent
LAYERS: dict[str, int] = {
    "lbmsk": 0, "_version": 0, "_lazy": 0, "errors": 0, "conventions": 0, "resources": 0, "_deprecation": 0, "_validate": 0,
    "signal": 1, "model": 2, "io": 3, "muscle": 4, "dynamics": 5, "codegen": 6,
    "kinematics": 7, "optimisation": 7, "experiments": 8, "control": 8, "outputs": 9,
    "report": 10, "batch": 11, "cli": 12, "examples": 12, "__main__": 12,
}
# A deferred import must say why in a comment on its line or the line above: "start-up" and the cost.
DEFERRAL_NOTE = re.compile(r"#.*start-up.*\d+ ms")


@dataclass(frozen=True)
class Import:
    importer: str
    imported: str
    line: int
    in_function: bool


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imports_of(path: Path) -> list[Import]:
    """Every import of an lbmsk module in one file, resolved to module names (``from a import b``
    counts ``a.b`` when ``a.b`` is a module, else ``a``)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: list[Import] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.orelse:
                    visit(sub, in_function)
                continue
            if isinstance(child, ast.Import):
                for alias in child.names:
                    if alias.name.split(".")[0] == "lbmsk":
                        found.append(Import(name, alias.name, child.lineno, in_function))
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    anchor = package.split(".")[: len(package.split(".")) - (child.level - 1)]
                    base = ".".join([*anchor, base] if base else anchor)
                if base.split(".")[0] == "lbmsk":
                    for alias in child.names:
                        target = f"{base}.{alias.name}"
                        found.append(Import(name, target if target in MODULES else base, child.lineno, in_function))
            deeper = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            visit(child, deeper)

    visit(ast.parse(path.read_text(encoding="utf-8")), False)
    return found


MODULES = {module_name(p) for p in PACKAGE.rglob("*.py")}
IMPORTS = [imp for p in sorted(PACKAGE.rglob("*.py")) for imp in imports_of(p)]


def layer_key(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "lbmsk"


def test_every_package_has_a_layer():
    assert {layer_key(m) for m in MODULES} <= set(LAYERS), sorted({layer_key(m) for m in MODULES} - set(LAYERS))


def test_no_import_from_a_later_stage():
    upward = [f"{i.importer}:{i.line} imports {i.imported}" for i in IMPORTS
              if LAYERS[layer_key(i.imported)] > LAYERS[layer_key(i.importer)]]
    assert not upward, "\n".join(upward)


def test_no_import_cycle():
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for i in IMPORTS:
        if i.imported != i.importer and i.imported in graph:
            graph[i.importer].add(i.imported)
    # Tarjan's strongly connected components: any component with two or more modules is a cycle.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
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
            connect(v)
    assert not cycles, cycles


def _block_comments(lines: list[str], line: int) -> list[str]:
    """The comment lines above the block of imports (and blank lines) that ``line`` (1-based) is in."""
    comments, k = [], line - 2
    while k >= 0:
        text = lines[k].strip()
        if text.startswith("#"):
            comments.append(text)
        elif text and not (text.startswith(("import ", "from ")) or text.endswith((",", "(")) or text == ")"
                           or text[0].isidentifier() and text.rstrip(",").isidentifier()):
            break
        k -= 1
    return comments


def test_function_level_imports_say_why():
    """A deferred import is kept only where it saves start-up time; a comment above its block of
    imports says so and names the module with its measured cost (``lbmsk.x 12 ms``)."""
    undocumented = []
    for path in sorted(PACKAGE.rglob("*.py")):
        lines = path.read_text(encoding="utf-8").splitlines()
        for i in imports_of(path):
            if not i.in_function:
                continue
            notes = [c for c in _block_comments(lines, i.line) + [lines[i.line - 1]] if DEFERRAL_NOTE.search(c)]
            named = any(re.search(rf"{re.escape(i.imported)}\b", c) for c in notes)
            side_effect = any("side effect" in c for c in _block_comments(lines, i.line))
            if not (named or side_effect):
                undocumented.append(f"{i.importer}:{i.line} {i.imported}")
    assert not undocumented, f"{len(undocumented)} function-level imports without a start-up note naming them:\n" + "\n".join(
        sorted(set(undocumented)))


@pytest.mark.parametrize("package", sorted(k for k, v in LAYERS.items() if (PACKAGE / k).is_dir()))
def test_each_package_declares_its_public_api(package):
    init = PACKAGE / package / "__init__.py"
    tree = ast.parse(init.read_text(encoding="utf-8"))
    assert ast.get_docstring(tree), f"lbmsk.{package} has no docstring"
    names = [t.id for node in tree.body if isinstance(node, (ast.Assign, ast.AnnAssign))
             for t in (node.targets if isinstance(node, ast.Assign) else [node.target]) if isinstance(t, ast.Name)]
    assert "__all__" in names, f"lbmsk.{package}.__init__ has no __all__"
    public = __import__(f"lbmsk.{package}", fromlist=["__all__"]).__all__
    assert public, f"lbmsk.{package}.__all__ is empty"
    module = __import__(f"lbmsk.{package}", fromlist=list(public))
    for name in public:
        assert getattr(module, name) is not None, f"lbmsk.{package}.{name}"
