"""Protocol v0's phases for one job: build, pre-train, then per test task adapt (with its learning curve)
and evaluate; `run_job` yields the events and the records.

`run_job` drives the agent through an `AgentHost` (host.py: this process, or a sandboxed
process of its own for third-party code, submission/remote.py); the executors (execution/,
submission/split.py) decide where jobs run and record what they saw from outside (timeouts,
crashed processes).
"""

from __future__ import annotations

import time
from typing import Any, Callable, Iterator

from ...agents.evaluate import EvalResult
from ..results.records import eval_seed
from .budget import BudgetExceeded
from .host import AgentHost, HostLost, LocalHost, one_line, tb_tail
from .job import Cell, Job, cell_record
from .scores import chunk_bounds, episode_rows, score
from .tiers import Tier, get_tier

__all__ = ["run_job", "phase_event"]

def phase_event(name: str, index: int | None = None, *, deadline: bool = False) -> dict[str, Any]:
    """The event that says phase `name` (of test task `index`) starts; `deadline`: a new timeout period."""
    return {"type": "phase", "phase": name, "index": index, "deadline": deadline}


def run_job(job: Job, *, on_progress: Callable[[str, int, int], None] | None = None,
            threads: int = 1, host: AgentHost | None = None) -> Iterator[dict[str, Any]]:
    """Run one job, its agent in `host` (default: a `LocalHost`, this process); yields {"type": "phase", ...}
    events and one {"type": "record"} per cell.

    The evaluations, scores and records are made here whatever the host. Never raises for what
    the agent does: every exception of the agent's code becomes a failed (or, for
    `BudgetExceeded`, a violation) record; only a host that loses its process raises
    (`HostLost`, e.g. `remote.AgentProcessLost`). `on_progress(phase, used, limit)` reports env
    steps. A "phase" event with `deadline=True` starts a new timeout period.
    """
    tier = get_tier(job.tier)
    cells = list(job.cells)
    host = host if host is not None else LocalHost()
    job_t0 = time.perf_counter()
    yield phase_event("build", deadline=True)
    try:
        host.build(job, threads)
    except HostLost:
        raise
    except (Exception, SystemExit) as exc:
        tb = tb_tail(exc)
        for cell in cells:
            yield {"type": "record", "record": cell_record(job, cell, "failed", f"build: {one_line(exc)}", tb=tb,
                                                       wall_s=time.perf_counter() - job_t0)}
        return
    privileged = host.privileged

    # 1. pre-training, once for the job
    yield phase_event("pretrain", deadline=True)
    t0 = time.perf_counter()
    failure = host.pretrain(job.task_id, tier.pretrain_steps,
                            (lambda u, lim: on_progress("pretrain", u, lim)) if on_progress else None)
    pretrain_s = time.perf_counter() - t0
    if failure is not None:
        for cell in cells:
            yield {"type": "record", "record": cell_record(
                job, cell, failure[0], failure[1], privileged=privileged, tb=failure[2],
                pretrain_used=host.pretrain_used, wall_s=time.perf_counter() - job_t0,
                timings={"pretrain_s": pretrain_s})}
        return

    # 2-3. per test task: a fresh copy of the pre-trained agent, adapted, then evaluated
    for k, cell in enumerate(cells):
        yield phase_event("adapt", cell.index, deadline=True)
        try:
            host.fork(last=k == len(cells) - 1)
        except HostLost:
            raise
        except (Exception, SystemExit) as exc:
            yield {"type": "record", "record": cell_record(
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
        return {"type": "record", "record": cell_record(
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
        yield phase_event("eval", cell.index)
        stage = "evaluation (zero-shot)"
        result = run_eval()
        curve.append([0, result.mean("J")])
        used.append(0)
        bounds = chunk_bounds(tier)
        for c, cap in enumerate(bounds, 1):
            stage = f"adapt (chunk {c} of {len(bounds)})"
            yield phase_event("adapt", cell.index)
            t = time.perf_counter()
            try:
                host.adapt(cap)
            finally:
                times["adapt_s"] += time.perf_counter() - t
            if caught := host.caught():
                yield done("violation", f"{stage}: {caught} (the agent caught BudgetExceeded and went on)")
                return
            stage = f"evaluation (after chunk {c})"
            yield phase_event("eval", cell.index)
            result = run_eval()
            curve.append([cap, result.mean("J")])
            used.append(host.adapt_used)
        if caught := host.caught():
            yield done("violation", f"evaluation: {caught} (the agent caught BudgetExceeded and went on)")
            return
    except BudgetExceeded as exc:
        yield done("violation", f"{stage}: {exc}")
        return
    except HostLost:
        raise
    except (Exception, SystemExit) as exc:
        yield done("failed", f"{stage}: {one_line(exc)}", tb_tail(exc))
        return
    finally:
        host.end_cell()
    metrics = score(result, curve, tier.adapt_steps, cell.j_bound, cell.j_random)
    yield done("ok", "", metrics=metrics, episodes=episode_rows(result))

