"""Where a run comes from: the package versions, the git commit, the test manifest's hash, the time.

Every record carries them (docs/protocol.md, "The run record"); none of them is part of a
cell's config hash, so an unrelated commit resumes instead of recomputing.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
import platform
import subprocess
from functools import lru_cache
from importlib import metadata, resources
from pathlib import Path

__all__ = ["manifest_hash", "package_versions", "cpu_description", "git_commit", "utc_now"]

#: The CPU features named in a record's `versions.cpu`: those whose presence changes which float
#: kernels libraries may pick (docs/protocol.md, "Reproducibility").
_KERNEL_FLAGS = ("avx2", "fma", "avx512f", "avx512vbmi", "avx512_vnni", "avx512_bf16", "amx_tile")


@lru_cache(maxsize=1)
def manifest_hash() -> str:
    """sha256 of the shipped test manifest (uavbench/tasks/test_manifest.json)."""
    data = resources.files("uavbench.tasks").joinpath("test_manifest.json").read_bytes()
    return hashlib.sha256(data).hexdigest()


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


@lru_cache(maxsize=1)
def package_versions() -> dict[str, str]:
    """Versions of uavbench, python, numpy and, where installed, torch, numba, gymnasium (no import)."""
    from ... import __version__
    import numpy

    out = {"uavbench": __version__, "python": platform.python_version(), "numpy": numpy.__version__}
    for dist in ("torch", "numba", "gymnasium", "stable-baselines3"):
        v = _version(dist)
        if v is not None:
            out[dist] = v
    from ...numerics import PINNED

    kernels = ",".join(f"{k}={os.environ[k]}" for k in PINNED if os.environ.get(k))
    if kernels:
        out["float_kernels"] = kernels  # the pinned float kernels (uavbench/numerics.py)
    cpu = cpu_description()
    if cpu:
        out["cpu"] = cpu  # a learned run's J is a function of it too (docs/protocol.md, "Reproducibility")
    return out


@lru_cache(maxsize=1)
def cpu_description(cpuinfo: str = "/proc/cpuinfo") -> str:
    """The CPU's model name and which of `_KERNEL_FLAGS` it has, read from `cpuinfo` ("" where unreadable)."""
    model, flags = "", set()
    try:
        with open(cpuinfo, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                key = key.strip()
                if key == "model name" and not model:
                    model = " ".join(value.split())
                elif key == "flags" and not flags:
                    flags = set(value.split())
                if model and flags:
                    break
    except OSError:
        return ""
    model = model or platform.processor() or platform.machine()
    present = [f for f in _KERNEL_FLAGS if f in flags]
    return f"{model} [{' '.join(present)}]" if present else model


@lru_cache(maxsize=1)
def git_commit() -> str | None:
    """HEAD of the git checkout holding this uavbench ("+dirty" if it has changes), else None."""
    root = Path(__file__).resolve().parents[3]
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None


def utc_now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
