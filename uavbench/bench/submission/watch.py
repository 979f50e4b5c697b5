"""Folders watched across a submission: snapshots of files (mtime, size) and the changes between two."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

__all__ = ["snapshot", "changed_paths"]


def snapshot(roots: Sequence[str | Path], exclude: Sequence[str | Path] = (),
             limit: int = 200_000) -> dict[str, tuple[int, int]]:
    """{path: (mtime_ns, size)} of the files under `roots` (a file root is itself), skipping `exclude`."""
    skip = [str(Path(e).resolve()) for e in exclude]
    out: dict[str, tuple[int, int]] = {}

    def excluded(p: str) -> bool:
        return any(p == s or p.startswith(s + os.sep) for s in skip)

    for root in roots:
        root = Path(root).resolve()
        if root.is_file():
            st = root.stat()
            out[str(root)] = (st.st_mtime_ns, st.st_size)
            continue
        if not root.is_dir():
            continue
        for dirpath, dirnames, filenames in os.walk(root):
            if excluded(dirpath):
                dirnames[:] = []
                continue
            dirnames[:] = [d for d in dirnames if d not in (".git", "__pycache__", ".venv")]
            for name in filenames:
                p = os.path.join(dirpath, name)
                if excluded(p):
                    continue
                try:
                    st = os.lstat(p)
                except OSError:
                    continue
                out[p] = (st.st_mtime_ns, st.st_size)
                if len(out) >= limit:
                    return out
    return out


def changed_paths(before: dict[str, tuple[int, int]], after: dict[str, tuple[int, int]]) -> list[str]:
    """The files created, changed or removed between two snapshots, as 'created|changed|removed: path'."""
    out = [f"created: {p}" for p in sorted(set(after) - set(before))]
    out += [f"changed: {p}" for p in sorted(set(after) & set(before)) if after[p] != before[p]]
    out += [f"removed: {p}" for p in sorted(set(before) - set(after))]
    return out
