"""The package folders import one another one way only (docs/architecture.md §2), counting
imports inside functions, and the test strategies of deepguard.proofs import without
hypothesis.

The import graph is read from the source with :mod:`ast` (nothing is imported): ``import``
and ``from ... import`` statements anywhere in a file (module level, functions, ``if
TYPE_CHECKING:``), relative ones resolved, and ``importlib.import_module("deepguard.x")`` /
``__import__`` called with a string literal.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

from deepguard.specs.tool import install_command

ROOT = Path(__file__).resolve().parents[1]

#: Each package folder and the folders it may import: specs ← enforcer ← proofs;
#: specs ← monitors; the testbed uses all of them; the facade ``deepguard`` sits on top.
MAY_IMPORT: dict[str, tuple[str, ...]] = {
    "specs": (),
    "enforcer": ("specs",),
    "proofs": ("specs", "enforcer"),
    "monitors": ("specs",),
    "testbed": ("specs", "enforcer", "proofs", "monitors"),
    "deepguard": ("specs", "enforcer", "proofs", "monitors", "testbed"),
}

#: Files left out of the graph. enforcer/bench.py (the benchmark behind ``deepguard bench``,
#: which times the monitor and the driving loop) is being moved to benchmarks/ (issue 18,
#: item 4); until it is, it is read as not present.
NOT_PRESENT = {Path("enforcer/bench.py")}

#: The order as docs/architecture.md §2 states it.
STATED_ORDER = (
    "specs ← enforcer ← proofs; specs ← monitors; testbed ← specs, enforcer, proofs, monitors; "
    "deepguard (the facade) ← all of them"
)

Edge = tuple[str, str, str]  # (from folder, to folder, "file:line module")


def _module_name(folder: str, path: Path) -> tuple[list[str], bool]:
    """The dotted name of ``path`` (a file of ``folder``) as parts, and whether it is a package
    ``__init__``."""
    parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
    is_package = parts[-1] == "__init__"
    if is_package:
        parts = parts[:-1]
    return ["deepguard", *([] if folder == "deepguard" else [folder]), *parts], is_package


def _folder(module: str) -> str | None:
    """The package folder that holds ``module`` (None for a module outside DeepGuard)."""
    parts = module.split(".")
    if parts[0] != "deepguard":
        return None
    if len(parts) > 1 and parts[1] in MAY_IMPORT and parts[1] != "deepguard":
        return parts[1]
    return "deepguard"  # the facade: deepguard, deepguard.cli, deepguard.<name it exports>


def _imported(node: ast.AST, package: list[str]) -> list[str]:
    """The modules ``node`` imports (none if it is not an import)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if isinstance(node, ast.ImportFrom):
        if node.level:
            base = package[: len(package) - node.level + 1]
            module = ".".join([*base, *([node.module] if node.module else [])])
        else:
            module = node.module or ""
        if module == "deepguard":  # `from deepguard import specs` names a sub-package
            return [f"deepguard.{alias.name}" for alias in node.names]
        return [module]
    if isinstance(node, ast.Call) and node.args:
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
        first = node.args[0]
        if name in ("import_module", "__import__") and isinstance(first, ast.Constant):
            if isinstance(first.value, str) and not first.value.startswith("."):
                return [first.value]  # a relative literal stays in its own package
    return []


def import_edges() -> Iterator[Edge]:
    """Every import from one package folder into another, with where it is."""
    for folder in MAY_IMPORT:
        for path in sorted((ROOT / folder).rglob("*.py")):
            if path.relative_to(ROOT) in NOT_PRESENT:
                continue
            name, is_package = _module_name(folder, path)
            package = name if is_package else name[:-1]
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            for node in ast.walk(tree):
                for module in _imported(node, package):
                    target = _folder(module)
                    if target is not None and target != folder:
                        where = f"{path.relative_to(ROOT)}:{node.lineno} {module}"
                        yield folder, target, where


def _cycles(edges: set[tuple[str, str]]) -> list[list[str]]:
    """The folders on a cycle of ``edges``, one list per cycle found (depth-first)."""
    graph: dict[str, set[str]] = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
    found, done = [], set()

    def visit(node: str, path: list[str]) -> None:
        if node in path:
            found.append([*path[path.index(node) :], node])
            return
        if node in done:
            return
        for nxt in sorted(graph.get(node, ())):
            visit(nxt, [*path, node])
        done.add(node)

    for start in sorted(graph):
        visit(start, [])
    return found


def test_the_graph_is_read_from_every_package_folder() -> None:
    edges = {(a, b) for a, b, _ in import_edges()}
    assert {("enforcer", "specs"), ("proofs", "enforcer"), ("monitors", "specs")} <= edges
    assert {("testbed", "monitors"), ("deepguard", "proofs")} <= edges


def test_no_package_folder_imports_another_in_a_cycle() -> None:
    edges = {(a, b) for a, b, _ in import_edges()}
    assert _cycles(edges) == []


def test_imports_follow_the_stated_order() -> None:
    wrong = [
        f"{a} -> {b}: {where}" for a, b, where in import_edges() if b not in MAY_IMPORT[a]
    ]
    assert wrong == [], "docs/architecture.md §2 states the order"


def test_the_order_is_stated_in_the_architecture_doc() -> None:
    doc = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert STATED_ORDER in " ".join(doc.split())


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _cycles({("a", "b"), ("b", "c"), ("c", "a")}) == [["a", "b", "c", "a"]]
    assert _cycles({("a", "b"), ("a", "c"), ("b", "c")}) == []


def test_the_strategies_import_and_list_without_hypothesis() -> None:
    code = (
        "import sys; sys.modules['hypothesis'] = None\n"  # import hypothesis now fails
        "import importlib, pkgutil, deepguard.proofs as proofs\n"
        "for m in pkgutil.walk_packages(proofs.__path__, 'deepguard.proofs.'):\n"
        "    importlib.import_module(m.name)\n"
        "from deepguard.proofs.strategies import guard_specs\n"
        "try:\n"
        "    guard_specs()\n"
        "except ModuleNotFoundError as exc:\n"
        "    print(exc.name, '|', exc)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    name, message = done.stdout.strip().split(" | ")
    assert name == "hypothesis"
    assert install_command("test") in message and "deepguard-rt[" not in message
