"""Where jobs run: `local` (a pool of worker processes), `ray` (a Ray cluster), `inline` (here).

(Third-party agents use a fourth, `submission.split.SplitExecutor`: the agent sandboxed, the job here.)

Every executor runs `protocol.phases.run_job` for each job and records what the job itself cannot:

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

from pathlib import Path

from .executor import Executor, InlineExecutor
from .local import LocalExecutor
from .ray_pool import RayExecutor

__all__ = ["EXECUTORS", "make_executor", "Executor", "LocalExecutor", "RayExecutor", "InlineExecutor"]

EXECUTORS: tuple[str, ...] = ("local", "ray", "inline")


def make_executor(name: str, *, workers: int = 1, timeout_s: float = 3600.0, memory_mb: int | None = 8192,
                  address: str | None = None, log_dir: Path | None = None, threads: int = 1) -> Executor:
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
