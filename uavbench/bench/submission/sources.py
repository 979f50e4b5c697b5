"""Where a submitted agent's source is: a file reference, a module's file, an entry point's; their sha256,
and the copy of what an agent left in its run folder (regular files only, capped)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Sequence

from .logcap import read_capped

__all__ = ["split_file_ref", "module_file", "entry_point_file", "sha256_file", "copy_regular_files"]


def split_file_ref(ref: str) -> tuple[Path, str] | None:
    """(path, attribute) of a 'path/to/file.py:Class' reference, None for other forms."""
    if ":" not in ref:
        return None
    left, _, attr = ref.rpartition(":")
    if left.endswith(".py") or "/" in left or "\\" in left:
        return Path(left).expanduser(), attr
    return None


def module_file(ref: str, extra_paths: Sequence[str]) -> Path | None:
    """The source file of a 'package.module:Class' reference, found on the path without importing
    anything (not even its parent packages: their code is the agent's, and runs only in the sandbox)."""
    import sys
    from importlib.machinery import PathFinder

    module = ref.rpartition(":")[0] if ":" in ref else ""
    if not module:
        return None
    search: list[str] | None = [*extra_paths, *sys.path]
    spec = None
    for depth, part in enumerate(module.split(".")):
        name = ".".join(module.split(".")[: depth + 1])
        if search is None:
            return None
        try:
            spec = PathFinder.find_spec(name, list(search))
        except (ImportError, ValueError):
            return None
        if spec is None:
            return None
        search = list(spec.submodule_search_locations) if spec.submodule_search_locations is not None else None
    return Path(spec.origin) if spec is not None and spec.origin and Path(spec.origin).is_file() else None


def entry_point_file(ref: str) -> tuple[Path | None, str]:
    from importlib import metadata

    from ..protocol.loading import ENTRY_POINT_GROUP

    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == ref:
            return module_file(ep.value, []), ep.value
    return None, ""


def sha256_file(path: Path) -> str:
    """sha256 hex of a file's bytes."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def copy_regular_files(src: Path, dst: Path, cap_bytes: int) -> list[str]:
    """Copy the regular files under `src` into `dst` up to `cap_bytes` in all, never following a link;
    returns what was left out. For `keep_run_dir`: what an agent left is copied as data, nothing more."""
    import stat

    left_out: list[str] = []
    room = int(cap_bytes)
    for dirpath, dirnames, filenames in os.walk(src, followlinks=False):
        left_out += [str((Path(dirpath) / d).relative_to(src)) for d in dirnames if os.path.islink(Path(dirpath) / d)]
        for fname in sorted(filenames):
            path = Path(dirpath) / fname
            try:
                st = os.lstat(path)
            except OSError:
                continue
            if not stat.S_ISREG(st.st_mode) or st.st_size > room:
                left_out.append(str(path.relative_to(src)))
                continue
            data = read_capped(path, room)
            if data is None:
                left_out.append(str(path.relative_to(src)))
                continue
            target = dst / path.relative_to(src)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
            room -= len(data)
    return left_out
