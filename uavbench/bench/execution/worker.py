"""The process one job of the local executor runs in: `python -m uavbench.bench.execution.worker FD PPID MEMORY_MB THREADS`.

It reads `{"job": ..., "store": path}` as JSON on stdin, limits its own address space to
MEMORY_MB (0: no limit), arranges to be killed when its parent dies (Linux), runs the job
(`protocol.run_job`), writes each finished cell's record to the store itself (one transaction
each, so a record is durable the moment the cell ends) and reports its events as JSON lines on
the pipe FD. The agent's own output goes to stdout/stderr, which the executor sends to a log.
"""

from __future__ import annotations

import json
import os
import signal
import sys


def die_with_parent(parent_pid: int) -> None:
    """Ask Linux to SIGKILL this process when its parent exits; exit now if it already has."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass
    if os.getppid() != parent_pid:
        os._exit(3)


def _mapped_bytes() -> int:
    """The address space this process has mapped now (VmSize), 0 where /proc is missing."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:  # pragma: no cover - not Linux
        pass
    return 0


def limit_memory(memory_mb: int) -> None:
    """Cap the address space (RLIMIT_AS) at what is mapped now plus `memory_mb` MiB (<= 0: no cap).

    Counting from the process's current size makes the cap mean the same in a fresh local
    worker (about 0.5 GiB mapped) and in a Ray worker (several GiB of reserved arenas).
    """
    if memory_mb <= 0:
        return
    import resource

    limit = _mapped_bytes() + int(memory_mb) * 1024 * 1024
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    fd, parent_pid, memory_mb, threads = int(args[0]), int(args[1]), int(args[2]), int(args[3])
    die_with_parent(parent_pid)
    limit_memory(memory_mb)
    out = os.fdopen(fd, "w", buffering=1, encoding="utf-8")

    def send(event: dict) -> None:
        out.write(json.dumps(event) + "\n")
        out.flush()

    payload = json.loads(sys.stdin.read())
    from ..protocol.job import Job
    from ..protocol.phases import run_job
    from ..results.store import Store

    job = Job.from_dict(payload["job"])
    store = Store(payload["store"])
    progress = lambda phase, used, limit: send({"type": "progress", "phase": phase, "used": used, "limit": limit})  # noqa: E731
    for event in run_job(job, on_progress=progress, threads=threads):
        if event["type"] == "record":
            record = event["record"]
            store.add(record)
            send({"type": "record", "run_id": record.run_id, "index": record.index, "status": record.status})
        else:
            send(event)
    store.close()
    send({"type": "end"})
    out.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
