"""The house rules of docs/architecture.md, read from the source: floors import downwards, the rooms of
bench/ one way, no import circle, no private name taken from another module, no class patched at run
time, no file over 500 lines. No exception is listed: each rule holds for every module of uavbench/."""

from __future__ import annotations

import ast
from functools import lru_cache
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "uavbench"
FLOORS = ("core", "tasks", "envs", "agents", "bench", "cli")
ROOMS = ("results", "protocol", "execution", "report", "submission")  # lowest first


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


@lru_cache(maxsize=None)
def _imports(module: str) -> list[tuple[str, str]]:
    """(imported module, name) of every `from ... import name` and `import ...` of uavbench in `module`."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("uavbench"):
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    out.append((sub, "") if sub in MODULES else (target, alias.name))
        elif isinstance(node, ast.Import):
            out += [(a.name, "") for a in node.names if a.name.startswith("uavbench")]
    return out


@lru_cache(maxsize=1)
def _graph() -> dict[str, set[str]]:
    return {m: {t for t, _ in _imports(m) if t in MODULES and t != m} for m in MODULES}


def _circles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[frozenset[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(frozenset(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def _part(module: str, level: int) -> str:
    parts = module.split(".")
    return parts[level] if len(parts) > level else ""


def test_no_import_circle():
    assert not _circles(_graph())


def test_imports_go_down_the_floors_and_rooms():
    wrong = []
    for module, targets in _graph().items():
        floor = _part(module, 1)
        if floor not in FLOORS:
            continue
        for target in targets:
            other = _part(target, 1)
            if other in FLOORS and FLOORS.index(other) > FLOORS.index(floor):
                wrong.append(f"{module} imports {target}, a floor above it")
            room, other_room = _part(module, 2), _part(target, 2)
            if floor == other == "bench" and room in ROOMS and other_room in ROOMS \
                    and ROOMS.index(other_room) > ROOMS.index(room):
                wrong.append(f"{module} imports {target}, a room above it")
    assert not wrong


def test_no_private_name_of_another_module():
    taken = {(module, name) for module in MODULES for target, name in _imports(module)
             if name.startswith("_") and not name.startswith("__") and target != module}
    assert not taken


def test_no_class_patched_at_run_time():
    """No assignment to an attribute of a class named in CamelCase (e.g. `BatchedSim.step = ...`)."""
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", None)]
            for t in targets:
                if isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name) and t.value.id[:1].isupper() \
                        and not t.value.id.isupper():
                    pytest.fail(f"{module}:{node.lineno} assigns {t.value.id}.{t.attr}")


def test_no_metadata_assigned_onto_functions():
    """No assignment to an attribute of a function (e.g. `make.max_uavs = 1`): what the harness knows of an
    agent is its `AgentSpec`, and a class states its own attributes in its body."""
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text())
        functions = {n.name for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
        for node in ast.walk(tree):
            targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", None)]
            for t in targets:
                if isinstance(t, ast.Attribute) and isinstance(t.value, ast.Name) and t.value.id in functions:
                    pytest.fail(f"{module}:{node.lineno} assigns {t.value.id}.{t.attr} onto a function")


def test_no_file_over_500_lines():
    long = {str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py") if len(p.read_text().splitlines()) > 500}
    assert not long


def test_agents_is_rooms_with_at_most_six_loose_modules():
    """uavbench/agents/ holds the interface (base, spec, registry, evaluate, checkpoint, saved) and rooms: the
    references, the shared training plumbing, one sub-package per training stack (docs/architecture.md)."""
    loose = sorted(p.name for p in (PACKAGE / "agents").glob("*.py") if p.name != "__init__.py")
    assert len(loose) <= 6, loose
