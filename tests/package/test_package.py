"""Package health: `import lbmsk` stays light, the module-level import graph has no cycle, and the
top-level API names do not shadow submodules."""

from __future__ import annotations

import ast
import importlib.util
import json
import os
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

from conftest import REPO

import lbmsk

HEAVY = ("osqp", "clarabel", "casadi", "matplotlib", "numba", "ezc3d", "mujoco", "yourdfpy", "trimesh")
PACKAGE_ROOT = Path(lbmsk.__file__).resolve().parent


def test_import_lbmsk_loads_no_heavy_dependency():
    """Solvers, symbolic and plotting libraries load in the functions that use them, not on `import lbmsk`."""
    code = ("import json, sys; import lbmsk; "
            f"print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & set({list(HEAVY)!r}))))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=REPO, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def _modules() -> dict[str, Path]:
    """Every module of the package (pkgutil.walk_packages) -> its source file."""
    found = {"lbmsk": PACKAGE_ROOT / "__init__.py"}
    for info in pkgutil.walk_packages([str(PACKAGE_ROOT)], prefix="lbmsk."):
        found[info.name] = Path(importlib.util.find_spec(info.name).origin)
    return found


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(path: Path, name: str, is_package: bool) -> tuple[set[str], set[str]]:
    """(module-level, function-level) lbmsk module names imported by one source file. Module level
    includes class bodies and if/try blocks at top level, not `if TYPE_CHECKING:` blocks."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    top: set[str] = set()
    inner: set[str] = set()
    base = name if is_package else name.rpartition(".")[0]

    def targets(node: ast.Import | ast.ImportFrom) -> list[str]:
        if isinstance(node, ast.Import):
            return [alias.name for alias in node.names]
        if node.level:  # relative: resolve against this module's package
            parts = base.split(".")
            anchor = ".".join(parts[: len(parts) - node.level + 1])
            module = f"{anchor}.{node.module}" if node.module else anchor
        else:
            module = node.module or ""
        return [module] + [f"{module}.{alias.name}" for alias in node.names]

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                (inner if in_function else top).update(t for t in targets(child) if t.split(".")[0] == "lbmsk")
            elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child, True)
            elif isinstance(child, ast.If) and _is_type_checking(child) and not in_function:
                continue
            else:
                visit(child, in_function)

    visit(tree, False)
    return top, inner


def _graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module-level import edges between lbmsk modules. ``from a.b import c`` imports a.b.c when c is
    a module, else a.b; importing a.b.c first runs the packages a and a.b (edges to them too, except
    to packages that contain the importer: their __init__ is already running)."""
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        top, _ = _imports(path, name, is_package)
        edges = set()
        for target in top:
            while target not in modules and "." in target:  # a name inside a module, not a module
                target = target.rpartition(".")[0]
            if target not in modules:
                continue
            parts = target.split(".")
            for k in range(1, len(parts) + 1):
                prefix = ".".join(parts[:k])
                if prefix != name and not (name == prefix or name.startswith(prefix + ".")):
                    edges.add(prefix)
        graph[name] = edges
    return graph


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def dfs(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = dfs(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = dfs(node)
            if found:
                return found
    return None


def test_module_level_imports_have_no_cycle():
    modules = _modules()
    assert {"lbmsk.model.anthropometry", "lbmsk.optimisation.static", "lbmsk.signal.filtering"} <= set(modules)
    graph = _graph(modules)
    cycle = _find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_cycle_finder_finds_a_cycle():
    """The checker itself can fail: a two-module cycle and a cycle through a package __init__."""
    assert _find_cycle({"a": {"b"}, "b": {"a"}}) == ["a", "b", "a"]
    assert _find_cycle({"p": {"p.x"}, "p.x": {"q"}, "q": {"p"}}) == ["p", "p.x", "q", "p"]
    assert _find_cycle({"a": {"b"}, "b": set()}) is None


def test_function_level_imports_resolve():
    """Every `from lbmsk... import` inside a function names a module or an attribute that exists."""
    modules = _modules()
    for name, path in modules.items():
        _, inner = _imports(path, name, path.name == "__init__.py")
        for target in inner:
            if target in modules:
                continue
            owner, _, attribute = target.rpartition(".")
            if owner in modules:
                assert hasattr(importlib.import_module(owner), attribute), f"{name}: {target}"


def test_api_names_do_not_shadow_submodules():
    """`lbmsk.<name>` for a name of lbmsk.__all__ is never also a submodule lbmsk.<name>: the
    attribute would change meaning once someone imports the submodule."""
    submodules = {info.name for info in pkgutil.iter_modules([str(PACKAGE_ROOT)])}
    assert {"model", "optimisation", "dynamics"} <= submodules
    clashes = sorted(set(lbmsk.__all__) & submodules)
    assert clashes == []
    for name in lbmsk.__all__:
        assert importlib.util.find_spec(f"lbmsk.{name}") is None or name.startswith("__"), name
        assert hasattr(lbmsk, name), name


_CITATION = re.compile(r"\bdecisions?\s+(\d+(?:\s*(?:,|and|-)\s*\d+)*)", re.IGNORECASE)


def _decisions_in_data_readme() -> dict[int, str]:
    text = (REPO / "data" / "README.md").read_text(encoding="utf-8")
    section = text.split("## Binding decisions", 1)[1]
    return {int(m.group(1)): m.group(2) for m in re.finditer(r"^(\d+)\. \*\*(.+?)\*\*", section, re.MULTILINE)}


def test_every_cited_decision_is_in_data_readme():
    """Each "decision N" cited in the package (code, packaged data, templates) is numbered in
    data/README.md, so that the reference resolves inside the repository."""
    decisions = _decisions_in_data_readme()
    assert sorted(decisions) == list(range(1, len(decisions) + 1)) and len(decisions) >= 12
    assert decisions[5] == "Inertia." and decisions[8] == "MTG signs."
    files = [*PACKAGE_ROOT.rglob("*.py"), *(REPO / "data").glob("*.csv"), *(REPO / "urdf_templates").glob("*")]
    cited: dict[int, list[str]] = {}
    for path in files:
        for match in _CITATION.finditer(path.read_text(encoding="utf-8")):
            for number in re.findall(r"\d+", match.group(1)):
                cited.setdefault(int(number), []).append(path.name)
    assert cited, "no decision cited at all: the pattern is broken"
    missing = {n: sorted(set(where)) for n, where in cited.items() if n not in decisions}
    assert missing == {}
