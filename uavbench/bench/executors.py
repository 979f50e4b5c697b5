"""Where jobs run: `local` (a pool of worker processes), `ray` (a Ray cluster), `inline` (here).

(Third-party agents use a fourth, `split.SplitExecutor`: the agent sandboxed, the job here.)

Every executor runs `protocol.run_job` for each job and records what the job itself cannot:

- a *timeout*: a phase (building the agent, pre-training, one test task's adaptation and
  evaluation) that runs longer than `timeout_s`: the job's process is killed;
- a *crash*: the process died (a signal, `os._exit`, the kernel's OOM killer) or, on Ray, the
  worker was lost.

Either way the cell being run is recorded as failed with the reason, the job's other cells
are run in a fresh process (its pre-training is repeated) unless the job was still building
or pre-training (then all its cells fail the same way), and the other jobs go on. A cell's
record is written once, in one transaction; every restart makes progress, so a run ends.
The local and Ray executors give the same records (up to timings) for the same seeds.
"""

from __future__ import annotations

import json
import os
import selectors
import signal
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

from .progress import ProgressUI
from .protocol import Job, failure_record, run_job
from .records import RunRecord
from .store import Store

__all__ = ["EXECUTORS", "make_executor", "LocalExecutor", "RayExecutor", "InlineExecutor"]

EXECUTORS: tuple[str, ...] = ("local", "ray", "inline")
_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")


def make_executor(name: str, *, workers: int = 1, timeout_s: float = 3600.0, memory_mb: int | None = 8192,
                  address: str | None = None, log_dir: Path | None = None, threads: int = 1) -> "_Executor":
    """The executor called `name` (one of EXECUTORS)."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an int >= 1, got {workers!r}")
    if not timeout_s or timeout_s <= 0:
        raise ValueError(f"timeout_s must be > 0, got {timeout_s!r}")
    if name == "local":
        return LocalExecutor(workers, timeout_s, memory_mb, log_dir, threads)
    if name == "ray":
        return RayExecutor(workers, timeout_s, memory_mb, log_dir, threads, address=address)
    if name == "inline":
        return InlineExecutor(workers, timeout_s, memory_mb, log_dir, threads)
    raise ValueError(f"executor must be one of {EXECUTORS}, got {name!r}")


@dataclass
class _Tracker:
    """What the executor knows of one running job."""

    job: Job
    slot: int
    deadline: float
    phase: str = "start"
    index: int | None = None
    done: set[int] = field(default_factory=set)
    ended: bool = False
    started: float = field(default_factory=time.monotonic)


class _Executor:
    def __init__(self, workers: int, timeout_s: float, memory_mb: int | None, log_dir: Path | None,
                 threads: int = 1) -> None:
        self.workers = workers
        self.timeout_s = float(timeout_s)
        self.memory_mb = int(memory_mb or 0)
        self.log_dir = log_dir
        self.threads = threads

    def run(self, jobs: list[Job], store: Store, ui: ProgressUI) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    # shared bookkeeping ---------------------------------------------------------------------
    def _event(self, tr: _Tracker, event: dict[str, Any], store: Store, ui: ProgressUI, *, write: bool) -> None:
        kind = event.get("type")
        if kind == "phase":
            tr.phase, tr.index = event["phase"], event.get("index")
            if event.get("deadline"):
                tr.deadline = time.monotonic() + self.timeout_s
            ui.phase(tr.slot, tr.job.label, tr.phase, tr.index)
        elif kind == "progress":
            ui.steps(tr.slot, int(event["used"]), int(event["limit"]))
        elif kind == "record":
            if write:  # the event carries the record (inline, Ray); a local worker stored it itself
                record = event["record"]
                if not isinstance(record, RunRecord):
                    record = RunRecord.from_dict(record)
                store.add(record)
                index, status = record.index, record.status
            else:
                index, status = event["index"], event["status"]
            tr.done.add(int(index))
            ui.cell_done(status)
        elif kind == "end":
            tr.ended = True

    def _lost(self, tr: _Tracker, why: str, store: Store, ui: ProgressUI) -> Job | None:
        """Record the cells a job left unfinished; returns the job to restart, if any."""
        remaining = [c for c in tr.job.cells if c.index not in tr.done]
        if not remaining:
            return None
        elapsed = time.monotonic() - tr.started
        if tr.phase in ("start", "build", "pretrain"):
            stage = {"start": "start-up", "build": "building the agent", "pretrain": "pre-training"}[tr.phase]
            for cell in remaining:
                store.add(failure_record(tr.job, cell, "failed", f"{why} during {stage}", wall_s=elapsed),
                          replace="failed")
                ui.cell_done("failed")
            return None
        current = next((c for c in remaining if c.index == tr.index), remaining[0])
        stage = "adaptation" if tr.phase == "adapt" else "evaluation"
        store.add(failure_record(tr.job, current, "failed", f"{why} during {stage} of test task {current.index}",
                                 wall_s=elapsed), replace="failed")
        ui.cell_done("failed")
        rest = tr.job.without(tr.done | {current.index})
        return rest if rest.cells else None

    def _log_path(self, job: Job) -> Path | None:
        if self.log_dir is None:
            return None
        self.log_dir.mkdir(parents=True, exist_ok=True)
        import re

        slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", job.label).strip("_")
        return self.log_dir / f"{slug}-{job.cells[0].run_id}.log"


def _tail(path: Path | None, n: int = 300) -> str:
    if path is None or not path.exists():
        return ""
    with path.open("rb") as fh:
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        fh.seek(max(size - 4096, 0))
        text = fh.read().decode("utf-8", "replace")
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1][-n:] if lines else ""


def _exit_text(code: int | None) -> str:
    if code is None:
        return "unknown exit status"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


# ------------------------------------------------------------------------------------ inline
class InlineExecutor(_Executor):
    """Runs every job in this process, one after the other: no isolation, no timeout, no memory limit."""

    def run(self, jobs: list[Job], store: Store, ui: ProgressUI) -> None:
        for job in jobs:
            tr = _Tracker(job, 0, float("inf"))
            progress = lambda phase, used, limit: ui.steps(0, used, limit)  # noqa: E731
            for event in run_job(job, on_progress=progress, threads=self.threads):
                self._event(tr, event, store, ui, write=True)


# ------------------------------------------------------------------------------------ local
@dataclass
class _Proc:
    tracker: _Tracker
    proc: subprocess.Popen
    fd: int
    log: Path | None
    buffer: bytes = b""
    eof: bool = False


class LocalExecutor(_Executor):
    """A pool of `workers` processes; each job runs in its own `python -m uavbench.bench.worker`."""

    def _env(self) -> dict[str, str]:
        env = dict(os.environ)
        for var in _THREAD_VARS:
            env.setdefault(var, str(self.threads))
        root = str(Path(__file__).resolve().parents[2])  # the folder holding the uavbench package
        env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
        env.setdefault("PYTHONUNBUFFERED", "1")
        return env

    def _start(self, job: Job, slot: int, store: Store, sel: selectors.BaseSelector) -> _Proc:
        r, w = os.pipe()
        log_path = self._log_path(job)
        log = open(log_path, "ab") if log_path else subprocess.DEVNULL
        try:
            proc = subprocess.Popen(
                [sys.executable, "-m", "uavbench.bench.worker", str(w), str(os.getpid()), str(self.memory_mb),
                 str(self.threads)],
                stdin=subprocess.PIPE, stdout=log, stderr=subprocess.STDOUT, pass_fds=(w,), env=self._env(),
                start_new_session=True,
            )
        finally:
            os.close(w)
            if log_path:
                log.close()
        assert proc.stdin is not None
        proc.stdin.write(json.dumps({"job": job.to_dict(), "store": str(store.path)}).encode("utf-8"))
        proc.stdin.close()
        os.set_blocking(r, False)
        entry = _Proc(_Tracker(job, slot, time.monotonic() + self.timeout_s), proc, r, log_path)
        sel.register(r, selectors.EVENT_READ, entry)
        return entry

    @staticmethod
    def _kill(entry: _Proc) -> None:
        if entry.proc.poll() is None:
            try:
                os.killpg(entry.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                entry.proc.kill()
        entry.proc.wait()

    def _read(self, entry: _Proc, store: Store, ui: ProgressUI) -> None:
        while True:
            try:
                chunk = os.read(entry.fd, 65536)
            except BlockingIOError:
                break
            if not chunk:
                entry.eof = True
                break
            entry.buffer += chunk
        *lines, entry.buffer = entry.buffer.split(b"\n")
        for line in lines:
            if line.strip():
                self._event(entry.tracker, json.loads(line), store, ui, write=False)

    def run(self, jobs: list[Job], store: Store, ui: ProgressUI) -> None:
        queue: deque[Job] = deque(jobs)
        free = list(range(self.workers))
        running: list[_Proc] = []
        sel = selectors.DefaultSelector()

        def finish(entry: _Proc, why: str | None) -> None:
            if why is not None:
                self._kill(entry)
            else:
                entry.proc.wait()
            sel.unregister(entry.fd)
            os.close(entry.fd)
            running.remove(entry)
            free.append(entry.tracker.slot)
            tr = entry.tracker
            if why is None and not (tr.ended and len(tr.done) == len(tr.job.cells)):
                tail = _tail(entry.log)
                why = f"crash: the run's process died ({_exit_text(entry.proc.returncode)})" + (
                    f"; its last output: {tail}" if tail else "")
            if why is not None:
                rest = self._lost(tr, why, store, ui)
                if rest is not None:
                    queue.appendleft(rest)
            if entry.log is not None and entry.log.exists() and entry.log.stat().st_size == 0:
                entry.log.unlink()  # keep only the logs that say something

        try:
            while queue or running:
                while queue and free:
                    running.append(self._start(queue.popleft(), free.pop(0), store, sel))
                for key, _ in sel.select(timeout=0.2):
                    self._read(key.data, store, ui)
                now = time.monotonic()
                for entry in list(running):
                    if entry.eof and entry.proc.poll() is not None:
                        finish(entry, None)
                    elif entry.proc.poll() is not None and not entry.eof:
                        self._read(entry, store, ui)  # drain what it wrote before exiting
                        if entry.eof:
                            finish(entry, None)
                    elif now > entry.tracker.deadline:
                        self._read(entry, store, ui)
                        finish(entry, f"timeout: no end within {self.timeout_s:g} s")
        finally:
            for entry in list(running):
                self._kill(entry)
                try:
                    sel.unregister(entry.fd)
                    os.close(entry.fd)
                except (KeyError, OSError, ValueError):
                    pass
            sel.close()


# ------------------------------------------------------------------------------------ ray
def _ray_job(job_dict: dict[str, Any], memory_mb: int, threads: int) -> Iterator[dict[str, Any]]:
    """The body of one Ray task: the job's events, records as plain dicts (the driver stores them)."""
    for var in _THREAD_VARS:
        os.environ.setdefault(var, str(threads))
    from .worker import limit_memory

    limit_memory(memory_mb)
    job = Job.from_dict(job_dict)
    for event in run_job(job, threads=threads):
        if event["type"] == "record":
            rec = event["record"]
            yield {"type": "record", "record": rec.to_dict(), "index": rec.index, "status": rec.status}
        else:
            yield event
    yield {"type": "end"}


class RayExecutor(_Executor):
    """Jobs as Ray tasks (one CPU each, a fresh worker process per job); records are written by the driver.

    `address=None` starts a local Ray instance of `workers` CPUs bound to the loopback interface
    (no dashboard) and stops it at the end; otherwise `ray.init(address=...)` joins a cluster,
    where uavbench (and the agents' code) must be installed on every node. `memory_mb` limits
    the address space each task may add to its fresh worker's (RLIMIT_AS) when > 0, as locally.
    """

    def __init__(self, *args: Any, address: str | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.address = address

    def _init(self):
        if self.address is None and "ray" not in sys.modules:
            # A local instance on the loopback interface only (Ray's switch for laptops).
            os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        try:
            import ray
        except ImportError:
            raise ValueError("executor 'ray' needs Ray: pip install 'uavbench[ray]'") from None
        if self.address is None and not ray.is_initialized():
            try:  # Ray was imported before the switch was set: flip the constant it reads
                from ray._private import ray_constants

                ray_constants.ENABLE_RAY_CLUSTER = False
            except (ImportError, AttributeError):  # pragma: no cover - another Ray layout
                pass
        started = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
            if self.address is None:
                kwargs["num_cpus"] = self.workers
            else:
                kwargs["address"] = self.address
            ray.init(**kwargs)
            started = True
        return ray, started

    def run(self, jobs: list[Job], store: Store, ui: ProgressUI) -> None:
        ray, started = self._init()
        remote = ray.remote(num_cpus=1, max_calls=1, max_retries=0, num_returns="streaming")(_ray_job)
        queue: deque[Job] = deque(jobs)
        free = list(range(self.workers))
        running: dict[Any, _Tracker] = {}

        def stop(gen: Any, why: str | None) -> None:
            tr = running.pop(gen)
            free.append(tr.slot)
            if why is not None:
                try:
                    ray.cancel(gen, force=True)
                except Exception:  # pragma: no cover - already gone
                    pass
            elif not (tr.ended and len(tr.done) == len(tr.job.cells)):
                why = "crash: the Ray task ended early"
            if why is not None:
                rest = self._lost(tr, why, store, ui)
                if rest is not None:
                    queue.appendleft(rest)

        try:
            while queue or running:
                while queue and free:
                    job = queue.popleft()
                    gen = remote.remote(job.to_dict(), self.memory_mb, self.threads)
                    running[gen] = _Tracker(job, free.pop(0), time.monotonic() + self.timeout_s)
                ready, _ = ray.wait(list(running), num_returns=1, timeout=0.2)
                for gen in ready:
                    tr = running[gen]
                    try:
                        event = ray.get(next(gen))
                    except StopIteration:
                        stop(gen, None)
                        continue
                    except Exception as exc:  # the task raised or its worker died
                        stop(gen, f"crash: the Ray task failed ({type(exc).__name__}: {str(exc).strip()[:200]})")
                        continue
                    self._event(tr, event, store, ui, write=True)
                now = time.monotonic()
                for gen, tr in list(running.items()):
                    if now > tr.deadline:
                        stop(gen, f"timeout: no end within {self.timeout_s:g} s")
        finally:
            for gen in list(running):
                try:
                    ray.cancel(gen, force=True)
                except Exception:  # pragma: no cover
                    pass
            if started:
                ray.shutdown()
