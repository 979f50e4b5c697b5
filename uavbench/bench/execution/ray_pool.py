"""The Ray executor: each job a Ray task (one CPU, a fresh worker process), its records stored by the driver."""

from __future__ import annotations

import os
import sys
import time
from collections import deque
from typing import Any, Iterator

from ..protocol.job import Job
from ..protocol.phases import run_job
from ..results.store import Store
from .executor import THREAD_VARS, Executor, Tracker
from .progress import ProgressUI

__all__ = ["RayExecutor"]


def _ray_job(job_dict: dict[str, Any], memory_mb: int, threads: int) -> Iterator[dict[str, Any]]:
    """The body of one Ray task: the job's events, records as plain dicts (the driver stores them)."""
    for var in THREAD_VARS:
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


class RayExecutor(Executor):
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
        running: dict[Any, Tracker] = {}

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
                    running[gen] = Tracker(job, free.pop(0), time.monotonic() + self.timeout_s)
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
