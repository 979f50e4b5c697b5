"""The bubblewrap (`bwrap`) command line that isolates an agent's process: namespaces, mounts, environment.

    >>> status = bwrap_status()                 # (True, "bubblewrap 0.8.0") or (False, why not)
    >>> argv = bwrap_argv(BwrapSpec(run_dir, disk_bytes, readable, env), [python, "-m", ...])

What the agent's process tree gets (`bwrap_argv`):

  * its own pid namespace (`--unshare-pid`, `--die-with-parent`): it sees only its own
    processes, and when the sandbox's first process ends the kernel kills every other one;
  * its own network namespace (`--unshare-net`): a loopback interface and nothing else, so no
    TCP, UDP or raw socket reaches the host, and abstract Unix sockets (per network
    namespace) are its own; its own IPC and UTS namespaces too;
  * a root file system of its own: read-only binds of what it needs (the system's /usr and
    the linker's files under /etc, the Python installation, the installed packages, uavbench,
    the agent's folder) and nothing else of the host; a new /proc (its own processes) and a
    minimal read-only /dev (null, zero, random, ...; no /dev/kmsg);
  * its run folder as the only writable place: a tmpfs of `disk_bytes` at the run folder's
    path (/tmp is a link into it, or, for a run folder under /tmp, read-only with nothing but
    the run folder's parents), plus a small /dev/shm tmpfs (`SHM_BYTES`);
  * a clean environment (`--clearenv`, then only `env`), no capabilities, a new session;
  * a seccomp filter (`--seccomp FD`, seccomp.py) where libseccomp is there: the system calls no
    agent needs (ptrace, mount, unshare, bpf, keyctl, ...) fail with EPERM.

Where the harness runs as root bwrap keeps CAP_SETUID, CAP_SETGID and CAP_SETPCAP for one
program only, util-linux's `setpriv` (`drop_argv`), the sandbox's first command: it switches to a
fresh unprivileged uid and gid (no groups), under which RLIMIT_NPROC binds (it never binds uid
0), clears the inheritable, ambient and bounding sets, and only then executes Python: no Python
code, the interpreter's start-up and the trusted boot code included, runs with a capability.
Otherwise bwrap makes a user namespace (the harness's uid, no capabilities, no further user
namespaces) and RLIMIT_NPROC, set inside, counts the sandbox's processes only.
"""

from __future__ import annotations

import functools
import os
import secrets
import shutil
import site
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

__all__ = ["BwrapSpec", "bwrap_argv", "bwrap_status", "find_bwrap", "readable_paths", "SHM_BYTES", "JOB_PATH",
           "NUMBA_SEED_PATH", "fresh_uid", "find_setpriv", "drop_argv", "privilege_drop"]

#: Size of the sandbox's /dev/shm (POSIX shared memory, multiprocessing's semaphores).
SHM_BYTES = 64 * 1024 * 1024
#: Where the sandbox sees its job file (bound read-only).
JOB_PATH = "/.uavbench-job.json"
#: Where the sandbox sees the seed of its Numba cache (bound read-only; the child copies it into its run folder).
NUMBA_SEED_PATH = "/.uavbench-numba"
#: The system folders bound read-only (those that exist), and the files of /etc the dynamic linker reads.
_SYSTEM_DIRS = ("/usr", "/bin", "/sbin", "/lib", "/lib32", "/lib64", "/libx32")
_ETC = ("/etc/ld.so.cache", "/etc/ld.so.conf", "/etc/ld.so.conf.d", "/etc/alternatives", "/etc/localtime")


@dataclass(frozen=True)
class BwrapSpec:
    """What one sandbox is made of (the paths are the host's; the sandbox sees them at the same place)."""

    run_dir: Path
    """The agent's run folder: inside, a tmpfs of `disk_bytes` at this path, the only writable place."""
    disk_bytes: int
    readable: Sequence[Path]
    """Host paths bound read-only at the same place (see `readable_paths`)."""
    env: Mapping[str, str]
    """The sandbox's whole environment."""
    binds: Sequence[tuple[Path, str]] = ()
    """More read-only binds, (host path, path in the sandbox): the job file, the seed of the Numba cache."""
    as_root: bool = field(default_factory=lambda: os.geteuid() == 0)
    """The harness is root: no user namespace; `setpriv` (drop_argv) drops to a fresh uid before Python starts."""
    seccomp_fd: int | None = None
    """A file descriptor (passed to bwrap) holding the BPF program of a seccomp filter (seccomp.py), or None."""


def find_bwrap() -> str | None:
    """The path of the `bwrap` executable, None when it is not installed."""
    return shutil.which("bwrap")


def find_setpriv() -> str | None:
    """The path of util-linux's `setpriv`, None when it is not installed."""
    return shutil.which("setpriv", path="/usr/bin:/bin:/usr/sbin:/sbin")


def drop_argv(uid: int | None, *, setpriv: str | None = None) -> list[str]:
    """The `setpriv` command that runs the rest of a command line without any capability: as `uid` (and the
    gid of that number, no supplementary groups), or, for `uid` None, as the same uid; the inheritable,
    ambient and bounding sets emptied, so that no later `execve` (even of a set-uid file, or as root) gains one."""
    exe = setpriv or find_setpriv()
    if exe is None:
        raise FileNotFoundError("setpriv (util-linux) is not installed")
    ids = [f"--reuid={uid}", f"--regid={uid}", "--clear-groups"] if uid is not None else []
    return [exe, *ids, "--inh-caps=-all", "--ambient-caps=-all", "--bounding-set=-all", "--no-new-privs", "--"]


def privilege_drop(kind: str, uid: int | None) -> tuple[list[str], str]:
    """(the command's prefix, how the sandbox's processes run, in words) for a sandbox of `kind`: bwrap as root
    becomes `uid`; the Landlock fallback as root keeps uid 0 without any capability; a non-root harness has none."""
    if uid is not None:  # bwrap_status made sure setpriv is there
        return drop_argv(uid), f"uid {uid} (setpriv, before Python starts): no capabilities"
    if os.geteuid() != 0:
        return [], f"uid {os.getuid()}" + (" in a user namespace" if kind == "bwrap" else "") + ": no capabilities"
    if find_setpriv() is not None:
        return drop_argv(None), "uid 0 without any capability (setpriv, before Python starts)"
    return [], "root with every capability: setpriv (util-linux) is not installed"


def fresh_uid() -> int:
    """An unused-looking uid (and gid) for one sandbox when the harness is root: high, random, no passwd entry."""
    return 0x40000000 + secrets.randbelow(0x3FFF0000)


def _covered(path: str, roots: Sequence[str]) -> bool:
    return any(path == r or path.startswith(r.rstrip("/") + "/") for r in roots)


def readable_paths(python: str, extra: Sequence[str | Path] = ()) -> list[Path]:
    """The host paths a sandboxed Python needs to read: its installation, the installed packages,
    uavbench itself and `extra` (the agent's folders), each once (a path under another is left out)."""
    package = Path(__file__).resolve().parents[2]
    candidates = [sys.base_prefix, sys.base_exec_prefix, sys.prefix, sys.exec_prefix,
                  str(Path(python).parent.parent), str(Path(os.path.realpath(python)).parent.parent)]
    try:
        candidates += site.getsitepackages()
    except AttributeError:  # pragma: no cover - some embedded Pythons
        pass
    user_site = site.getusersitepackages() if site.ENABLE_USER_SITE else None
    if user_site and user_site in sys.path:
        candidates.append(user_site)
    candidates += [str(package), *map(str, extra)]
    out: list[str] = []
    for c in sorted({os.path.realpath(c) if os.path.islink(c) else os.path.abspath(c) for c in candidates if c},
                    key=len):
        if os.path.exists(c) and not _covered(c, out) and not _covered(c, ["/usr"]) and c != "/":
            out.append(c)
    # a venv's bin/python is a link into the base installation: both ends are bound above
    return [Path(p) for p in out]


def _parents(path: str, made: set[str]) -> list[str]:
    """`--dir` operations (mode 0755) for the parents of `path` not made yet: bwrap would copy the host's
    modes (e.g. /root's 0700), which the sandbox's unprivileged uid could not traverse."""
    ops: list[str] = []
    parts = Path(path).parts[1:-1]
    for i in range(len(parts)):
        p = "/" + "/".join(parts[: i + 1])
        if p not in made:
            made.add(p)
            ops += ["--perms", "0755", "--dir", p]
    return ops


def bwrap_argv(spec: BwrapSpec, command: Sequence[str], *, bwrap: str | None = None) -> list[str]:
    """The full command line that runs `command` in the sandbox `spec` describes (module doc)."""
    exe = bwrap or find_bwrap()
    if exe is None:
        raise FileNotFoundError("bwrap (bubblewrap) is not installed")
    argv = [exe, "--die-with-parent", "--new-session", "--unshare-pid", "--unshare-net", "--unshare-ipc",
            "--unshare-uts", "--unshare-cgroup-try", "--hostname", "sandbox"]
    if spec.as_root:
        # for `setpriv` (the command's first program, drop_argv) only: it drops them all before Python starts
        argv += ["--cap-drop", "ALL", "--cap-add", "CAP_SETUID", "--cap-add", "CAP_SETGID", "--cap-add", "CAP_SETPCAP"]
    else:
        argv += ["--unshare-user", "--disable-userns"]
    made: set[str] = set()
    for d in _SYSTEM_DIRS:
        if os.path.islink(d):
            argv += ["--symlink", os.readlink(d), d]
        elif os.path.isdir(d):
            argv += ["--ro-bind", d, d]
    made.update(d for d in _SYSTEM_DIRS)
    for f in _ETC:
        if os.path.exists(f):
            argv += _parents(f, made) + ["--ro-bind", f, f]
    for p in spec.readable:
        argv += _parents(str(p), made) + ["--ro-bind", str(p), str(p)]
        made.add(str(p))
    argv += ["--proc", "/proc", "--dev", "/dev", "--remount-ro", "/dev",
             "--perms", "1777", "--size", str(SHM_BYTES), "--tmpfs", "/dev/shm"]
    run = str(spec.run_dir)
    argv += _parents(run, made)
    argv += ["--perms", "0777" if spec.as_root else "0700", "--size", str(int(spec.disk_bytes)), "--tmpfs", run]
    if not _covered(run, ["/tmp"]):
        argv += ["--symlink", f"{run}/tmp", "/tmp"]
    # else /tmp holds only the run folder's parents, read-only: TMPDIR (in the run folder) is where temp files go
    for src, dest in spec.binds:
        argv += _parents(dest, made) + ["--ro-bind", str(src), dest]
    argv += ["--remount-ro", "/", "--chdir", "/", "--clearenv"]
    if spec.seccomp_fd is not None:  # loaded by bwrap right before it executes the command
        argv += ["--seccomp", str(spec.seccomp_fd)]
    for key, value in spec.env.items():
        argv += ["--setenv", key, value]
    return argv + ["--", *command]


@functools.lru_cache(maxsize=4)
def bwrap_status(python: str = sys.executable) -> tuple[bool, str]:
    """(usable, what): whether bwrap can start a sandbox here (it runs a tiny one with the real options
    and Python, once per process), and its version or why not."""
    exe = find_bwrap()
    if exe is None:
        return False, "bubblewrap is not installed (Debian/Ubuntu: apt-get install bubblewrap)"
    as_root = os.geteuid() == 0
    if as_root and find_setpriv() is None:
        return False, "setpriv (util-linux) is not installed: as root it drops the uid before Python starts"
    with tempfile.TemporaryDirectory(prefix="uavbench-bwrap-probe-") as tmp:
        spec = BwrapSpec(Path(tmp) / "run", 1 << 20, readable_paths(python), {"PATH": "/usr/bin:/bin"})
        code = "import sys; sys.exit(0)"
        command = [*(drop_argv(fresh_uid()) if as_root else []), python, "-S", "-c", code]
        try:
            res = subprocess.run(bwrap_argv(spec, command, bwrap=exe), capture_output=True,
                                 timeout=60, stdin=subprocess.DEVNULL)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return False, f"bwrap could not start a sandbox: {exc}"
        if res.returncode != 0:
            text = (res.stderr or res.stdout).decode("utf-8", "replace").strip().splitlines()
            return False, f"bwrap could not start a sandbox: {text[-1] if text else f'exit code {res.returncode}'}"
        try:
            version = subprocess.run([exe, "--version"], capture_output=True, timeout=10).stdout.decode().strip()
        except (OSError, subprocess.TimeoutExpired):  # pragma: no cover
            version = "bubblewrap"
        return True, version or "bubblewrap"
