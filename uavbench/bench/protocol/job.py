"""What a run is made of: a *cell* (agent, task variant, test index, seed) and a *job* (the cells of one
(agent, variant, seed)), and the record of a cell however it ended.

The agent of a job is pre-trained once on the variant's train tasks and a fresh copy of it is
adapted and evaluated on each test task (docs/protocol.md).
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass, field
from typing import Any

from ..results.provenance import utc_now
from ..results.records import RunRecord, eval_seed, protocol_of
from .tiers import get_tier

__all__ = ["Cell", "Job", "cell_record", "failure_record", "DEFAULT_TASK"]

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


def _spec_fields(task_id: str) -> tuple[str, str]:
    from ...tasks import task_spec

    spec = task_spec(task_id)
    return spec.family, spec.variant


def cell_record(job: Job, cell: Cell, status: str, reason: str, *, privileged: bool | None = None,
            metrics: dict[str, Any] | None = None, curve: list[list[float]] | None = None,
            curve_used: list[int] | None = None, episodes: list[dict[str, Any]] | None = None,
            wall_s: float = 0.0, pretrain_used: int = 0, adapt_used: int = 0, timings: dict[str, float] | None = None,
            tb: str | None = None) -> RunRecord:
    """The record of `cell` of `job`: its status and reason, the metrics and curve it reached, its provenance."""
    tier = get_tier(job.tier)
    family, variant = _spec_fields(job.task_id)
    ctx = job.context
    base = {key: None for key in ("J", "time_avg_aoi", "time_max_aoi", "moves", "oob_moves", "zero_shot_J",
                                  "adapt_auc", "gap", "normalized")}
    base.update(J_bound=cell.j_bound, J_random=cell.j_random)
    base.update(metrics or {})
    return RunRecord(
        protocol=protocol_of(job.task_id), run_id=cell.run_id, agent=job.agent_name, agent_ref=job.agent_ref,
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
    return cell_record(job, cell, status, reason, wall_s=wall_s)

