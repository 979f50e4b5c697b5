"""Run untrusted agent code in a child process with limits: the submission sandbox.

    >>> child = spawn_sandboxed(run_dir, Limits(memory_mb=4096, timeout_s=1800))
    >>> host = RemoteHost(child, ...)      # remote.py: the harness drives the agent over child.sock
    >>> child.kind, child.isolation        # "bwrap" or "landlock", and what it arranged, in words

The child is `python -c <sandbox_boot bootstrap> JOB.json`, started in its own session; it
holds the agent only (`agent_server.py`): the protocol, the evaluation simulator, the scores
and the records stay in the harness's process (split.py). Two sandboxes (`choose_sandbox`):

  bwrap (bubblewrap, bwrap.py; where it is installed and namespaces work: the default)
    * own pid namespace: nothing outlives the sandbox; own network namespace: loopback only
      (no TCP, UDP, raw or host Unix socket reaches out; abstract sockets are its own); own
      IPC and UTS namespaces; no capabilities; a new session; a seccomp filter (seccomp.py);
    * a root file system of read-only binds (the system's /usr, the linker's /etc files,
      Python, the installed packages, uavbench, the agent's archived file or its package),
      a new /proc, a minimal read-only /dev; nothing else of the host is there;
    * the run folder is a tmpfs of `disk_mb` (the only writable place but /dev/shm, 64 MiB):
      the total size is capped, and what the agent leaves there is gone with its process;
    * a cleared environment (only the sandbox's own variables);
    * at most `max_processes` processes and threads (RLIMIT_NPROC, under an unprivileged uid:
      a fresh one when the harness is root, set by `setpriv` before Python starts, with every
      capability dropped; the harness's own in a user namespace otherwise);
  landlock (the fallback, recorded as such with the reason)
    * where the kernel has Landlock (Linux >= 5.13; checked at run time, sent in the hello):
      no file may be created, written, removed or renamed outside the run folder (except
      /dev/null-like devices and /dev/shm, which Python's multiprocessing needs), no TCP
      bind/connect (Landlock ABI >= 4), and no signal to processes outside the sandbox
      (ABI >= 6); a Landlock-restricted process cannot ptrace one outside. Reading is not
      restricted; nor are UDP, raw and Unix sockets, the number of processes, or the run
      folder's total size; a process that leaves the session can outlive it unless a cgroup holds
      the sandbox (then every process of the group is killed at the end). As root the child keeps
      uid 0 but `setpriv` takes every capability (and the bounding set) away before Python starts.

  both
    * a cgroup per sandbox (cgroup.py; v2, or v1 where only v1's controllers are there, made
      under the harness's own group as root): `memory_mb` for all its processes and its tmpfs
      files together, swap counted where the kernel allows (v1 memsw, v2 swap.max = 0), and
      `max_processes` (+2 for bwrap's own) pids. The child joins it between fork and exec, so
      everything it runs is counted; past the cap the kernel's OOM killer kills inside the
      group, and the run is filed failed, "memory limit of ... for the whole sandbox exceeded"
      (the harness checks the group's OOM kills before it files any cell of that process).
      Where no group can be made (not root, no memory controller) the record's
      `isolation["memory"]` says "not capped" and why, and so does the leaderboard;
    * a seccomp filter where libseccomp is installed (seccomp.py: ptrace, mount, unshare, setns,
      clone with namespace flags, bpf, perf_event_open, keyctl, io_uring, modules, ... fail with
      EPERM); `isolation["syscalls"]` says which, or why there is none;
    * no Python runs with a capability: as root, `setpriv` (util-linux) drops them all before
      the interpreter starts; the boot code's first line reads /proc/self/status, sent in the
      hello (`first_python`: Uid, Gid, Cap* of the sandbox's first Python process);
    * RLIMIT_AS (address space, `memory_mb`, per process): an allocation beyond it fails
      (MemoryError); RLIMIT_CPU (`cpu_s`): SIGXCPU, then SIGKILL 5 s later; RLIMIT_FSIZE
      (`file_size_mb`) and RLIMIT_CORE = 0; a wall-clock limit (`timeout_s`, kept by the
      harness): the whole session is killed;
    * stdout and stderr go through pipes into capped logs (logcap.py) in the harness's own
      folder beside the run folder (`harness_dir`): the agent never holds a file of the harness's;
    * cwd = the run folder (not on sys.path), HOME and TMPDIR (and the XDG, matplotlib and
      Numba cache folders) inside it, PYTHONDONTWRITEBYTECODE=1, umask 077; the agent's
      folders join sys.path only after the restrictions are in place;
  checked afterwards (by the caller, `snapshot` / `changed_paths`)
    * the watched folders (the leaderboard folder, the results store, the agent's file, the
      ledger) are compared before and after: a change rejects the submission.

Not enforced by either: a memory total where no cgroup can be made (then RLIMIT_AS, per
process, is all; the record says so), CPU threads (the environment asks for one per BLAS/OpenMP
pool), and the system calls the filter allows: it refuses a list, so a kernel bug in an allowed
call is still an escape. A harness killed by SIGKILL leaves its sandboxes' empty cgroups behind.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

from .cgroup import SandboxCgroup

__all__ = ["Limits", "SandboxResult", "SandboxedProcess", "spawn_sandboxed", "rlimits_of", "choose_sandbox",
           "SandboxUnavailable", "SANDBOXES", "harness_dir", "isolation_notes", "read_tail", "memory_reason"]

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
    disk_mb: int = 512
    """The total size of the run folder (bwrap: a tmpfs of this size), MiB."""
    max_processes: int = 64
    """RLIMIT_NPROC: processes and threads of the sandbox at once (bwrap only, where it binds)."""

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


# The parent side --------------------------------------------------------------------------------
#: The sandboxes `spawn_sandboxed` knows: "auto" is bwrap where it works, else landlock.
SANDBOXES = ("auto", "bwrap", "landlock")
#: An environment variable that picks the sandbox where "auto" is asked for (e.g. to try the fallback).
SANDBOX_ENV = "UAVBENCH_SANDBOX"


class SandboxUnavailable(ValueError):
    """The sandbox asked for (`sandbox="bwrap"`) cannot run here."""


def choose_sandbox(sandbox: str = "auto", python: str = sys.executable) -> tuple[str, str]:
    """(kind, note): the sandbox that will run ("bwrap" or "landlock") and, for a fallback, why.

    "auto" takes $UAVBENCH_SANDBOX when it is set, else bwrap where `bwrap_status` says it works;
    "bwrap" where it does not is a `SandboxUnavailable` error."""
    if sandbox not in SANDBOXES:
        raise ValueError(f"sandbox must be one of {SANDBOXES}, got {sandbox!r}")
    if sandbox == "auto" and os.environ.get(SANDBOX_ENV, "auto") != "auto":
        sandbox = os.environ[SANDBOX_ENV]
        if sandbox not in SANDBOXES:
            raise ValueError(f"${SANDBOX_ENV} must be one of {SANDBOXES}, got {sandbox!r}")
    if sandbox == "landlock":
        return "landlock", "chosen (sandbox='landlock')"
    if sys.platform != "linux":
        why = f"bwrap needs Linux, this is {sys.platform}"
    else:
        from .bwrap import bwrap_status

        ok, why = bwrap_status(python)
        if ok:
            return "bwrap", why
    if sandbox == "bwrap":
        raise SandboxUnavailable(f"the bwrap sandbox cannot run here: {why}")
    return "landlock", f"fallback: {why}"


def _seed_numba_cache(cache_dir: Path) -> None:
    """Copy uavbench's compiled Numba kernels into the child's own cache folder (NUMBA_CACHE_DIR), where
    Numba looks for them (`<folder name>_<sha1 of the source folder>`): the child loads them instead
    of compiling, and never writes to the package's __pycache__."""
    package = Path(__file__).resolve().parents[2]
    cache_dir.mkdir(parents=True, exist_ok=True)
    for pycache in package.glob("**/__pycache__"):
        files = [f for f in pycache.iterdir() if f.suffix in (".nbi", ".nbc")]
        if not files:
            continue
        source_dir = str(pycache.parent)
        target = cache_dir / f"{pycache.parent.name}_{hashlib.sha1(source_dir.encode()).hexdigest()}"
        target.mkdir(parents=True, exist_ok=True)
        for f in files:
            shutil.copy2(f, target / f.name)


def _child_env(run_dir: Path, python: str, *, harness_pythonpath: bool) -> dict[str, str]:
    """The child's whole environment: paths inside its run folder, one thread per pool, nothing of the harness's."""
    home, tmp = run_dir / "home", run_dir / "tmp"
    package_root = str(Path(__file__).resolve().parents[3])
    paths = [package_root]
    if harness_pythonpath and os.environ.get("PYTHONPATH"):
        paths.append(os.environ["PYTHONPATH"])
    env = {
        "PATH": os.pathsep.join(dict.fromkeys([str(Path(python).parent), "/usr/local/bin", "/usr/bin", "/bin"])),
        "HOME": str(home), "TMPDIR": str(tmp), "TMP": str(tmp), "TEMP": str(tmp),
        "XDG_CACHE_HOME": str(home / ".cache"), "XDG_CONFIG_HOME": str(home / ".config"),
        "XDG_DATA_HOME": str(home / ".local" / "share"),
        "MPLCONFIGDIR": str(tmp / "mpl"), "MPLBACKEND": "Agg", "NUMBA_CACHE_DIR": str(tmp / "numba"),
        "PYTHONPATH": os.pathsep.join(dict.fromkeys(p for p in paths if p)),
        "PYTHONDONTWRITEBYTECODE": "1", "PYTHONHASHSEED": "0", "PYTHONUNBUFFERED": "1",
        "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1",
        "LANG": "C.UTF-8",
    }
    return env




def _preexec(limits: Limits, procs_files: Sequence[str] = ()):
    """The child's set-up between fork and exec: it joins its cgroup (so that everything it runs, bwrap
    and setpriv first, is counted there), then its umask and resource limits."""
    def apply() -> None:
        import resource

        pid = str(os.getpid()).encode()
        for path in procs_files:
            fd = os.open(path, os.O_WRONLY)
            try:
                os.write(fd, pid)
            finally:
                os.close(fd)
        os.umask(0o077)
        mem = int(limits.memory_mb) * _MB
        resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        cpu = limits.cpu_limit_s
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
        fsize = int(limits.file_size_mb) * _MB
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))

    return apply


def read_tail(path: Path, n: int = 4000) -> str:
    """The last `n` bytes of a file as text ("" when it cannot be read)."""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(fh.tell() - n, 0))
            data = fh.read(n)
    except OSError:
        return ""
    return data.decode("utf-8", "replace")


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
    kind: str = "landlock"
    """Which sandbox runs it: "bwrap" or "landlock"."""
    isolation: dict[str, Any] = field(default_factory=dict)
    """What the harness arranged (recorded in the submission; the child's own hello adds Landlock's part)."""
    logs: tuple[Any, ...] = ()
    job_path: Path | None = None
    cgroup: SandboxCgroup | None = None
    """The sandbox's cgroup (cgroup.py), None where none could be made (`isolation["memory"]` says why)."""
    memory: dict[str, Any] = field(default_factory=dict)
    """What its cgroup saw, filled when it is removed: limit_mb, peak_mb, oom_kills, removed."""

    def memory_exceeded(self) -> bool:
        """Whether the kernel killed one of the sandbox's processes because the sandbox reached its memory cap."""
        if self.cgroup is not None:
            return self.cgroup.exceeded()
        return int(self.memory.get("oom_kills") or 0) > 0

    def kill(self) -> None:
        """SIGKILL the child's whole session (its own children too) and its cgroup, reap it, close the socket."""
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        self.proc.wait()
        group, self.cgroup = self.cgroup, None
        if group is not None:
            peak = group.peak_bytes()
            self.memory = {"limit_mb": group.limit_bytes // _MB,
                           "peak_mb": None if peak is None else round(peak / _MB, 1), "oom_kills": group.oom_kills(),
                           "removed": group.remove()}
        for log in self.logs:
            log.join(2.0)
        self.sock.close()
        if self.job_path is not None:
            self.job_path.unlink(missing_ok=True)

    def stderr_tail(self) -> str:
        """The end of what the child wrote to stderr (the capped log's own copy)."""
        if len(self.logs) > 1:
            return self.logs[1].tail()
        return read_tail(harness_dir(self.run_dir) / "stderr.log")

    def exit_reason(self, wait_s: float = 2.0) -> tuple[str, str]:
        """(status, reason) of a child that stopped answering: how it ended, as in `SandboxResult.status`."""
        try:
            rc = self.proc.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            self.kill()
            return "killed", "the agent's process closed its channel and was killed"
        for log in self.logs:
            log.join(2.0)
        stderr = self.stderr_tail()
        sig = -rc if rc < 0 else None
        if self.kind == "bwrap" and rc > 128 and rc - 128 in {s.value for s in signal.Signals}:
            sig = rc - 128  # bwrap's init reports its child's death by a signal as 128 + the signal
        if sig == signal.SIGXCPU:
            return "cpu", f"CPU-time limit of {self.limits.cpu_limit_s} s exceeded (RLIMIT_CPU)"
        if self.memory_exceeded():
            return "memory", memory_reason(self.limits.memory_mb)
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


def memory_reason(memory_mb: int) -> str:
    """The failure reason of a sandbox whose cgroup reached its memory cap."""
    return (f"memory limit of {memory_mb} MiB for the whole sandbox exceeded (cgroup): the kernel killed one of "
            "its processes")


def isolation_notes(kind: str, note: str, limits: Limits, uid: int | None, *, cgroup: str = "",
                    privileges: str = "") -> dict[str, Any]:
    """What the harness arranges for one child, in words (recorded in the submission's metadata).
    `cgroup`: its cgroup's description, or "not capped: why" where it has none; `privileges`: how it runs."""
    whole = {"memory": cgroup or f"not capped: {limits.memory_mb} MiB per process only (RLIMIT_AS)",
             "privileges": privileges}
    if kind == "bwrap":
        return {**whole,
            "sandbox": "bwrap", "bwrap": note,
            "processes": (f"own pid namespace (nothing outlives the sandbox); at most {limits.max_processes} "
                          f"(RLIMIT_NPROC under uid {uid if uid is not None else os.getuid()}"
                          f"{', a fresh uid: the harness runs as root' if uid is not None else ', user namespace'})"),
            "network": "none: own network namespace (loopback only; no TCP, UDP, raw or host Unix sockets)",
            "files": ("read-only binds of /usr, the linker's /etc files, Python, the installed packages, uavbench "
                      "and the agent's archived file (or package); nothing else of the host"),
            "writable": (f"only the run folder (a tmpfs of {limits.disk_mb} MiB; /tmp links into it) and /dev/shm "
                         f"(a tmpfs of {SHM_MB} MiB)"),
            "environment": "cleared; only the sandbox's own variables",
            "devices": "a minimal read-only /dev (null, zero, full, random, urandom, tty; no /dev/kmsg)",
        }
    return {
        **whole, "sandbox": "landlock", "fallback": note,
        "processes": (f"own session and cgroup: at most {limits.max_processes} (pids.max), and every process of the "
                      "cgroup is killed at the end, one that left the session too" if "pids.max" in cgroup else
                      "own session only, not capped (RLIMIT_NPROC is not set: without a user namespace it would "
                      "count every process of the harness's user); a process that leaves the session may outlive it"),
        "network": "TCP blocked where Landlock ABI >= 4; UDP, raw and Unix sockets allowed",
        "files": "reading is not restricted",
        "writable": "the run folder and /dev/shm where Landlock works (no total size cap)",
        "environment": "a minimal environment (the harness's variables are not passed, but /proc shows them)",
    }


#: The size of the sandbox's /dev/shm, MiB.
SHM_MB = 64


def spawn_sandboxed(run_dir: str | Path, limits: Limits = Limits(), *, extra_paths: Sequence[str] = (),
                    python: str = sys.executable, landlock: bool = True, sandbox: str = "auto",
                    readable: Sequence[str] = ()) -> SandboxedProcess:
    """Start an agent's process in the sandbox, its run folder `run_dir`, connected to this one by a Unix socket pair.

    `sandbox`: "bwrap" (bubblewrap: own pid, network, IPC and mount namespaces; see bwrap.py),
    "landlock" (this module's doc) or "auto" (bwrap where it works, else landlock; the choice
    and why is in `.isolation`). The child applies Landlock (unless `landlock=False`), sends a
    hello frame with what it enforced and serves the agent (`agent_server.serve`); its stdout
    and stderr go, capped (logcap.py), to `run_dir`/stdout.log and stderr.log. `extra_paths`
    (the agent's folders) are put on its sys.path once it is restricted; with bwrap, `readable` (the
    folder of the agent's archived file, or its package) is all that is bound of them, read-only,
    besides Python, the installed packages and uavbench: a folder the agent came from may hold
    anything (the leaderboard, a key file).
    """
    from .bwrap import JOB_PATH, NUMBA_SEED_PATH, BwrapSpec, bwrap_argv, fresh_uid, privilege_drop, readable_paths
    from .cgroup import make_cgroup
    from .seccomp import describe as describe_seccomp, seccomp_status, write_bpf
    from .logcap import CappedLog
    from .sandbox_boot import bootstrap_code

    kind, note = choose_sandbox(sandbox, python)
    run_dir = Path(run_dir).resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    own = harness_dir(run_dir)
    own.mkdir(mode=0o755, exist_ok=True)
    env = _child_env(run_dir, python, harness_pythonpath=kind != "bwrap")
    uid = fresh_uid() if kind == "bwrap" and os.geteuid() == 0 else None
    job: dict[str, Any] = {"kind": "agent-host", "run_dir": str(run_dir), "landlock": bool(landlock),
                           "extra_paths": [str(p) for p in extra_paths], "sandbox": kind}
    seed = own / "numba-seed"
    if not seed.is_dir():
        _seed_numba_cache(seed)
    if kind == "bwrap":
        job.update(parent_pid=None, max_processes=int(limits.max_processes), numba_seed=NUMBA_SEED_PATH)
    else:
        job.update(parent_pid=os.getpid(), numba_seed=str(seed))
    prefix, privileges = privilege_drop(kind, uid)
    command = [*prefix, python, "-c", bootstrap_code()]
    filtered, syscalls = seccomp_status()
    syscalls = describe_seccomp() if filtered else f"not filtered: {syscalls}"
    if filtered and kind == "landlock":
        job["seccomp"], syscalls = True, syscalls + " (loaded by the child before the agent is imported)"
    ours, theirs = socket.socketpair()
    job["fd"] = theirs.fileno()
    fd, name = tempfile.mkstemp(prefix="job-", suffix=".json", dir=own)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        json.dump(job, fh, indent=1, sort_keys=True)
    job_path = Path(name)
    job_path.chmod(0o644)
    bpf_fd: int | None = None
    if kind == "bwrap":
        if filtered:
            bpf = write_bpf(job_path.with_suffix(".bpf"))
            bpf_fd = os.open(bpf, os.O_RDONLY)
            bpf.unlink()
        spec = BwrapSpec(run_dir, int(limits.disk_mb) * _MB, readable_paths(python, readable), env,
                         binds=[(job_path, JOB_PATH), (seed, NUMBA_SEED_PATH)],
                         as_root=uid is not None, seccomp_fd=bpf_fd)
        argv, child_env = bwrap_argv(spec, [*command, JOB_PATH]), {"PATH": "/usr/bin:/bin"}
    else:
        argv, child_env = [*command, str(job_path)], env
    # made last before the start, so that nothing between can leave it behind
    group, why = make_cgroup(run_dir.name, memory_mb=int(limits.memory_mb), max_processes=int(limits.max_processes))
    isolation = isolation_notes(kind, note, limits, uid, privileges=privileges, cgroup=group.describe() if group else
                                f"not capped: {limits.memory_mb} MiB per process only (RLIMIT_AS); no cgroup: {why}")
    isolation["syscalls"] = syscalls
    logs = (CappedLog(own / "stdout.log"), CappedLog(own / "stderr.log"))
    try:
        proc = subprocess.Popen(argv, cwd="/", env=child_env, stdin=subprocess.DEVNULL, stdout=logs[0].write_fd,
                                stderr=logs[1].write_fd,
                                pass_fds=(theirs.fileno(),) + ((bpf_fd,) if bpf_fd is not None else ()),
                                preexec_fn=_preexec(limits, group.procs_files() if group else ()),
                                start_new_session=True)
    except BaseException:
        ours.close()
        job_path.unlink(missing_ok=True)
        if group is not None:
            group.remove()
        for log in logs:
            log.join(0.1)
        raise
    finally:
        theirs.close()
        if bpf_fd is not None:
            os.close(bpf_fd)
        for log in logs:
            log.started()
    return SandboxedProcess(proc, ours, run_dir, limits, kind=kind, isolation=isolation, logs=logs, job_path=job_path,
                            cgroup=group)


def harness_dir(run_dir: str | Path) -> Path:
    """The harness's own folder beside a run folder (`<run>.harness`): the captured logs (stdout.log,
    stderr.log), the job files and the Numba cache's seed; never inside the run folder, where the
    agent could replace a file by a link the harness would then write through."""
    run_dir = Path(run_dir).resolve()
    return run_dir.with_name(run_dir.name + ".harness")


def rlimits_of(limits: Limits) -> dict[str, Any]:
    """The resource limits every sandboxed child runs under, as recorded in a submission."""
    return {"RLIMIT_AS_mb": limits.memory_mb, "RLIMIT_CPU_s": limits.cpu_limit_s,
            "RLIMIT_FSIZE_mb": limits.file_size_mb, "RLIMIT_CORE": 0, "RLIMIT_NPROC": limits.max_processes,
            "run_folder_mb": limits.disk_mb}


def _last_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1][:300] if lines else "no message"


