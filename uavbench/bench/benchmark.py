"""What `uavbench run` does, above the rooms: check the selection, resume from committed records, run
protocol v0, then keep its summary, curves and leaderboards beside the store.

    >>> run = run_benchmark(["tour", "random"], select_tasks(family="paper"), "smoke", store="runs/x.sqlite")
    >>> run.rows[0].J, run.curves["csv"], len(run.leaderboard_files)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from ..agents import list_agents
from ..tasks import families, task_spec
from .execution.progress import write_curves
from .execution.run import run_protocol
from .protocol.job import DEFAULT_TASK
from .protocol.loading import check_agent_refs
from .protocol.tiers import get_tier
from .report.leaderboard import render_leaderboard
from .results.records import RunRecord
from .results.seeding import seed_store
from .results.stats import SummaryRow, summarize

__all__ = ["BenchmarkRun", "run_benchmark", "select_tasks"]


@dataclass
class BenchmarkRun:
    """What a benchmark run left: its records, the summary rows and where its outputs were written."""

    records: list[RunRecord]
    rows: list[SummaryRow]
    out: Path
    curves: dict[str, Any]
    """{"csv": path, "tensorboard": folder or None} (execution/progress.py)."""
    leaderboard_files: list[Path] = field(default_factory=list)
    resumed: int = 0
    """Committed records copied into the store before the run (`resume_from`)."""

    @property
    def bad(self) -> list[RunRecord]:
        """The records that did not end ok (failed or violation)."""
        return [r for r in self.records if r.status in ("failed", "violation")]

    @property
    def not_applicable(self) -> list[tuple[str, str, str]]:
        """(agent, task id, reason) of the pairs not run because the agent cannot fly the variant's K."""
        return sorted({(r.agent, r.task_id, r.reason) for r in self.records if r.status == "not_applicable"})

    @property
    def training_notes(self) -> dict[str, str]:
        """{agent: its training note}, for the agents that have one."""
        return {r.agent: r.training_note for r in self.records if r.training_note}


def select_tasks(tasks: Sequence[str] | None = None, family: str | None = None) -> list[str]:
    """The variants named by `tasks` or by `family` (all its variants); default the built-in task. Unknown ids
    are a ValueError (with close matches) before anything runs."""
    if family:
        fams = {f.family: f for f in families()}
        if family not in fams:
            raise ValueError(f"unknown family {family!r}; families are {sorted(fams)}")
        return [v.task_id for v in fams[family].variants]
    chosen = list(tasks) if tasks else [DEFAULT_TASK]
    for task_id in chosen:
        task_spec(task_id)
    return chosen


def run_benchmark(agents: Sequence[str] | None, tasks: Sequence[str], tier: str, *, store: str | Path,
                  out: str | Path | None = None, resume_from: Sequence[str | Path] | None = None,
                  on_resume: Callable[[int], None] | None = None, **protocol: Any) -> BenchmarkRun:
    """Run protocol v0 on `agents` (default: every registered agent) and `tasks`; write `summary.json`,
    `curves.csv` (and TensorBoard scalars) and `leaderboards/` into `out` (default: the store's folder).

    Every reference is checked first (a ValueError, nothing written); `resume_from`: leaderboard
    folders whose committed records are copied into the store first (results/seeding.py), then
    `on_resume(how many)` is called.
    `protocol`: the other keywords of `run_protocol` (seeds, executor, workers, timeout_s, ...).
    """
    tier_obj = get_tier(tier)
    for task_id in tasks:
        task_spec(task_id)
    refs = list(agents) if agents else list_agents()
    check_agent_refs(refs)
    resumed = 0
    if resume_from:
        try:
            resumed = seed_store(store, resume_from)
        except FileNotFoundError as exc:
            raise ValueError(str(exc)) from None
        if on_resume is not None:
            on_resume(resumed)
    records = run_protocol(refs, list(tasks), tier_obj.name, store=store, **protocol)
    folder = Path(out) if out is not None else Path(store).parent
    rows = summarize(records, references=list_agents())
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(json.dumps([r.to_dict() for r in rows], indent=1, allow_nan=False) + "\n")
    curves = write_curves(records, folder)
    written = render_leaderboard(records, out_dir=folder / "leaderboards") if records else []
    return BenchmarkRun(records, rows, folder, curves, list(written), resumed)
