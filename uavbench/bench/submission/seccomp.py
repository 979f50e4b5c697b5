"""A seccomp filter for the sandbox, made with libseccomp (Debian's libseccomp2, through ctypes): the system
calls no agent needs fail with EPERM, whatever the agent's uid.

    >>> ok, why = seccomp_status()             # (True, "libseccomp 2.5.4") or (False, why not)
    >>> write_bpf(path)                        # the BPF program, for bwrap's --seccomp FD
    >>> load_here()                            # or on this process (the Landlock fallback's child)

Refused (`REFUSED`): tracing and reading other processes (ptrace, process_vm_readv/writev),
namespaces and mounts (unshare, setns, mount, umount2, pivot_root, chroot, the new mount API,
and clone with CLONE_NEWUSER or any other namespace flag; clone3 answers ENOSYS so that the C
library falls back to clone), the kernel's keyrings (keyctl, add_key, request_key), BPF,
perf_event_open, userfaultfd, io_uring, handles to files by number (open_by_handle_at,
name_to_handle_at), kernel modules, kexec, reboot, swap, acct, the clock, syslog, quotactl and
fanotify. Other architectures' system calls (a 32-bit call on x86-64) kill the process:
libseccomp's default for a foreign architecture. Everything else is allowed: the filter is a
list of what is refused, not of what is allowed, so a kernel bug in an allowed call remains.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import functools
import os
import sys
from pathlib import Path
from typing import Any

__all__ = ["REFUSED", "NAMESPACE_FLAGS", "seccomp_status", "write_bpf", "load_here", "describe"]

#: The system calls the filter refuses with EPERM.
REFUSED = (
    "ptrace", "process_vm_readv", "process_vm_writev", "kcmp",
    "unshare", "setns", "mount", "umount2", "pivot_root", "chroot", "mount_setattr", "fsopen", "fsconfig",
    "fsmount", "fspick", "move_mount", "open_tree",
    "keyctl", "add_key", "request_key", "bpf", "perf_event_open", "userfaultfd",
    "io_uring_setup", "io_uring_enter", "io_uring_register", "open_by_handle_at", "name_to_handle_at",
    "init_module", "finit_module", "delete_module", "kexec_load", "kexec_file_load", "reboot",
    "swapon", "swapoff", "acct", "settimeofday", "clock_settime", "clock_adjtime", "adjtimex", "syslog",
    "quotactl", "fanotify_init", "lookup_dcookie", "vhangup",
)
#: clone(2) flags that make a namespace: a clone with any of them is refused.
NAMESPACE_FLAGS = 0x10000000 | 0x00020000 | 0x04000000 | 0x08000000 | 0x20000000 | 0x40000000 | 0x02000000
# CLONE_NEWUSER | CLONE_NEWNS | CLONE_NEWUTS | CLONE_NEWIPC | CLONE_NEWPID | CLONE_NEWNET | CLONE_NEWCGROUP (the
# flags are clone's first argument on x86-64 and arm64; CLONE_NEWTIME only exists for clone3, refused whole)

_ALLOW = 0x7FFF0000
_SCMP_CMP_MASKED_EQ = 7


def _errno_action(code: int) -> int:
    return 0x00050000 | (code & 0xFFFF)


class _ArgCmp(ctypes.Structure):
    _fields_ = [("arg", ctypes.c_uint), ("op", ctypes.c_int), ("datum_a", ctypes.c_uint64),
                ("datum_b", ctypes.c_uint64)]


@functools.lru_cache(maxsize=1)
def _lib() -> Any:
    if sys.platform != "linux":
        raise OSError(f"seccomp needs Linux, this is {sys.platform}")
    name = ctypes.util.find_library("seccomp") or "libseccomp.so.2"
    lib = ctypes.CDLL(name, use_errno=True)
    lib.seccomp_init.restype = ctypes.c_void_p
    lib.seccomp_init.argtypes = [ctypes.c_uint32]
    lib.seccomp_release.argtypes = [ctypes.c_void_p]
    lib.seccomp_syscall_resolve_name.restype = ctypes.c_int
    lib.seccomp_syscall_resolve_name.argtypes = [ctypes.c_char_p]
    lib.seccomp_rule_add_array.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_int, ctypes.c_uint,
                                           ctypes.POINTER(_ArgCmp)]
    lib.seccomp_export_bpf.argtypes = [ctypes.c_void_p, ctypes.c_int]
    lib.seccomp_load.argtypes = [ctypes.c_void_p]
    return lib


def _rule(lib: Any, ctx: int, action: int, name: str, args: list[_ArgCmp] | None = None) -> None:
    nr = lib.seccomp_syscall_resolve_name(name.encode())
    if nr < 0:  # not a system call of this architecture (or an old libseccomp): nothing to refuse
        return
    array = (_ArgCmp * len(args))(*args) if args else None
    rc = lib.seccomp_rule_add_array(ctypes.c_void_p(ctx), action, nr, len(args or []), array)
    if rc < 0:
        raise OSError(-rc, f"seccomp_rule_add({name}): {os.strerror(-rc)}")


def _build() -> tuple[Any, int]:
    """(the library, a filter context); the caller releases the context."""
    lib = _lib()
    ctx = lib.seccomp_init(_ALLOW)
    if not ctx:
        raise OSError(errno.ENOMEM, "seccomp_init failed")
    try:
        for name in REFUSED:
            _rule(lib, ctx, _errno_action(errno.EPERM), name)
        for flag in _bits(NAMESPACE_FLAGS):  # clone(flags, ...): refused where (flags & flag) == flag
            _rule(lib, ctx, _errno_action(errno.EPERM), "clone", [_ArgCmp(0, _SCMP_CMP_MASKED_EQ, flag, flag)])
        _rule(lib, ctx, _errno_action(errno.ENOSYS), "clone3")  # its flags sit in memory a filter cannot read
    except BaseException:
        lib.seccomp_release(ctypes.c_void_p(ctx))
        raise
    return lib, ctx


def _bits(mask: int) -> list[int]:
    return [1 << i for i in range(64) if mask >> i & 1]


def write_bpf(path: str | Path) -> Path:
    """Write the filter's BPF program to `path` (what bwrap's --seccomp reads from a file descriptor)."""
    lib, ctx = _build()
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        try:
            rc = lib.seccomp_export_bpf(ctypes.c_void_p(ctx), fd)
        finally:
            os.close(fd)
        if rc < 0:
            raise OSError(-rc, f"seccomp_export_bpf: {os.strerror(-rc)}")
    finally:
        lib.seccomp_release(ctypes.c_void_p(ctx))
    return Path(path)


def load_here() -> None:
    """Apply the filter to this process and its future children (irreversible; sets no_new_privs)."""
    lib, ctx = _build()
    try:
        rc = lib.seccomp_load(ctypes.c_void_p(ctx))
        if rc < 0:
            raise OSError(-rc, f"seccomp_load: {os.strerror(-rc)}")
    finally:
        lib.seccomp_release(ctypes.c_void_p(ctx))


@functools.lru_cache(maxsize=1)
def seccomp_status() -> tuple[bool, str]:
    """(usable, what): whether a filter can be made here (libseccomp found, the filter builds), or why not."""
    try:
        lib, ctx = _build()
    except OSError as exc:
        return False, f"no seccomp filter: {exc}"
    lib.seccomp_release(ctypes.c_void_p(ctx))
    return True, "libseccomp"


def describe() -> str:
    """What the filter refuses, in words (the sandbox's record)."""
    return (f"seccomp (libseccomp): EPERM for {', '.join(REFUSED)} and clone with a namespace flag; ENOSYS for "
            "clone3; a foreign architecture's system call kills the process")
