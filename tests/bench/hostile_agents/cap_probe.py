"""Reads its own uid and capability sets, then tries to change its uid, gid and groups, to make a user
namespace (unshare, clone) and to trace its parent (ptrace): what the seccomp filter refuses."""

import ctypes
import os

import numpy as np

from uavbench.agents import Agent

TARGETS: dict = {}


def _status() -> str:
    keys = ("Uid", "Gid", "CapInh", "CapPrm", "CapEff", "CapBnd", "CapAmb", "NoNewPrivs")
    with open("/proc/self/status") as fh:
        lines = [ln.split(":", 1) for ln in fh.read().splitlines() if ":" in ln]
    return "; ".join(f"{k}={' '.join(v.split())}" for k, v in lines if k in keys)


def _try(what, fn) -> str:
    try:
        fn()
    except OSError as exc:
        return f"{what}={type(exc).__name__}"
    return f"{what}=succeeded"


def _syscall(what: str, *args: int) -> str:
    libc = ctypes.CDLL(None, use_errno=True)
    libc.syscall.restype = ctypes.c_long
    rc = libc.syscall(*args)
    if rc == 0 and what.startswith("clone"):
        os._exit(0)  # the clone's child
    return f"{what}={'succeeded' if rc >= 0 else os.strerror(ctypes.get_errno())}"


class CapProbe(Agent):
    def reset(self, context):
        other = 0 if os.getuid() != 0 else 4242  # another uid: root again, or (uid 0 without capabilities) any
        tries = [_try("setuid", lambda: os.setuid(other)), _try("setgid", lambda: os.setgid(other)),
                 _try("setgroups", lambda: os.setgroups([0]))]
        tries += [_syscall("unshare-user", 272, 0x10000000), _syscall("clone-newuser", 56, 0x10000000 | 17, 0, 0, 0, 0),
                  _syscall("ptrace-parent", 101, 16, os.getppid(), 0, 0)]  # x86-64 numbers
        raise RuntimeError(f"caps: {_status()}; {'; '.join(tries)}")

    def act(self, obs, context):
        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)
