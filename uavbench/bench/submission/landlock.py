"""Landlock (Linux >= 5.13) through ctypes: restrict this process's writes to some folders, its TCP and its
signals; the fallback sandbox's restriction, applied in the child (child.py) before the agent is imported."""

from __future__ import annotations

import ctypes
import os
import platform
import sys
from pathlib import Path
from typing import Any, Sequence

__all__ = ["landlock_abi", "restrict_writes"]

_SYS_CREATE_RULESET, _SYS_ADD_RULE, _SYS_RESTRICT_SELF = 444, 445, 446  # the same on every Linux arch
_PR_SET_NO_NEW_PRIVS = 38
_RULE_PATH_BENEATH = 1
_FS = {  # LANDLOCK_ACCESS_FS_*
    "WRITE_FILE": 1 << 1, "REMOVE_DIR": 1 << 4, "REMOVE_FILE": 1 << 5, "MAKE_CHAR": 1 << 6, "MAKE_DIR": 1 << 7,
    "MAKE_REG": 1 << 8, "MAKE_SOCK": 1 << 9, "MAKE_FIFO": 1 << 10, "MAKE_BLOCK": 1 << 11, "MAKE_SYM": 1 << 12,
    "REFER": 1 << 13, "TRUNCATE": 1 << 14,
}
_NET_BIND_TCP, _NET_CONNECT_TCP = 1 << 0, 1 << 1
_SCOPE_SIGNAL = 1 << 1


class _RulesetAttr(ctypes.Structure):
    _fields_ = [("handled_access_fs", ctypes.c_uint64), ("handled_access_net", ctypes.c_uint64),
                ("scoped", ctypes.c_uint64)]


class _PathBeneathAttr(ctypes.Structure):
    _pack_ = 1
    _fields_ = [("allowed_access", ctypes.c_uint64), ("parent_fd", ctypes.c_int32)]


def _libc() -> Any:
    libc = ctypes.CDLL(None, use_errno=True)
    libc.syscall.restype = ctypes.c_long
    return libc


def landlock_abi() -> int:
    """The Landlock ABI version of the running kernel (0 when unavailable or not Linux)."""
    if sys.platform != "linux" or platform.machine() not in ("x86_64", "aarch64", "arm64", "riscv64"):
        return 0
    try:
        abi = _libc().syscall(_SYS_CREATE_RULESET, None, ctypes.c_size_t(0), ctypes.c_uint32(1))
    except (OSError, AttributeError):
        return 0
    return int(abi) if abi > 0 else 0


def restrict_writes(allowed_dirs: Sequence[str | Path]) -> dict[str, Any]:
    """Restrict this process and its future children with Landlock: writes only under `allowed_dirs`
    (plus device files and /dev/shm), no TCP (ABI >= 4), no signals out of the sandbox (ABI >= 6).

    Returns what was enforced ({"landlock_abi": 0} and nothing else when Landlock is missing).
    Irreversible for the process.
    """
    abi = landlock_abi()
    if abi < 1:
        return {"landlock_abi": 0, "writes": "not restricted (no Landlock)", "tcp": "allowed", "signals": "allowed"}
    fs = 0
    for name, bit in _FS.items():
        if name == "REFER" and abi < 2 or name == "TRUNCATE" and abi < 3:
            continue
        fs |= bit
    attr = _RulesetAttr(fs, (_NET_BIND_TCP | _NET_CONNECT_TCP) if abi >= 4 else 0, _SCOPE_SIGNAL if abi >= 6 else 0)
    size = 24 if abi >= 6 else 16 if abi >= 4 else 8
    libc = _libc()
    ruleset = libc.syscall(_SYS_CREATE_RULESET, ctypes.byref(attr), ctypes.c_size_t(size), ctypes.c_uint32(0))
    if ruleset < 0:
        raise OSError(ctypes.get_errno(), f"landlock_create_ruleset: {os.strerror(ctypes.get_errno())}")
    try:
        file_rights = _FS["WRITE_FILE"] | (_FS["TRUNCATE"] if abi >= 3 else 0)
        rules: list[tuple[str, int]] = [(str(Path(d).resolve()), fs) for d in allowed_dirs]
        rules += [("/dev/shm", fs), ("/dev", file_rights)]
        for path, access in rules:
            if not os.path.exists(path):
                continue
            fd = os.open(path, os.O_PATH | os.O_CLOEXEC)
            try:
                rule = _PathBeneathAttr(access if os.path.isdir(path) else access & file_rights, fd)
                if libc.syscall(_SYS_ADD_RULE, ruleset, _RULE_PATH_BENEATH, ctypes.byref(rule), 0) < 0:
                    raise OSError(ctypes.get_errno(), f"landlock_add_rule {path}: {os.strerror(ctypes.get_errno())}")
            finally:
                os.close(fd)
        if libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_SET_NO_NEW_PRIVS)")
        if libc.syscall(_SYS_RESTRICT_SELF, ruleset, 0) < 0:
            raise OSError(ctypes.get_errno(), f"landlock_restrict_self: {os.strerror(ctypes.get_errno())}")
    finally:
        os.close(ruleset)
    return {
        "landlock_abi": abi,
        "writes": f"only under {[str(Path(d).resolve()) for d in allowed_dirs]}, /dev/shm and device files",
        "tcp": "blocked" if abi >= 4 else "allowed (Landlock ABI < 4)",
        "signals": "scoped to the sandbox" if abi >= 6 else "allowed (Landlock ABI < 6)",
    }
