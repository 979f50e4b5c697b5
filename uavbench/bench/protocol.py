"""Protocol v0: pre-train, adapt (with its learning curve), evaluate; `run_protocol`, the entry point.

    >>> from uavbench.bench import run_protocol
    >>> records = run_protocol(["random", "greedy-max-aoi"], ["uavbench/paper-v0"], tier="smoke")

A *cell* is (agent, task variant, test index, seed); a *job* is the cells of one (agent,
variant, seed): the agent is pre-trained once on the variant's train tasks and a fresh copy
of it is adapted and evaluated on each test task (docs/protocol.md). `run_job` runs one job
with its agent in a host (host.py: this process, or a sandboxed process of its own for
third-party code, remote.py) and yields its events; the executors (executors.py, split.py)
decide where jobs run and record what they saw from outside (timeouts, crashed processes).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator

import numpy as np

from ..agents.evaluate import EvalResult, evaluate, task_bound
from ..agents.random_agent import RandomAgent
from .budget import BudgetExceeded
from .host import AgentHost, LocalHost, TrainTasks, one_line, tb_tail
from .loading import AgentFactory, DescribedAgent, load_agent
from .records import (PROTOCOL, RunRecord, cell_config, config_hash, eval_seed, git_commit, manifest_hash,
                      package_versions, run_id_of, utc_now)
from .store import DEFAULT_STORE, Store
from .tiers import Tier, get_tier

if TYPE_CHECKING:
    from .executors import _Executor

__all__ = ["Cell", "Job", "TrainTasks", "run_job", "run_protocol", "plan_cells", "failure_record", "not_applicable",
           "DEFAULT_TASK"]

#: The task `uavbench run` scores when none is given.
DEFAULT_TASK = "uavbench/paper-v0"


@dataclass(frozen=True)
class Cell:
    """One test task of a job, with the baselines its scores are normalised by."""

    index: int
    run_id: str
    config_hash: str
    j_random: float | None = None
    j_bound: float | None = None


@dataclass(frozen=True)
class Job:
    """The cells of one (agent, variant, seed): pre-trained once, then adapted per test task."""

    agent_ref: str
    load_ref: str
    agent_name: str
    privileged: bool
    task_id: str
    seed: int
    tier: str
    cells: tuple[Cell, ...]
    context: dict[str, Any] = field(default_factory=dict)
    """versions, git_commit, manifest_hash: recorded in every record."""
    preload: tuple[str, ...] = ()
    """Modules to import before loading the agent (where a registered name was registered)."""
    training_note: str = ""
    """The agent's `training_note` (shown on the leaderboards)."""

    @property
    def label(self) -> str:
        return f"{self.agent_name} {self.task_id.removeprefix('uavbench/')} s{self.seed}"

    def without(self, done: set[int]) -> "Job":
        """The same job less the cells whose index is in `done`."""
        return dataclasses.replace(self, cells=tuple(c for c in self.cells if c.index not in done))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Job":
        data = dict(data)
        data["cells"] = tuple(Cell(**c) for c in data["cells"])
        data["preload"] = tuple(data.get("preload", ()))
        return cls(**data)


# ------------------------------------------------------------------------------------ records
def _spec_fields(task_id: str) -> tuple[str, str]:
    from ..tasks import task_spec

    spec = task_spec(task_id)
    return spec.family, spec.variant


def _record(job: Job, cell: Cell, status: str, reason: str, *, privileged: bool | None = None,
            metrics: dict[str, Any] | None = None, curve: list[list[float]] | None = None,
            curve_used: list[int] | None = None, episodes: list[dict[str, Any]] | None = None,
            wall_s: float = 0.0, pretrain_used: int = 0, adapt_used: int = 0, timings: dict[str, float] | None = None,
            tb: str | None = None) -> RunRecord:
    tier = get_tier(job.tier)
    family, variant = _spec_fields(job.task_id)
    ctx = job.context
    base = {key: None for key in ("J", "time_avg_aoi", "time_max_aoi", "moves", "oob_moves", "zero_shot_J",
                                  "adapt_auc", "gap", "normalized")}
    base.update(J_bound=cell.j_bound, J_random=cell.j_random)
    base.update(metrics or {})
    return RunRecord(
        protocol=PROTOCOL, run_id=cell.run_id, agent=job.agent_name, agent_ref=job.agent_ref,
        privileged=job.privileged if privileged is None else bool(privileged),
        task_id=job.task_id, family=family, variant=variant, split="test", index=cell.index, seed=job.seed,
        tier=job.tier, status=status, reason=reason, metrics=base, curve=curve or [], curve_steps_used=curve_used or [],
        episodes=episodes or [], versions=dict(ctx.get("versions", {})), git_commit=ctx.get("git_commit"),
        config_hash=cell.config_hash, manifest_hash=ctx.get("manifest_hash", ""), wall_s=float(wall_s),
        pretrain_steps_used=int(pretrain_used), adapt_steps_used=int(adapt_used), created_at=utc_now(),
        eval_seed=eval_seed(job.seed),
        budgets={"pretrain_steps": tier.pretrain_steps, "adapt_steps": tier.adapt_steps,
                 "eval_episodes": tier.eval_episodes, "curve_points": tier.curve_points},
        timings=timings or {}, traceback=tb, training_note=job.training_note,
    )


def failure_record(job: Job, cell: Cell, status: str, reason: str, *, wall_s: float = 0.0) -> RunRecord:
    """The record of a cell that ended without reporting (timeout, dead process), made by the executor."""
    return _record(job, cell, status, reason, wall_s=wall_s)


# ------------------------------------------------------------------------------------ one job
def _chunk_bounds(tier: Tier) -> list[int]:
    """Cumulative adaptation allowance at the end of each chunk (curve_points - 1 chunks)."""
    if tier.curve_points < 2 or tier.adapt_steps <= 0:
        return []
    n = tier.curve_points - 1
    return [round(c * tier.adapt_steps / n) for c in range(1, n + 1)]


def _episodes(res: EvalResult) -> list[dict[str, Any]]:
    return [{"J": float(res.J[e]), "time_avg_aoi": float(res.time_avg_aoi[e]),
             "time_max_aoi": float(res.time_max_aoi[e]), "moves": int(res.moves[e]),
             "oob_moves": int(res.oob_moves[e]), "epochs": int(res.epochs[e])}
            for e in range(res.episodes)]


def score(final: EvalResult, curve: list[list[float]], adapt_steps: int, j_bound: float | None,
          j_random: float | None) -> dict[str, float | None]:
    """The metrics of a finished cell (docs/protocol.md, "Scores")."""
    j = final.mean("J")
    if len(curve) >= 2 and adapt_steps > 0:
        xs = np.array([p[0] for p in curve], dtype=float)
        ys = np.array([p[1] for p in curve], dtype=float)
        auc = float(np.sum((xs[1:] - xs[:-1]) * (ys[1:] + ys[:-1]) / 2.0) / adapt_steps)
    else:
        auc = float(curve[0][1]) if curve else j
    gap = (j - j_bound) / j_bound if j_bound is not None and j_bound > 0 else None
    normalized = None
    if j_random is not None and j_bound is not None and j_random - j_bound > 0:
        normalized = (j_random - j) / (j_random - j_bound)
    return {"J": j, "time_avg_aoi": final.mean("time_avg_aoi"), "time_max_aoi": final.mean("time_max_aoi"),
            "moves": final.mean("moves"), "oob_moves": final.mean("oob_moves"),
            "zero_shot_J": float(curve[0][1]) if curve else j, "adapt_auc": auc, "J_bound": j_bound, "gap": gap,
            "J_random": j_random, "normalized": normalized}


def _phase(name: str, index: int | None = None, *, deadline: bool = False) -> dict[str, Any]:
    return {"type": "phase", "phase": name, "index": index, "deadline": deadline}


def run_job(job: Job, *, on_progress: Callable[[str, int, int], None] | None = None,
            threads: int = 1, host: AgentHost | None = None) -> Iterator[dict[str, Any]]:
    """Run one job, its agent in `host` (default: a `LocalHost`, this process); yields {"type": "phase", ...}
    events and one {"type": "record"} per cell.

    The evaluations, scores and records are made here whatever the host. Never raises for what
    the agent does: every exception of the agent's code becomes a failed (or, for
    `BudgetExceeded`, a violation) record; only a host that loses its process raises
    (`remote.AgentProcessLost`, a BaseException). `on_progress(phase, used, limit)` reports env
    steps. A "phase" event with `deadline=True` starts a new timeout period.
    """
    tier = get_tier(job.tier)
    cells = list(job.cells)
    host = host if host is not None else LocalHost()
    job_t0 = time.perf_counter()
    yield _phase("build", deadline=True)
    try:
        host.build(job, threads)
    except (Exception, SystemExit) as exc:
        tb = tb_tail(exc)
        for cell in cells:
            yield {"type": "record", "record": _record(job, cell, "failed", f"build: {one_line(exc)}", tb=tb,
                                                       wall_s=time.perf_counter() - job_t0)}
        return
    privileged = host.privileged

    # 1. pre-training, once for the job
    yield _phase("pretrain", deadline=True)
    t0 = time.perf_counter()
    failure = host.pretrain(job.task_id, tier.pretrain_steps,
                            (lambda u, lim: on_progress("pretrain", u, lim)) if on_progress else None)
    pretrain_s = time.perf_counter() - t0
    if failure is not None:
        for cell in cells:
            yield {"type": "record", "record": _record(
                job, cell, failure[0], failure[1], privileged=privileged, tb=failure[2],
                pretrain_used=host.pretrain_used, wall_s=time.perf_counter() - job_t0,
                timings={"pretrain_s": pretrain_s})}
        return

    # 2-3. per test task: a fresh copy of the pre-trained agent, adapted, then evaluated
    for k, cell in enumerate(cells):
        yield _phase("adapt", cell.index, deadline=True)
        try:
            host.fork(last=k == len(cells) - 1)
        except (Exception, SystemExit) as exc:
            yield {"type": "record", "record": _record(
                job, cell, "failed", f"copy: the pre-trained agent cannot be deep-copied: {one_line(exc)}",
                privileged=privileged, tb=tb_tail(exc), pretrain_used=host.pretrain_used,
                timings={"pretrain_s": pretrain_s})}
            continue
        yield from _run_cell(job, cell, host, tier, privileged, pretrain_s, on_progress)


def _run_cell(job: Job, cell: Cell, host: AgentHost, tier: Tier, privileged: bool, pretrain_s: float,
              on_progress: Callable[[str, int, int], None] | None) -> Iterator[dict[str, Any]]:
    pretrain_used = host.pretrain_used
    t_cell = time.perf_counter()
    es = eval_seed(job.seed)
    curve: list[list[float]] = []
    used: list[int] = []
    times = {"pretrain_s": pretrain_s, "adapt_s": 0.0, "eval_s": 0.0}
    stage = "evaluation"

    def done(status: str, reason: str, tb: str | None = None, **extra: Any) -> dict[str, Any]:
        metrics = {"zero_shot_J": curve[0][1]} if curve else {}
        metrics.update(extra.pop("metrics", {}))
        return {"type": "record", "record": _record(
            job, cell, status, reason, privileged=privileged, metrics=metrics, curve=curve, curve_used=used,
            pretrain_used=pretrain_used, adapt_used=host.adapt_used, tb=tb, timings=times,
            wall_s=pretrain_s + time.perf_counter() - t_cell, **extra)}

    def run_eval() -> EvalResult:
        t = time.perf_counter()
        try:
            return host.evaluate(job.task_id, cell.index, tier.eval_episodes, es)
        finally:
            times["eval_s"] += time.perf_counter() - t

    try:
        host.begin_cell(job.task_id, cell.index,
                        (lambda u, lim: on_progress("adapt", u, lim)) if on_progress else None)
        yield _phase("eval", cell.index)
        stage = "evaluation (zero-shot)"
        result = run_eval()
        curve.append([0, result.mean("J")])
        used.append(0)
        bounds = _chunk_bounds(tier)
        for c, cap in enumerate(bounds, 1):
            stage = f"adapt (chunk {c} of {len(bounds)})"
            yield _phase("adapt", cell.index)
            t = time.perf_counter()
            try:
                host.adapt(cap)
            finally:
                times["adapt_s"] += time.perf_counter() - t
            if caught := host.caught():
                yield done("violation", f"{stage}: {caught} (the agent caught BudgetExceeded and went on)")
                return
            stage = f"evaluation (after chunk {c})"
            yield _phase("eval", cell.index)
            result = run_eval()
            curve.append([cap, result.mean("J")])
            used.append(host.adapt_used)
        if caught := host.caught():
            yield done("violation", f"evaluation: {caught} (the agent caught BudgetExceeded and went on)")
            return
    except BudgetExceeded as exc:
        yield done("violation", f"{stage}: {exc}")
        return
    except (Exception, SystemExit) as exc:
        yield done("failed", f"{stage}: {one_line(exc)}", tb_tail(exc))
        return
    finally:
        host.end_cell()
    metrics = score(result, curve, tier.adapt_steps, cell.j_bound, cell.j_random)
    yield done("ok", "", metrics=metrics, episodes=_episodes(result))


# ------------------------------------------------------------------------------------ planning
def _baseline_keys(task_id: str, index: int, seed: int, episodes: int) -> tuple[str, str]:
    version = package_versions()["uavbench"]
    man = manifest_hash()[:16]
    return (f"random|{PROTOCOL}|{version}|{man}|{task_id}|test|{index}|{eval_seed(seed)}|{episodes}",
            f"bound|{PROTOCOL}|{version}|{man}|{task_id}|test|{index}")


def _baselines(store: Store, task_id: str, index: int, seed: int, episodes: int) -> tuple[float, float]:
    """(J_random, J_bound) of a cell, from the store or computed (and stored) here."""
    from ..tasks import make_task

    key_random, key_bound = _baseline_keys(task_id, index, seed, episodes)
    j_random = store.baseline(key_random)
    if j_random is None:
        res = evaluate(RandomAgent(), task_id, "test", index, episodes=episodes, seed=eval_seed(seed), bound=False)
        j_random = res.mean("J")
        store.put_baseline(key_random, task_id=task_id, index=index, eval_seed=eval_seed(seed), episodes=episodes,
                           value=j_random, detail={"J": res.J.tolist()})
    j_bound = store.baseline(key_bound)
    if j_bound is None:
        task = make_task(task_id, "test", index)
        bound = task_bound(task.after, task.params, task.n_uavs)
        j_bound = float(bound.objective)
        store.put_baseline(key_bound, task_id=task_id, index=index, eval_seed=-1, episodes=0, value=j_bound,
                           detail={k: float(v) for k, v in asdict(bound).items()})
    return j_random, j_bound


def _indices(task_id: str, tier: Tier, indices: Sequence[int] | None) -> list[int]:
    from ..tasks import n_tasks

    available = n_tasks(task_id, "test")
    if indices is None:
        return list(range(min(tier.test_tasks, available)))
    out = [int(i) for i in indices]
    bad = [i for i in out if not 0 <= i < available]
    if bad:
        raise ValueError(f"test indices {bad} of {task_id} are out of range 0..{available - 1}")
    return out


def plan_cells(agent: AgentFactory | str, task_id: str, tier: Tier, seeds: Sequence[int],
               indices: Sequence[int]) -> list[tuple[int, int, str, str]]:
    """(seed, index, run_id, config_hash) of every cell of `agent` on `task_id`."""
    ref, source = (agent, "") if isinstance(agent, str) else (agent.ref, agent.source)
    out = []
    for seed in seeds:
        for index in indices:
            sha = config_hash(cell_config(agent_ref=ref, agent_source=source, task_id=task_id, index=index,
                                          seed=seed, tier=tier, manifest=manifest_hash()))
            out.append((int(seed), int(index), run_id_of(sha), sha))
    return out


def run_protocol(
    agent_refs: Sequence[str],
    task_ids: Sequence[str],
    tier: str = "quick",
    seeds: Sequence[int] | None = None,
    store: str | Path | Store = DEFAULT_STORE,
    executor: "str | _Executor" = "local",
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
    from ..tasks import task_spec
    from .executors import make_executor
    from .progress import ProgressUI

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
    per_task = {tid: _indices(tid, tier_obj, indices) for tid in task_ids}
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
                              tuple(seed_cells), context, _preload(factory),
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
            jobs = [_with_baselines(db, job, tier_obj, ui) for job in jobs]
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


def not_applicable(agent_name: str, max_uavs: int | None, task_id: str) -> str:
    """Why `agent_name` (flying at most `max_uavs` UAVs) cannot run `task_id`; "" when it can."""
    from ..tasks import task_spec

    k = task_spec(task_id).n_uavs
    if max_uavs is None or k <= max_uavs:
        return ""
    fleet = "a single-UAV agent" if max_uavs == 1 else f"it flies at most {max_uavs} UAVs"
    return f"{agent_name} is {fleet}; {task_id} has K = {k} UAVs"


def _preload(factory: AgentFactory | None) -> tuple[str, ...]:
    """The module that defines a registered agent's factory, so a fresh process registers it too."""
    if factory is None or factory.kind != "registered" or isinstance(factory, DescribedAgent):
        return ()  # a described agent is loaded by its own process, which imports what it needs
    module = getattr(factory.factory, "__module__", None)
    return (module,) if module and module != "__main__" and importlib.util.find_spec(module) else ()


def _with_baselines(db: Store, job: Job, tier: Tier, ui: Any) -> Job:
    cells = []
    for cell in job.cells:
        ui.note(f"baselines {job.task_id.removeprefix('uavbench/')} #{cell.index} s{job.seed}")
        j_random, j_bound = _baselines(db, job.task_id, cell.index, job.seed, tier.eval_episodes)
        cells.append(Cell(cell.index, cell.run_id, cell.config_hash, j_random, j_bound))
    return dataclasses.replace(job, cells=tuple(cells))
