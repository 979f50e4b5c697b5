"""A control group per sandbox: the kernel caps the memory and the processes of the whole sandbox.

    >>> group, note = make_cgroup("sbx-1a2b", memory_mb=4096, max_processes=64)  # None and why not, where none
    >>> group.procs_files()        # the child writes its own pid there before it executes anything
    >>> group.oom_kills(), group.peak_bytes()
    >>> group.remove()             # kills what is left in it, then removes it

RLIMIT_AS caps one process's address space; a sandbox that forks many processes could hold
many times its limit. A cgroup counts every process in it (and the pages of its tmpfs run
folder): past `memory_mb` the kernel reclaims, then its OOM killer kills a process of the
group, never one outside it. cgroup v2 (`memory.max`, `memory.swap.max` = 0, `pids.max`) where
the unified hierarchy has the memory controller, else v1 (`memory.limit_in_bytes` and
`memory.memsw.limit_in_bytes` where swap accounting is on, and the v1 pids controller). Each
group is made under the harness's own cgroup, as root (or where the hierarchy is delegated to
the harness's user); where none can be made the sandbox runs without one, and the note says why.
"""

from __future__ import annotations

import os
import re
import secrets
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["SandboxCgroup", "make_cgroup", "CGROUP_ENV", "PIDS_HEADROOM"]

#: An environment variable of the harness: "off" runs every sandbox without a cgroup (the note says so).
CGROUP_ENV = "UAVBENCH_CGROUP"
#: Processes of the sandbox that are not the agent's (bwrap's own two), added to `max_processes`.
PIDS_HEADROOM = 2
_MB = 1024 * 1024


@dataclass
class SandboxCgroup:
    """One sandbox's cgroup: its folders (one per hierarchy), what they cap, and what happened in them."""

    version: int
    """1 or 2."""
    memory_dir: Path
    pids_dir: Path | None
    """The v1 pids group (None without the v1 pids controller; in v2 the memory folder caps pids too)."""
    limit_bytes: int
    max_pids: int | None
    swap: str
    """Whether swap is counted in the limit, in words."""
    made: list[Path] = field(default_factory=list)

    def procs_files(self) -> list[str]:
        """The cgroup.procs files a process writes its pid to, to join the group (each hierarchy's)."""
        dirs = [self.memory_dir] + ([self.pids_dir] if self.pids_dir is not None else [])
        return [str(d / "cgroup.procs") for d in dirs]

    def _read(self, name: str, folder: Path | None = None) -> str:
        try:
            return ((folder or self.memory_dir) / name).read_text()
        except OSError:
            return ""

    def _field(self, name: str, key: str) -> int:
        for line in self._read(name).splitlines():
            parts = line.split()
            if len(parts) == 2 and parts[0] == key and parts[1].isdigit():
                return int(parts[1])
        return 0

    def oom_kills(self) -> int:
        """Processes of the group the kernel's OOM killer killed (v1 memory.oom_control, v2 memory.events)."""
        return self._field("memory.oom_control" if self.version == 1 else "memory.events", "oom_kill")

    def limit_hits(self) -> int:
        """How often the group's usage reached its limit (v1 memory.failcnt or memsw.failcnt, v2 memory.events
        "max"); a hit is reclaim, not yet a kill."""
        if self.version == 2:
            return self._field("memory.events", "max")
        counts = [self._read(name).strip() for name in ("memory.failcnt", "memory.memsw.failcnt")]
        return max(int(c) if c.isdigit() else 0 for c in counts)

    def exceeded(self) -> bool:
        """Whether the kernel killed a process of the group for want of memory."""
        return self.oom_kills() > 0

    def peak_bytes(self) -> int | None:
        """The group's highest memory use so far (v1 max_usage_in_bytes, v2 memory.peak; None where unknown)."""
        text = self._read("memory.max_usage_in_bytes" if self.version == 1 else "memory.peak").strip()
        return int(text) if text.isdigit() else None

    def pids(self) -> list[int]:
        """The processes in the group now."""
        out: set[int] = set()
        for path in self.procs_files():
            try:
                out.update(int(x) for x in Path(path).read_text().split() if x.isdigit())
            except OSError:
                pass
        return sorted(out)

    def kill_all(self) -> None:
        """SIGKILL every process in the group (v2: cgroup.kill where the kernel has it)."""
        kill = self.memory_dir / "cgroup.kill"
        if self.version == 2 and kill.exists():
            try:
                kill.write_text("1")
                return
            except OSError:
                pass
        for pid in self.pids():
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass

    def remove(self, wait_s: float = 5.0) -> bool:
        """Kill what is left in the group and remove its folders; False if one could not be removed."""
        deadline = time.monotonic() + wait_s
        ok = True
        for folder in reversed(self.made):
            while True:
                self.kill_all()
                try:
                    folder.rmdir()
                    break
                except FileNotFoundError:
                    break
                except OSError:
                    if time.monotonic() > deadline:
                        ok = False
                        break
                    time.sleep(0.02)
        self.made.clear()
        return ok

    def describe(self) -> str:
        """What the group caps, in words (the sandbox's record)."""
        pids = (f", at most {self.max_pids} processes and threads (pids.max)" if self.max_pids
                else ", processes not capped by it")
        return (f"cgroup v{self.version}: at most {self.limit_bytes // _MB} MiB for all of the sandbox's processes "
                f"and its tmpfs files together ({'memory.max' if self.version == 2 else 'memory.limit_in_bytes'}; "
                f"swap {self.swap}){pids}; the kernel's OOM killer acts inside the group only")


def _mounts() -> list[tuple[str, str, set[str]]]:
    """(mount point, fs type, super options) of every cgroup file system (/proc/self/mountinfo)."""
    out = []
    try:
        lines = Path("/proc/self/mountinfo").read_text().splitlines()
    except OSError:
        return []
    for line in lines:
        left, _, right = line.partition(" - ")
        fields, tail = left.split(), right.split()
        if len(fields) >= 5 and len(tail) >= 3 and tail[0] in ("cgroup", "cgroup2"):
            out.append((fields[4].replace("\\040", " "), tail[0], set(tail[2].split(","))))
    return out


def _own_paths() -> dict[str, str]:
    """The harness's own cgroup per hierarchy ("" is v2's), from /proc/self/cgroup."""
    out: dict[str, str] = {}
    try:
        lines = Path("/proc/self/cgroup").read_text().splitlines()
    except OSError:
        return out
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) == 3:
            for ctl in (parts[1].split(",") if parts[1] else [""]):
                out[ctl] = parts[2]
    return out


def _write(path: Path, value: str) -> None:
    path.write_text(value)


def _make(parent: Path, name: str, made: list[Path]) -> Path:
    folder = parent / name
    folder.mkdir(mode=0o755)
    made.append(folder)
    return folder


def _v2(mount: str, own: str, name: str, limit: int, max_pids: int) -> SandboxCgroup:
    parent = Path(mount) / own.lstrip("/")
    enabled = set((parent / "cgroup.subtree_control").read_text().split())
    if not {"memory", "pids"} <= enabled:
        # fails (EBUSY) where the harness's own group holds processes: the kernel's no-internal-process rule
        _write(parent / "cgroup.subtree_control", " ".join(f"+{c}" for c in ("memory", "pids") if c not in enabled))
    made: list[Path] = []
    folder = _make(parent, name, made)
    try:
        _write(folder / "memory.max", str(limit))
        swap = "not counted: no memory.swap.max"
        if (folder / "memory.swap.max").exists():
            _write(folder / "memory.swap.max", "0")
            swap = "none allowed (memory.swap.max = 0), so the limit is the total"
        _write(folder / "pids.max", str(max_pids))
    except BaseException:
        folder.rmdir()
        raise
    return SandboxCgroup(2, folder, None, limit, max_pids, swap, made)


def _v1(memory_mount: str, pids_mount: str | None, own: dict[str, str], name: str, limit: int,
        max_pids: int) -> SandboxCgroup:
    made: list[Path] = []
    try:
        memory = _make(Path(memory_mount) / own.get("memory", "/").lstrip("/"), name, made)
        _write(memory / "memory.limit_in_bytes", str(limit))
        swap = "not counted: swap accounting is off (no memory.memsw.limit_in_bytes)"
        if (memory / "memory.memsw.limit_in_bytes").exists():
            _write(memory / "memory.memsw.limit_in_bytes", str(limit))
            swap = "counted (memory.memsw.limit_in_bytes: memory and swap together)"
        pids = None
        if pids_mount is not None:
            pids = _make(Path(pids_mount) / own.get("pids", "/").lstrip("/"), name, made)
            _write(pids / "pids.max", str(max_pids))
    except BaseException:
        for folder in reversed(made):
            folder.rmdir()
        raise
    return SandboxCgroup(1, memory, pids, limit, max_pids if pids is not None else None, swap, made)


def make_cgroup(label: str, *, memory_mb: int, max_processes: int) -> tuple[SandboxCgroup | None, str]:
    """(the group, "") for one sandbox, capped at `memory_mb` and `max_processes` (+ PIDS_HEADROOM), or
    (None, why not) where no cgroup can be made here (not root, no memory controller, $UAVBENCH_CGROUP=off)."""
    if os.environ.get(CGROUP_ENV, "") == "off":
        return None, f"disabled (${CGROUP_ENV}=off)"
    mounts, own = _mounts(), _own_paths()
    name = f"uavbench-{re.sub(r'[^A-Za-z0-9_.-]+', '_', label)[-24:]}-{secrets.token_hex(4)}"
    limit, max_pids = int(memory_mb) * _MB, int(max_processes) + PIDS_HEADROOM
    errors: list[str] = []
    for point, kind, _ in mounts:
        if kind == "cgroup2" and "" in own:
            try:
                controllers = set((Path(point) / own[""].lstrip("/") / "cgroup.controllers").read_text().split())
            except OSError:
                continue
            if "memory" not in controllers or "pids" not in controllers:
                errors.append(f"cgroup v2 at {point} has no memory or pids controller for the harness's group")
                continue
            try:
                return _v2(point, own[""], name, limit, max_pids), ""
            except OSError as exc:
                errors.append(f"cgroup v2 at {point}: {exc.strerror or exc}")
    memory = next((p for p, kind, opts in mounts if kind == "cgroup" and "memory" in opts), None)
    pids = next((p for p, kind, opts in mounts if kind == "cgroup" and "pids" in opts), None)
    if memory is None:
        errors.append("no cgroup v1 memory controller is mounted")
    else:
        try:
            return _v1(memory, pids, own, name, limit, max_pids), ""
        except OSError as exc:
            errors.append(f"cgroup v1 at {memory}: {exc.strerror or exc}"
                          + (" (the harness is not root)" if os.geteuid() != 0 else ""))
    return None, "; ".join(errors) or "no cgroup file system is mounted"
