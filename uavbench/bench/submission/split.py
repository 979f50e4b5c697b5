"""Third-party agents scored by the harness: the agent in a sandboxed process, all that makes a score here.

    >>> run = run_split("my_agent.py:MyAgent", ["uavbench/paper-v0"], "smoke", run_dir=Path("run"),
    ...                 limits=Limits(), run_timeout_s=600)
    >>> run.records, run.sandbox.status, run.load_error

`run_split` runs protocol v0 through `protocol.run_protocol` (the one implementation) with a
`SplitExecutor`: each job's agent lives in a sandboxed child of its own (`sandbox.spawn_sandboxed`,
`agent_server`), driven by a `remote.RemoteHost`. This process imports none of the agent's
code; it owns the evaluation simulator of every curve point and of the final evaluation,
checks every action, computes J and every metric, the baselines (J_random, J_bound) and the
records, and keeps them in an in-memory store the child cannot reach. Pre-training and
adaptation run in the child, metered there (best effort). A child that crashes, hangs past
the per-phase timeout or breaks the channel fails its cell (the job's other cells run in a
new child, as the local executor does); past the sandbox's wall clock every unfinished cell fails.
"""

from __future__ import annotations

import hashlib
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from ..execution.executor import Executor, Tracker
from ..protocol.loading import DescribedAgent
from ..execution.progress import ProgressUI
from ..execution.run import run_protocol
from ..protocol.job import Job, failure_record
from ..protocol.phases import run_job
from ..protocol.planning import baselines, test_indices
from .remote import AgentError, AgentProcessLost, RemoteHost
from .sandbox import (Limits, SandboxedProcess, SandboxResult, choose_sandbox, harness_dir, isolation_notes, read_tail,
                      rlimits_of, spawn_sandboxed)
from .watch import changed_paths, snapshot
from ..results.store import Store
from ..protocol.tiers import get_tier

__all__ = ["SplitExecutor", "SplitRun", "run_split"]


@dataclass
class SplitRun:
    """What `run_split` did: how the sandbox went, the run records (as dicts), a load error or None."""

    sandbox: SandboxResult
    records: list[dict[str, Any]]
    load_error: dict[str, Any] | None


class SplitExecutor(Executor):
    """Runs each job with its agent in a sandboxed process of its own (`connect()`), the protocol here.

    `first`: an already started host, used for the first job. `broken`: a reason every cell fails with
    (the agent's process was lost before any job). Lost processes are in `losses`.
    """

    def __init__(self, connect: Callable[[], RemoteHost], timeout_s: float, *, first: RemoteHost | None = None,
                 broken: str | None = None) -> None:
        super().__init__(1, timeout_s, 0, None)
        self._connect = connect
        self._first = first
        self.broken = broken
        self.losses: list[AgentProcessLost] = []

    def close(self) -> None:
        """Close the first host if no job took it (the agent's process it holds is killed)."""
        if self._first is not None:
            self._first.close()
            self._first = None

    def _fail(self, tr: Tracker, reason: str, store: Store, ui: ProgressUI) -> None:
        for cell in tr.job.cells:
            if cell.index not in tr.done:
                store.add(failure_record(tr.job, cell, "failed", reason, wall_s=time.monotonic() - tr.started),
                          replace="failed")
                ui.cell_done("failed")

    def run(self, jobs: list[Job], store: Store, ui: ProgressUI) -> None:
        queue: deque[Job] = deque(jobs)
        while queue:
            tr = Tracker(queue.popleft(), 0, time.monotonic() + self.timeout_s)
            if self.broken is not None:
                self._fail(tr, self.broken, store, ui)
                continue
            host: RemoteHost | None = None
            try:
                host, self._first = self._first or self._connect(), None
                host.phase_deadline = tr.deadline
                progress = lambda phase, used, limit: ui.steps(0, used, limit)  # noqa: E731
                for event in run_job(tr.job, on_progress=progress, threads=1, host=host):
                    if event.get("type") == "record":  # no cell is filed from a sandbox past its memory cap
                        host.check_memory()
                    self._event(tr, event, store, ui, write=True)
                    host.phase_deadline = tr.deadline
            except AgentProcessLost as lost:  # before the harness's own faults: it is an Exception too
                self.losses.append(lost)
                if lost.wall:  # the sandbox's time is up: nothing more runs
                    self.broken = lost.reason
                    self._fail(tr, lost.reason, store, ui)
                    continue
                rest = self._lost(tr, lost.reason, store, ui)
                if rest is not None:
                    queue.appendleft(rest)
            except Exception as exc:  # a fault of the harness's own (never the agent's): file it, go on
                from ..protocol.host import one_line

                self._fail(tr, f"harness error: {one_line(exc)}", store, ui)
            finally:
                if host is not None:
                    host.close()


def _file_source(ref: str, run_dir: Path) -> tuple[str, str] | None:
    """(source, class name) of a 'file.py:Class' reference, hashed here (the child is not asked)."""
    left, _, attr = ref.rpartition(":")
    if not (left.endswith(".py") or "/" in left or "\\" in left):
        return None
    path = (run_dir / Path(left).expanduser()).resolve()
    return ("sha256:" + hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else ""), attr


def _agent_folders(ref: str, run_dir: Path, extra_paths: Sequence[str]) -> list[str]:
    """The host folders the agent's code is read from, to bind read-only into a bwrap sandbox: a file
    reference's folder, or the top-level package (or module) of a 'package.module:Class' on the path."""
    import sys
    from importlib.machinery import PathFinder

    left, _, _ = ref.rpartition(":")
    if not left:
        return []
    if left.endswith(".py") or "/" in left or "\\" in left:
        return [str((run_dir / Path(left).expanduser()).resolve().parent)]
    try:
        spec = PathFinder.find_spec(left.split(".")[0], [*extra_paths, *sys.path])
    except (ImportError, ValueError):
        return []
    if spec is None:
        return []
    if spec.submodule_search_locations:
        return [str(Path(p).resolve()) for p in spec.submodule_search_locations]
    return [str(Path(spec.origin).resolve())] if spec.origin and Path(spec.origin).is_file() else []


def _described(ref: str, info: dict[str, Any] | None, run_dir: Path) -> DescribedAgent:
    """The agent as planned here: the child's description, with what this process can check itself."""
    info = info or {}
    file = _file_source(ref, run_dir)
    kind = "file" if file is not None else str(info.get("kind") or ("module" if ":" in ref else "registered"))
    source = file[0] if file is not None else str(info.get("source") or "")
    name = str(info.get("name") or (file[1] if file is not None else ref.rpartition(":")[2] or ref))
    return DescribedAgent.of(ref, kind, source, str(info.get("load_ref") or ref), name, bool(info.get("privileged")))


def _warm_baselines(db: Store, tasks: Sequence[str], tier_name: str, seeds: Sequence[int] | None,
                    indices: Sequence[int] | None) -> None:
    """J_random and J_bound of every planned cell, computed here before the agent's clock starts."""
    tier = get_tier(tier_name)
    for task_id in tasks:
        for seed in (range(tier.seeds) if seeds is None else seeds):
            for index in test_indices(task_id, tier, indices):
                baselines(db, task_id, index, int(seed), tier.eval_episodes)


def run_split(agent_ref: str, tasks: Sequence[str], tier: str, *, run_dir: Path, limits: Limits,
              run_timeout_s: float, seeds: Sequence[int] | None = None, indices: Sequence[int] | None = None,
              extra_paths: Sequence[str] = (), watch: Sequence[Path] = (), landlock: bool = True,
              sandbox: str = "auto") -> SplitRun:
    """Run protocol v0 on `agent_ref` with the agent sandboxed in `run_dir` (its cwd) and everything else here.

    `limits`: each child's memory and CPU limits and the wall clock of the whole run (from the
    first child's start); `run_timeout_s`: the per-phase timeout. `watch`: paths outside
    `run_dir` that must not change (`sandbox.outside_writes`). `sandbox`: "auto", "bwrap" or
    "landlock" (`sandbox.choose_sandbox`; which one ran is in the result's `enforcement["sandbox"]`).
    The records are not written anywhere.
    """
    kind, note = choose_sandbox(sandbox)
    run_dir = Path(run_dir).resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    readable = _agent_folders(agent_ref, run_dir, extra_paths)
    db = Store(":memory:")
    try:
        _warm_baselines(db, tasks, tier, seeds, indices)
        before = snapshot(watch, exclude=[run_dir, harness_dir(run_dir)])
        t0 = time.monotonic()
        wall_deadline = t0 + limits.timeout_s

        children: list[SandboxedProcess] = []  # every sandbox started, for what its cgroup saw

        def connect() -> RemoteHost:
            child = spawn_sandboxed(run_dir, limits, extra_paths=extra_paths, landlock=landlock, sandbox=kind,
                                    readable=readable)
            children.append(child)
            host = RemoteHost(child, timeout_s=run_timeout_s, wall_deadline=wall_deadline, wall_s=limits.timeout_s)
            host.start()
            return host

        first: RemoteHost | None = None
        info: dict[str, Any] | None = None
        broken: str | None = None
        early: AgentProcessLost | None = None
        enforcement: dict[str, Any] = isolation_notes(kind, note, limits, None)
        try:
            first = connect()
            enforcement = {**first.enforcement, **first.child.isolation}
            enforcement.update({"fallback": note} if kind == "landlock" else {"bwrap": note})  # why, as chosen here
            info = first.describe(agent_ref)
        except AgentError as exc:
            assert first is not None
            first.close()
            error = {"stage": "load", "type": exc.type_name, "message": str(exc), "traceback": exc.remote_traceback}
            after = snapshot(watch, exclude=[run_dir, harness_dir(run_dir)])
            result = SandboxResult("error", f"load: {exc.type_name}: {exc}", None, time.monotonic() - t0,
                                   {"error": error}, changed_paths(before, after),
                                   enforcement, read_tail(harness_dir(run_dir) / "stdout.log"),
                                   read_tail(harness_dir(run_dir) / "stderr.log"))
            return SplitRun(result, [], error)
        except AgentProcessLost as lost:
            first, early, broken = None, lost, f"{lost.reason} while loading the agent"
        executor = SplitExecutor(connect, run_timeout_s, first=first, broken=broken)
        described = _described(agent_ref, info, run_dir)
        try:
            records = run_protocol([agent_ref], list(tasks), tier, seeds=seeds, store=db, executor=executor,
                                   progress=False, indices=indices, resolve=lambda ref: described)
        finally:
            executor.close()
        wall = time.monotonic() - t0
        ended = early or next((lost for lost in executor.losses if lost.wall), None)
        status, reason = ("ok", "") if ended is None else ("timeout" if ended.wall else ended.status, ended.reason)
        enforcement.update(rlimits=rlimits_of(limits), wall_clock_s=limits.timeout_s)
        if any(c.memory for c in children):  # what each sandbox's cgroup saw (its peak is the kernel's own count)
            enforcement["cgroups"] = [c.memory for c in children]
        output = {"agent": info or {"name": described.name, "privileged": described.privileged},
                  "lost": [lost.reason for lost in executor.losses]}
        after = snapshot(watch, exclude=[run_dir, harness_dir(run_dir)])
        result = SandboxResult(status, reason, None, wall, output, changed_paths(before, after), enforcement,
                               read_tail(harness_dir(run_dir) / "stdout.log"),
                                   read_tail(harness_dir(run_dir) / "stderr.log"))
        return SplitRun(result, [r.to_dict() for r in records], None)
    finally:
        db.close()
