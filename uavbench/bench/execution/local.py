"""The local executor: a pool of worker processes, one job each, killed at a phase's timeout."""

from __future__ import annotations

import json
import os
import selectors
import signal
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from ..protocol.job import Job
from ..results.store import Store
from .executor import THREAD_VARS, Executor, Tracker, exit_text, log_tail
from .progress import ProgressUI

__all__ = ["LocalExecutor"]


@dataclass
class _Proc:
    tracker: Tracker
    proc: subprocess.Popen
    fd: int
    log: Path | None
    buffer: bytes = b""
    eof: bool = False


class LocalExecutor(Executor):
    """A pool of `workers` processes; each job runs in its own `python -m uavbench.bench.execution.worker`."""

    def _env(self) -> dict[str, str]:
        env = dict(os.environ)
        for var in THREAD_VARS:
            env.setdefault(var, str(self.threads))
        root = str(Path(__file__).resolve().parents[3])  # the folder holding the uavbench package
        env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
        env.setdefault("PYTHONUNBUFFERED", "1")
        return env

    def _start(self, job: Job, slot: int, store: Store, sel: selectors.BaseSelector) -> _Proc:
        r, w = os.pipe()
        log_path = self._log_path(job)
        log = open(log_path, "ab") if log_path else subprocess.DEVNULL
        try:
            proc = subprocess.Popen(
                [sys.executable, "-m", "uavbench.bench.execution.worker", str(w), str(os.getpid()), str(self.memory_mb),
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
        entry = _Proc(Tracker(job, slot, time.monotonic() + self.timeout_s), proc, r, log_path)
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
                tail = log_tail(entry.log)
                why = f"crash: the run's process died ({exit_text(entry.proc.returncode)})" + (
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
