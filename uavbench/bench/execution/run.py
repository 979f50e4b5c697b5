"""`run_protocol`, the entry point of a benchmark run: plan the cells, skip the finished ones, run the jobs.

    >>> from uavbench.bench import run_protocol
    >>> records = run_protocol(["random", "greedy-max-aoi"], ["uavbench/paper-v0"], tier="smoke")
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Callable

from ..protocol.host import one_line
from ..protocol.job import Cell, Job, failure_record
from ..protocol.loading import AgentFactory, load_agent
from ..protocol.planning import not_applicable, plan_cells, preload_modules, test_indices, with_baselines
from ..protocol.tiers import get_tier
from ..results.provenance import git_commit, manifest_hash, package_versions
from ..results.records import RunRecord
from ..results.store import DEFAULT_STORE, Store
from .executor import Executor
from .executors import make_executor
from .progress import ProgressUI

__all__ = ["run_protocol"]

def run_protocol(
    agent_refs: Sequence[str],
    task_ids: Sequence[str],
    tier: str = "quick",
    seeds: Sequence[int] | None = None,
    store: str | Path | Store = DEFAULT_STORE,
    executor: "str | Executor" = "local",
    workers: int = 1,
    timeout_s: float = 3600.0,
    memory_mb: int | None = 8192,
    progress: bool = True,
    *,
    indices: Sequence[int] | None = None,
    address: str | None = None,
    retry_failed: bool = False,
    log_dir: str | Path | None = None,
    resolve: Callable[[str], AgentFactory] = load_agent,
) -> list[RunRecord]:
    """Run protocol v0 for every (agent, task, test index, seed) cell not in `store` yet; return all their records.

    `agent_refs`: references `load_agent` understands. `task_ids`: variants; each is scored on
    its test tasks 0..tier.test_tasks-1 (or `indices`). `seeds`: default 0..tier.seeds-1.
    `executor`: "local" (a pool of `workers` processes, each job in its own, with `timeout_s`
    per phase and `memory_mb` of address space), "ray" (`address` of a cluster, None: a local
    instance), or "inline" (this process; no timeout or memory limit, for debugging), or an
    executor object (split.SplitExecutor). `resolve` turns a reference into its factory
    (default `load_agent`; the split path passes what the agent's own process described).
    Cells already recorded are skipped (failed ones too, unless `retry_failed`).
    """
    from ...tasks import task_spec

    tier_obj = get_tier(tier)
    seeds = list(range(tier_obj.seeds)) if seeds is None else [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must not be empty")
    if not agent_refs:
        raise ValueError("give at least one agent")
    for tid in task_ids:
        task_spec(tid)  # a ValueError with close matches for an unknown id
    if not task_ids:
        raise ValueError("give at least one task id")
    per_task = {tid: test_indices(tid, tier_obj, indices) for tid in task_ids}
    context = {"versions": package_versions(), "git_commit": git_commit(), "manifest_hash": manifest_hash()}

    db = store if isinstance(store, Store) else Store(store)
    try:
        all_ids: list[str] = []
        jobs: list[Job] = []
        broken: list[RunRecord] = []
        for ref in dict.fromkeys(agent_refs):
            try:
                factory: AgentFactory | None = resolve(ref)
                load_error = ""
            except Exception as exc:  # the other agents go on
                factory, load_error = None, f"load: {one_line(exc)}"
            for tid in task_ids:
                cells = plan_cells(factory if factory is not None else ref, tid, tier_obj, seeds, per_task[tid])
                all_ids.extend(c[2] for c in cells)
                finished = db.finished([c[2] for c in cells], include_failed=not retry_failed)
                todo = [c for c in cells if c[2] not in finished]
                by_seed: dict[int, list[Cell]] = {}
                for seed, index, rid, sha in todo:
                    by_seed.setdefault(seed, []).append(Cell(index, rid, sha))
                for seed, seed_cells in by_seed.items():
                    job = Job(ref, factory.load_ref if factory else ref, factory.name if factory else ref,
                              bool(factory.privileged) if factory else False, tid, seed, tier_obj.name,
                              tuple(seed_cells), context, preload_modules(factory),
                              factory.training_note if factory else "")
                    unfit = "" if factory is None else not_applicable(factory.name, factory.max_uavs, tid)
                    if factory is None:
                        broken.extend(failure_record(job, c, "failed", load_error) for c in seed_cells)
                    elif unfit:
                        broken.extend(failure_record(job, c, "not_applicable", unfit) for c in seed_cells)
                    else:
                        jobs.append(job)
        for rec in broken:
            db.add(rec, replace="failed")
        ui = ProgressUI(sum(len(j.cells) for j in jobs), enabled=progress, slots=max(1, int(workers)))
        try:
            jobs = [with_baselines(db, job, tier_obj, ui) for job in jobs]
            if jobs:
                runner = executor if not isinstance(executor, str) else make_executor(
                    executor, workers=workers, timeout_s=timeout_s, memory_mb=memory_mb, address=address,
                    log_dir=Path(log_dir) if log_dir else db.path.parent / "logs")
                runner.run(jobs, db, ui)
        finally:
            ui.close()
        return db.records(run_ids=all_ids)
    finally:
        if not isinstance(store, Store):
            db.close()

