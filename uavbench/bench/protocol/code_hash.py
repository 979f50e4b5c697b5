"""A fingerprint of a registered agent's code, so that changed code is never resumed from old records.

`registered_source(spec)` hashes, as syntax trees without docstrings (a comment or docstring edit
changes nothing; any change of code does): the agent's spec file, the module its `path` names, the
modules and files its spec's `code` declares, every module of `uavbench.agents`, `uavbench.tasks` and
`uavbench.interop` these import (followed module by module, so editing one agent changes only the run ids
of the agents whose code reaches it; the tasks hold the lower bound and the OR-Tools glue the tour plans
with, interop the library learners), and the simulation core (`uavbench.core`), whose dynamics every
score rests on. The result,
"code:<sha256>", is the `agent_source` of registered agents in every cell's config hash (docs/protocol.md).
"""

from __future__ import annotations

import ast
import hashlib
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = ["registered_source", "normalized_source", "agent_files"]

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


@lru_cache(maxsize=256)
def _digest(paths: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for name in paths:
        path = Path(name)
        h.update(str(path.relative_to(_AGENTS.parent)).encode() + b"\0")
        h.update(normalized_source(path) + b"\0")
    return h.hexdigest()


#: The floors whose modules are followed import by import (the core is hashed whole, the env faces not at all);
#: an agent's own module may lie in `agents` or `interop` (the library learners).
_FOLLOWED = ("agents", "tasks", "interop")


def _followed_parts(dotted: str) -> list[str] | None:
    """`uavbench.agents.x.y` -> ["agents", "x", "y"]; None for a module outside the followed floors."""
    parts = dotted.split(".")
    return parts[1:] if len(parts) > 2 and parts[0] == "uavbench" and parts[1] in _FOLLOWED else None


def _package_parts(path: Path) -> list[str]:
    """The dotted parts (below `uavbench`) of the package that holds the file `path`."""
    return list(path.parent.relative_to(_AGENTS.parent).parts)


def _followed_file(parts: list[str]) -> Path | None:
    """The file of the module `uavbench.<parts>` when it lies in a followed floor below its `__init__`, else None."""
    if len(parts) < 2 or parts[0] not in _FOLLOWED:
        return None
    base = _AGENTS.parent.joinpath(*parts)
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


@lru_cache(maxsize=1024)
def _imports(path: Path) -> frozenset[Path]:
    """The files of the `uavbench.agents` and `uavbench.tasks` modules that `path` imports (relative or absolute,
    anywhere in it): the agents' own code, and what moved to the tasks (the lower bound, the OR-Tools glue)."""
    try:
        tree = ast.parse(path.read_bytes())
    except (SyntaxError, OSError):
        return frozenset()
    found: set[Path] = set()
    for node in ast.walk(tree):
        targets: list[list[str]] = []
        if isinstance(node, ast.ImportFrom):
            if node.level:
                package = _package_parts(path)
                if node.level - 1 > len(package):
                    continue  # above uavbench
                base = package[:len(package) - (node.level - 1)] + (node.module.split(".") if node.module else [])
            else:
                parts = (node.module or "").split(".")
                if parts[0] != "uavbench":
                    continue
                base = parts[1:]
            targets.append(base)
            targets.extend(base + [alias.name] for alias in node.names)  # `from pkg import module`
        elif isinstance(node, ast.Import):
            targets.extend(a.name.split(".")[1:] for a in node.names if a.name.split(".")[0] == "uavbench")
        for parts in targets:
            for depth in range(2, len(parts) + 1):  # importing a.b runs a/__init__.py first (not the floor's own)
                file = _followed_file(parts[:depth])
                if file is not None:
                    found.add(file)
    return frozenset(found)


def agent_files(spec: Any) -> list[Path]:
    """The files of `uavbench.agents` whose code an agent's spec reaches (see the module doc), sorted."""
    roots: list[Path] = []
    own = _AGENTS / "specs" / f"{spec.name}.toml"
    if own.is_file():
        roots.append(own)
    for entry in (spec.module, *spec.code):
        parts = _followed_parts(entry)
        if parts is not None:
            roots.extend(f for f in (_followed_file(parts[:d]) for d in range(2, len(parts))) if f is not None)
            file = _followed_file(parts)
            if file is not None and file.name == "__init__.py":
                roots.extend(_files(file.parent, True))  # a declared package: all of it
            elif file is not None:
                roots.append(file)
        elif (_AGENTS / entry).is_file():
            roots.append(_AGENTS / entry)
    seen: set[Path] = set()
    todo = list(roots)
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        if path.suffix == ".py" and (path in roots or path.name != "__init__.py"):
            todo.extend(_imports(path) - seen)  # a package __init__ reached on the way is hashed, not followed
    return sorted(seen)


def registered_source(spec: Any) -> str:
    """"code:<sha256>" of what the agent's spec reaches (`agent_files`) and the core."""
    files = agent_files(spec) + _files(_CORE, True)
    paths = tuple(sorted({str(p.resolve()) for p in files}))
    return "code:" + _digest(paths)
