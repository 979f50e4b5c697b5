"""Run untrusted agent code in a child process with limits: the submission sandbox.

    >>> child = spawn_sandboxed(run_dir, Limits(memory_mb=4096, timeout_s=1800))
    >>> host = RemoteHost(child, ...)      # remote.py: the harness drives the agent over child.sock

The child is `python -m uavbench.bench.sandbox JOB.json`, started in its own session; it
holds the agent only (`agent_server.py`): the protocol, the evaluation simulator, the scores
and the records stay in the harness's process (split.py). It runs with

  enforced (Linux)
    * RLIMIT_AS (address space, `memory_mb`): an allocation beyond it fails (MemoryError);
    * RLIMIT_CPU (`cpu_s`): SIGXCPU, then SIGKILL 5 s later;
    * RLIMIT_FSIZE (`file_size_mb`) and RLIMIT_CORE = 0;
    * a wall-clock limit (`timeout_s`, kept by the harness): the whole session is killed;
    * where the kernel has Landlock (Linux >= 5.13; checked at run time, sent in the hello):
      no file may be created, written, removed or renamed outside the run folder (except
      /dev/null-like devices and /dev/shm, which Python's multiprocessing needs), no TCP
      bind/connect (Landlock ABI >= 4), and no signal to processes outside the sandbox
      (ABI >= 6); a Landlock-restricted process cannot ptrace one outside. Reading is not
      restricted.
  arranged, not enforced
    * cwd = the run folder, HOME and TMPDIR (and the XDG, matplotlib and Numba cache folders)
      inside it, PYTHONDONTWRITEBYTECODE=1, umask 077, a minimal environment; it dies with
      the harness (PR_SET_PDEATHSIG);
  checked afterwards (by the caller, `snapshot` / `changed_paths`)
    * the watched folders (the leaderboard folder, the results store, the agent's folder) are
      compared before and after: a file created, changed or removed there rejects the submission.

Not enforced: the child runs as the current user (no separate uid, no container, no seccomp);
without Landlock it can write wherever that user can (only the watched folders are checked)
and, where the kernel's Yama setting allows, ptrace the harness; UDP and Unix-socket
networking are not blocked; CPU threads are not capped (the environment asks for one
thread per BLAS/OpenMP pool).
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import platform
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

__all__ = ["Limits", "SandboxResult", "SandboxedProcess", "spawn_sandboxed", "rlimits_of", "landlock_abi",
           "restrict_writes", "snapshot", "changed_paths"]

_MB = 1024 * 1024


@dataclass(frozen=True)
class Limits:
    """The resource limits of one sandboxed child process."""

    memory_mb: int = 4096
    """RLIMIT_AS: address space of the child, MiB (Python, NumPy and Numba need about 600)."""
    timeout_s: float = 3600.0
    """Wall-clock limit of the whole child, seconds."""
    cpu_s: int | None = None
    """RLIMIT_CPU, CPU seconds (default: 2 x timeout_s, so the wall clock usually decides)."""
    file_size_mb: int = 1024
    """RLIMIT_FSIZE: the largest file the child may write, MiB."""

    @property
    def cpu_limit_s(self) -> int:
        return int(self.cpu_s if self.cpu_s is not None else max(2 * self.timeout_s, 10))


@dataclass
class SandboxResult:
    """How a sandboxed child ended."""

    status: str
    """"ok", "timeout" (the wall clock), or how the agent's process was lost: "error", "cpu", "memory", "killed"."""
    reason: str
    """One line; empty when ok."""
    returncode: int | None
    """Unused since the harness drives the agent's processes (None)."""
    wall_s: float
    output: dict[str, Any] | None
    """What the agent's process described ("agent"), the processes lost ("lost"), or a load "error"."""
    outside_writes: list[str] = field(default_factory=list)
    enforcement: dict[str, Any] = field(default_factory=dict)
    stdout_tail: str = ""
    stderr_tail: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# Landlock ---------------------------------------------------------------------------------------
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


# Watching folders -------------------------------------------------------------------------------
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


# The parent side --------------------------------------------------------------------------------
def _seed_numba_cache(cache_dir: Path) -> None:
    """Copy uavbench's compiled Numba kernels into the child's own cache folder (NUMBA_CACHE_DIR), where
    Numba looks for them (`<folder name>_<sha1 of the source folder>`): the child loads them instead
    of compiling, and never writes to the package's __pycache__."""
    package = Path(__file__).resolve().parents[1]
    for pycache in package.glob("**/__pycache__"):
        files = [f for f in pycache.iterdir() if f.suffix in (".nbi", ".nbc")]
        if not files:
            continue
        source_dir = str(pycache.parent)
        target = cache_dir / f"{pycache.parent.name}_{hashlib.sha1(source_dir.encode()).hexdigest()}"
        target.mkdir(parents=True, exist_ok=True)
        for f in files:
            shutil.copy2(f, target / f.name)


def _child_env(run_dir: Path, extra_paths: Sequence[str]) -> dict[str, str]:
    home, tmp = run_dir / "home", run_dir / "tmp"
    for d in (home, tmp, tmp / "mpl", tmp / "numba", home / ".cache", home / ".config"):
        d.mkdir(parents=True, exist_ok=True)
    _seed_numba_cache(tmp / "numba")
    package_root = str(Path(__file__).resolve().parents[2])
    paths = [package_root, *extra_paths]
    if os.environ.get("PYTHONPATH"):
        paths.append(os.environ["PYTHONPATH"])
    env = {
        "PATH": os.environ.get("PATH", "/usr/bin:/bin"),
        "HOME": str(home), "TMPDIR": str(tmp), "TMP": str(tmp), "TEMP": str(tmp),
        "XDG_CACHE_HOME": str(home / ".cache"), "XDG_CONFIG_HOME": str(home / ".config"),
        "XDG_DATA_HOME": str(home / ".local" / "share"),
        "MPLCONFIGDIR": str(tmp / "mpl"), "MPLBACKEND": "Agg", "NUMBA_CACHE_DIR": str(tmp / "numba"),
        "PYTHONPATH": os.pathsep.join(dict.fromkeys(p for p in paths if p)),
        "PYTHONDONTWRITEBYTECODE": "1", "PYTHONHASHSEED": "0", "PYTHONUNBUFFERED": "1",
        "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1",
        "LANG": os.environ.get("LANG", "C.UTF-8"),
    }
    if "VIRTUAL_ENV" in os.environ:
        env["VIRTUAL_ENV"] = os.environ["VIRTUAL_ENV"]
    return env


def _preexec(limits: Limits):
    def apply() -> None:
        import resource

        os.umask(0o077)
        mem = int(limits.memory_mb) * _MB
        resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        cpu = limits.cpu_limit_s
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
        fsize = int(limits.file_size_mb) * _MB
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))

    return apply


def _tail(path: Path, n: int = 4000) -> str:
    try:
        data = path.read_bytes()
    except OSError:
        return ""
    return data[-n:].decode("utf-8", "replace")


def _memory_hint(stderr: str) -> bool:
    return "MemoryError" in stderr or "Cannot allocate memory" in stderr or "std::bad_alloc" in stderr


@dataclass
class SandboxedProcess:
    """A running sandboxed child (`spawn_sandboxed`) and the harness's end of its socket."""

    proc: subprocess.Popen
    sock: socket.socket
    run_dir: Path
    limits: Limits
    started: float = field(default_factory=time.monotonic)

    def kill(self) -> None:
        """SIGKILL the child's whole session (its own children too), reap it and close the socket."""
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        self.proc.wait()
        self.sock.close()

    def exit_reason(self, wait_s: float = 2.0) -> tuple[str, str]:
        """(status, reason) of a child that stopped answering: how it ended, as in `SandboxResult.status`."""
        try:
            rc = self.proc.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            self.kill()
            return "killed", "the agent's process closed its channel and was killed"
        stderr = _tail(self.run_dir / "stderr.log")
        sig = -rc if rc < 0 else None
        if sig == signal.SIGXCPU:
            return "cpu", f"CPU-time limit of {self.limits.cpu_limit_s} s exceeded (RLIMIT_CPU)"
        if _memory_hint(stderr):
            return "memory", f"memory limit of {self.limits.memory_mb} MiB exceeded (RLIMIT_AS): {_last_line(stderr)}"
        if sig == signal.SIGKILL:
            return "killed", ("the agent's process was killed (SIGKILL: the hard CPU limit, or the kernel's "
                              "out-of-memory killer)")
        if sig is not None:
            try:
                name = signal.Signals(sig).name
            except ValueError:
                name = f"signal {sig}"
            return "killed", f"the agent's process died (killed by {name}); its last output: {_last_line(stderr)}"
        return "error", f"the agent's process died (exit code {rc}); its last output: {_last_line(stderr)}"


def spawn_sandboxed(run_dir: str | Path, limits: Limits = Limits(), *, extra_paths: Sequence[str] = (),
                    python: str = sys.executable, landlock: bool = True) -> SandboxedProcess:
    """Start an agent's process in the sandbox, cwd `run_dir`, connected to this one by a Unix socket pair.

    The child applies Landlock, sends a hello frame with what it enforced and serves the agent
    (`agent_server.serve`); its stdout and stderr are appended to `run_dir`/stdout.log and
    stderr.log. `extra_paths` are prepended to its PYTHONPATH; `landlock=False` skips Landlock.
    """
    run_dir = Path(run_dir).resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    ours, theirs = socket.socketpair()
    job = {"kind": "agent-host", "fd": theirs.fileno(), "run_dir": str(run_dir), "landlock": bool(landlock),
           "parent_pid": os.getpid()}
    job_path = run_dir / "job.json"
    job_path.write_text(json.dumps(job, indent=1, sort_keys=True), encoding="utf-8")
    try:
        with open(run_dir / "stdout.log", "ab") as out, open(run_dir / "stderr.log", "ab") as err:
            proc = subprocess.Popen(
                [python, "-m", "uavbench.bench.sandbox", str(job_path)], cwd=run_dir,
                env=_child_env(run_dir, extra_paths), stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                pass_fds=(theirs.fileno(),), preexec_fn=_preexec(limits), start_new_session=True,
            )
    except BaseException:
        ours.close()
        raise
    finally:
        theirs.close()
    return SandboxedProcess(proc, ours, run_dir, limits)


def rlimits_of(limits: Limits) -> dict[str, Any]:
    """The resource limits every sandboxed child runs under, as recorded in a submission."""
    return {"RLIMIT_AS_mb": limits.memory_mb, "RLIMIT_CPU_s": limits.cpu_limit_s,
            "RLIMIT_FSIZE_mb": limits.file_size_mb, "RLIMIT_CORE": 0}


def _last_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1][:300] if lines else "no message"


# The child side ---------------------------------------------------------------------------------
def child_main(job_path: str) -> int:
    """The child: die with the harness, apply Landlock, then serve the agent on the inherited socket.

    A job is {"kind": "agent-host", "fd", "run_dir", "landlock", "parent_pid"} (`spawn_sandboxed`).
    Nothing of the agent's is imported before the restriction is in place.
    """
    job = json.loads(Path(job_path).read_text(encoding="utf-8"))
    if job.get("kind") != "agent-host":
        print(f"unknown job kind {job.get('kind')!r}", file=sys.stderr)
        return 2
    from .worker import _die_with_parent

    sock = socket.socket(fileno=int(job["fd"]))
    _die_with_parent(int(job["parent_pid"]))
    try:
        if job.get("landlock", True):
            enforcement = restrict_writes([job["run_dir"]])
        else:
            enforcement = {"landlock_abi": 0, "writes": "not restricted (disabled)"}
    except OSError as exc:
        enforcement = {"landlock_abi": 0, "writes": f"not restricted (Landlock failed: {exc})"}
    from .agent_server import serve
    from .channel import Channel

    return serve(Channel(sock), enforcement)


if __name__ == "__main__":
    sys.exit(child_main(sys.argv[1]))
