"""The module graph: no import cycle, and no import between ``metrics/`` and ``planners/``.

Every import counts, including those inside functions and under ``TYPE_CHECKING``: a cycle that
only a lazy import hides is still two concepts that need each other. A module's imports of its
own parent packages are not edges (Python imports a package before its modules).
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

from tests.helpers import REPO


def _package_dirs() -> dict[str, Path]:
    """Import name -> folder, from pyproject's package-dir (the installed layout)."""
    doc = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    return {pkg: REPO / folder for pkg, folder in doc["tool"]["setuptools"]["package-dir"].items()}


def _modules() -> dict[str, Path]:
    dirs = _package_dirs()
    mapped = {name.split(".", 1)[1] for name in dirs if "." in name}
    out: dict[str, Path] = {}
    for pkg, folder in dirs.items():
        for path in folder.rglob("*.py"):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if pkg == "trajbench" and parts and parts[0] in mapped:
                continue
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([pkg, *parts])] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The module of ``name`` (a module, or an attribute of one), if it is trajbench's."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str, path: Path) -> set[str]:
    found: set[str] = set()
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([node.module] if node.module else [])])
            found |= {f"{base}.{a.name}" for a in node.names} | {base}
    targets = {_resolve(name) for name in found}
    ancestors = {module.rsplit(".", k)[0] for k in range(1, module.count(".") + 1)}
    return {t for t in targets if t and t != module and t not in ancestors}


GRAPH = {module: _imports(module, path) for module, path in MODULES.items()}


def _cycles() -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in GRAPH:
        if v not in index:
            visit(v)
    return found


def test_the_graph_covers_the_package() -> None:
    assert {"trajbench.types", "trajbench.planners.base", "trajbench.metrics.score"} <= set(GRAPH)
    assert "trajbench.checks" in GRAPH["trajbench.planners.base"], "the resolver sees imports"


def test_no_import_cycle() -> None:
    assert _cycles() == []


@pytest.mark.parametrize(("a", "b"), [("metrics", "planners"), ("planners", "metrics")])
def test_metrics_and_planners_do_not_import_each_other(a: str, b: str) -> None:
    crossing = sorted(
        (m, t)
        for m, targets in GRAPH.items()
        if m.startswith(f"trajbench.{a}")
        for t in targets
        if t.startswith(f"trajbench.{b}")
    )
    assert crossing == []


def test_executors_know_nothing_of_runs() -> None:
    assert not GRAPH["trajbench.executors"] & {"trajbench.runner", "trajbench.tasks"}
    assert "trajbench.tasks" in GRAPH["trajbench.runner"]


def test_tests_mirror_the_package() -> None:
    """Test files live in one folder a stage (tests/data, tests/planners, ...), none at the top."""
    flat = sorted(p.name for p in (REPO / "tests").glob("test_*.py"))
    assert flat == [], f"move these into their stage's folder: {flat}"
    stages = {p.name for p in (REPO / "tests").iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert {"core", "data", "planners", "metrics", "validate", "report", "runner", "cli"} <= stages


PLANNER_HELPERS = {"trajbench.planners", "trajbench.planners.base", "trajbench.planners.grid",
                   "trajbench.planners.feasibility"}  # fmt: skip
"""Modules of ``planners/`` that are shared helpers, not planners."""


@pytest.mark.parametrize("module", ["trajbench.optimum", "trajbench.minjerk"])
def test_the_jerk_optimum_needs_no_planner(module: str) -> None:
    """The minimum-jerk solver sits below both casadi-minjerk and the jerk-cost ratios: neither
    it nor the ratios reach a planner module, directly or through another module."""
    seen, todo = set(), [module]
    while todo:
        for target in GRAPH[todo.pop()] - seen:
            seen.add(target)
            todo.append(target)
    planners = sorted(
        m for m in seen if m.startswith("trajbench.planners") and m not in PLANNER_HELPERS
    )
    assert planners == [], f"{module} reaches planner modules {planners}"
    assert "trajbench.minjerk" in GRAPH["trajbench.planners.casadi_minjerk"]
