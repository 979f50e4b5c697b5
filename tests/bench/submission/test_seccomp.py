"""The seccomp filter, loaded on a process of its own: what it refuses fails with EPERM, what Python, threads
and subprocesses need still works; where libseccomp is missing it says why."""

from __future__ import annotations

import platform
import subprocess
import sys
from pathlib import Path

import pytest

from uavbench.bench.submission.seccomp import REFUSED, describe, seccomp_status

OK, WHY = seccomp_status()
ROOT = str(Path(__file__).resolve().parents[3])

PROBE = """
import ctypes, os, subprocess, threading
from uavbench.bench.submission.seccomp import load_here
load_here()
libc = ctypes.CDLL(None, use_errno=True)
libc.syscall.restype = ctypes.c_long
def call(*args):
    rc = libc.syscall(*args)
    if rc == 0 and args[0] == 56:
        os._exit(0)
    return 'ok' if rc >= 0 else os.strerror(ctypes.get_errno())
out = {'unshare': call(272, 0x10000000), 'clone-newuser': call(56, 0x10000000 | 17, 0, 0, 0, 0),
       'clone3': call(435, 0, 0), 'ptrace': call(101, 16, os.getppid(), 0, 0), 'bpf': call(321, 0, 0, 0),
       'keyctl': call(250, 0, 0, 0, 0, 0)}
t = threading.Thread(target=lambda: out.update(thread='ok')); t.start(); t.join()
out['subprocess'] = subprocess.run(['/bin/true']).returncode
pid = os.fork()
if pid == 0:
    os._exit(7)
out['fork'] = os.WEXITSTATUS(os.waitpid(pid, 0)[1])
print(out)
"""


@pytest.mark.skipif(not OK or platform.machine() != "x86_64", reason=f"needs libseccomp on x86-64: {WHY}")
def test_the_filter_refuses_its_list_and_leaves_python_working():
    res = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120,
                         env={"PATH": "/usr/bin:/bin", "PYTHONPATH": ROOT})
    assert res.returncode == 0, res.stderr
    out = eval(res.stdout)  # noqa: S307 - our own probe's dict
    for name in ("unshare", "clone-newuser", "ptrace", "bpf", "keyctl"):
        assert out[name] == "Operation not permitted", out
    assert out["clone3"] == "Function not implemented", out
    assert out["thread"] == "ok" and out["subprocess"] == 0 and out["fork"] == 7, out


def test_the_record_names_what_is_refused():
    text = describe()
    assert all(name in text for name in ("ptrace", "mount", "unshare", "bpf", "perf_event_open", "keyctl"))
    assert set(REFUSED) >= {"ptrace", "mount", "unshare", "setns", "bpf", "perf_event_open", "keyctl"}
