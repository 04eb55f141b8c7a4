"""The package's shape: no import circle between its modules, no module past 600 lines, and the
engine (the simulator and its run loop) importing nothing above it."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "hybridsusp_mj"
SOURCES = sorted(PACKAGE.rglob("*.py")) + sorted((ROOT / "controllers").glob("*.py"))


def _module(path: Path) -> str:
    if path.is_relative_to(PACKAGE):
        parts = path.relative_to(ROOT).with_suffix("").parts
    else:
        parts = ("hybridsusp_mj", "controllers", *path.relative_to(ROOT / "controllers").with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module(p): p for p in SOURCES}


def _imports(path: Path) -> set[str]:
    """The package's modules ``path`` imports when it is imported (not inside functions)."""
    found = set()
    for node in ast.parse(path.read_text()).body:
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # ``from package import submodule`` imports the submodule (a parent package's
            # ``__init__`` runs for every import below it and is no edge of its own)
            subs = [f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in MODULES]
            names = subs if len(subs) == len(node.names) else [node.module, *subs]
        found.update(n for n in names if n in MODULES)
    return found - {_module(path)}


GRAPH = {name: _imports(path) for name, path in MODULES.items()}


def _reach(start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for nxt in GRAPH[todo.pop()]:
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def test_the_module_list_is_real():
    assert {"hybridsusp_mj.simulator", "hybridsusp_mj.compiled.loop", "hybridsusp_mj.suspension"} <= set(MODULES)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_import_circle(name):
    assert name not in _reach(name), f"{name} imports itself through {sorted(_reach(name) & set(MODULES))}"


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_module_past_600_lines(name):
    lines = len(MODULES[name].read_text().splitlines())
    assert lines <= 600, f"{name}: {lines} lines"


@pytest.mark.parametrize("engine", ["hybridsusp_mj.simulator", "hybridsusp_mj.compiled.loop"])
def test_the_engine_imports_nothing_above_it(engine):
    above = {"hybridsusp_mj.suspension", "hybridsusp_mj.scenario", "hybridsusp_mj.compiled.program",
             "hybridsusp_mj.cli", "hybridsusp_mj.analysis.compare", "hybridsusp_mj.analysis.tuning"}
    assert not (_reach(engine) & above), sorted(_reach(engine) & above)
