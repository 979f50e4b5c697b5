"""The executors' common part: a job's `Tracker`, the `Executor` base and `InlineExecutor` (jobs run here).

`Executor` turns a job's events into stored records and progress, and records what a lost job
left unfinished (executors.py says when a job is lost and what happens to its other cells).
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..protocol.job import Job, failure_record
from ..protocol.phases import run_job
from ..results.records import RunRecord
from ..results.store import Store
from .progress import ProgressUI

__all__ = ["Executor", "Tracker", "InlineExecutor", "THREAD_VARS", "log_tail", "exit_text"]

#: The thread-count variables a job's process is started with (one thread per job by default).
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")


@dataclass
class Tracker:
    """What the executor knows of one running job."""

    job: Job
    slot: int
    deadline: float
    phase: str = "start"
    index: int | None = None
    done: set[int] = field(default_factory=set)
    ended: bool = False
    started: float = field(default_factory=time.monotonic)


class Executor:
    """What every executor shares: its limits, and the bookkeeping of a job's events and of a lost job."""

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
    def _event(self, tr: Tracker, event: dict[str, Any], store: Store, ui: ProgressUI, *, write: bool) -> None:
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

    def _lost(self, tr: Tracker, why: str, store: Store, ui: ProgressUI) -> Job | None:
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


def log_tail(path: Path | None, n: int = 300) -> str:
    """The last non-empty line of a log file (at most `n` characters), or "" without one."""
    if path is None or not path.exists():
        return ""
    with path.open("rb") as fh:
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        fh.seek(max(size - 4096, 0))
        text = fh.read().decode("utf-8", "replace")
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1][-n:] if lines else ""


def exit_text(code: int | None) -> str:
    """A process's exit status in words ("exit code 1", "killed by SIGKILL")."""
    if code is None:
        return "unknown exit status"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class InlineExecutor(Executor):
    """Runs every job in this process, one after the other: no isolation, no timeout, no memory limit."""

    def run(self, jobs: list[Job], store: Store, ui: ProgressUI) -> None:
        for job in jobs:
            tr = Tracker(job, 0, float("inf"))
            progress = lambda phase, used, limit: ui.steps(0, used, limit)  # noqa: E731
            for event in run_job(job, on_progress=progress, threads=self.threads):
                self._event(tr, event, store, ui, write=True)
