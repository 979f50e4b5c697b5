"""A fingerprint of a registered agent's code, so that changed code is never resumed from old records.

`registered_source(factory)` hashes, as syntax trees without docstrings (a comment or docstring
edit changes nothing; any change of code does): the module or package that defines the factory,
the other agent packages its code imports (e.g. `native.cell_meta` uses `mldrl.meta`), the shared modules of `uavbench.agents` (its top-level files and `configs/`), and the simulation
core (`uavbench.core`), whose dynamics every score rests on. The result, "code:<sha256>", is the
`agent_source` of registered agents in every cell's config hash (docs/protocol.md).
"""

from __future__ import annotations

import ast
import hashlib
import importlib
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = ["registered_source", "normalized_source"]

_AGENTS = Path(__file__).resolve().parents[2] / "agents"
_CORE = Path(__file__).resolve().parents[2] / "core"


def normalized_source(path: Path) -> bytes:
    """The code of a Python file as its syntax tree without docstrings (the raw bytes for other files)."""
    data = path.read_bytes()
    if path.suffix != ".py":
        return data
    try:
        tree = ast.parse(data)
    except SyntaxError:
        return data
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(getattr(body[0], "value", None), ast.Constant) and isinstance(body[0].value.value, str):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree, include_attributes=False).encode()


def _files(root: Path, recursive: bool) -> list[Path]:
    pattern = "**/*" if recursive else "*"
    return sorted(p for p in root.glob(pattern) if p.is_file() and p.suffix in (".py", ".toml")
                  and "__pycache__" not in p.parts)


@lru_cache(maxsize=64)
def _digest(paths: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for name in paths:
        path = Path(name)
        h.update(str(path.relative_to(_AGENTS.parent)).encode() + b"\0")
        h.update(normalized_source(path) + b"\0")
    return h.hexdigest()


def _imported_packages(path: Path) -> set[Path]:
    """The sub-packages of `uavbench.agents` (folders) that the file `path` imports from, relative or absolute."""
    try:
        tree = ast.parse(path.read_bytes())
    except (SyntaxError, OSError):
        return set()
    found = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = path.parent
                for _ in range(node.level - 1):
                    base = base.parent
                target = base.joinpath(*(node.module or "").split(".")) if node.module else base
                names = [str(target)]
            elif node.module:
                names = [str(_AGENTS.parent.parent.joinpath(*node.module.split(".")))]
        elif isinstance(node, ast.Import):
            names = [str(_AGENTS.parent.parent.joinpath(*a.name.split("."))) for a in node.names]
        for name in names:
            target = Path(name)
            try:
                rel = target.relative_to(_AGENTS)
            except ValueError:
                continue
            if rel.parts and (_AGENTS / rel.parts[0]).is_dir():
                found.add(_AGENTS / rel.parts[0])
    return found


def _own_files(file: Path) -> list[Path]:
    """The factory's module or package, and every agent sub-package reached by its imports (transitively)."""
    if file.name != "__init__.py":
        return [file] if file.is_file() else []
    seen: set[Path] = set()
    todo = [file.parent]
    files: list[Path] = []
    while todo:
        package = todo.pop()
        if package in seen:
            continue
        seen.add(package)
        for path in _files(package, True):
            files.append(path)
            todo.extend(_imported_packages(path) - seen)
    return files


def registered_source(factory: Any) -> str:
    """"code:<sha256>" of the agent's own module (or package) and the agent packages it imports, the shared
    agent modules and the core."""
    module = importlib.import_module(getattr(factory, "__module__", "") or "uavbench.agents")
    file = Path(getattr(module, "__file__", "") or "")
    own = _own_files(file)
    shared = _files(_AGENTS, False) + _files(_AGENTS / "configs", False) + _files(_CORE, False)
    paths = tuple(sorted({str(p.resolve()) for p in own + shared}))
    return "code:" + _digest(paths)
