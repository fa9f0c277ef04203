"""The import rules of the layers (docs/architecture.md), read from the sources: the
hardware side (``flight/``) never reaches up into the simulation, the network or the
command-line tools, library packages never import ``tools/``, and no two modules import
each other, directly or around a circle."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("flight", "flightlog", "planning", "perception", "sim", "tools")
LIBRARIES = ("flight", "flightlog", "planning", "perception", "sim")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> list[tuple[str, bool]]:
    """Project modules ``path`` imports, each with whether the import runs at import time
    (in the module's body, not inside a function or an ``if TYPE_CHECKING`` block)."""
    found: list[tuple[str, bool]] = []

    def visit(node: ast.AST, top: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            inner = top and not isinstance(
                child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda
            )
            if isinstance(child, ast.Import):
                found.extend((alias.name, inner) for alias in child.names)
            elif isinstance(child, ast.ImportFrom) and child.module and child.level == 0:
                found.append((child.module, inner))
            visit(child, inner)

    visit(ast.parse(path.read_text()), True)
    return [(name, top) for name, top in found if name.split(".")[0] in PACKAGES]


def _graph() -> dict[str, list[tuple[str, bool]]]:
    files = [p for package in PACKAGES for p in sorted((ROOT / package).rglob("*.py"))]
    modules = {_module_name(p): p for p in files}
    graph = {}
    for name, path in modules.items():
        targets = []
        for target, top in _imports(path):
            while target not in modules and "." in target:  # a name imported from a module
                target = target.rsplit(".", 1)[0]
            if target in modules and target != name:
                targets.append((target, top))
        graph[name] = targets
    return graph


def test_flight_imports_neither_the_sim_nor_the_network_nor_the_tools_at_import_time() -> None:
    crossings = [
        f"{module} -> {target}"
        for module, targets in _graph().items()
        if module.split(".")[0] == "flight"
        for target, top in targets
        if top and target.split(".")[0] in ("sim", "perception", "tools")
    ]
    assert crossings == []


def test_no_library_package_imports_the_tools() -> None:
    crossings = [
        f"{module} -> {target}"
        for module, targets in _graph().items()
        if module.split(".")[0] in LIBRARIES
        for target, _ in targets
        if target.split(".")[0] == "tools"
    ]
    assert crossings == []


def test_no_modules_import_each_other_around_a_circle() -> None:
    graph = {module: {target for target, _ in targets} for module, targets in _graph().items()}
    cycles: list[list[str]] = []
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def walk(module: str, path: list[str]) -> None:
        state[module] = 1
        for target in sorted(graph[module]):
            if state.get(target) == 1:
                cycles.append([*path[path.index(target) :], target])
            elif target not in state:
                walk(target, [*path, target])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            walk(module, [module])
    assert cycles == []


def test_importing_the_hardware_flight_loads_no_simulation_network_or_planner_solver() -> None:
    heavy = ("sim", "tools", "perception", "pybullet", "skfmm", "torch")
    script = (
        "import sys, flight.fly; "
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {heavy!r}))"
    )
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "[]"
