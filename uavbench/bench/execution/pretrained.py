"""Pre-train agents exactly as a benchmark run does, and save them: the shipped reference checkpoints.

`uavbench pretrain` runs phase 1 of protocol v0 (docs/protocol.md) for each (agent, variant,
seed), with the same build, seeding, thread count, metered budget and train tasks as
`uavbench run` (the harness's own `host.LocalHost`), then calls the agent's `save(folder)`. A checkpoint folder is

    <out>/<variant>/<agent>/seed<k>/     the agent's own files (weights, agent.json, ...)
                                          + provenance.json: tier, task, seed, steps used, versions, commit

so a user can evaluate or fine-tune a reference without re-training it (docs/agents.md,
"Shipped checkpoints"). Agents without `save` (the non-learning references) are skipped.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from ..protocol.loading import load_agent
from ..protocol.host import LocalHost
from ..protocol.job import Job
from ..protocol.planning import preload_modules
from ..results.provenance import git_commit, manifest_hash, package_versions, utc_now
from ..results.records import protocol_of
from ..protocol.tiers import get_tier

__all__ = ["PretrainResult", "checkpoint_dir", "pretrain_and_save"]


@dataclass(frozen=True)
class PretrainResult:
    """What happened to one (agent, variant, seed): saved, skipped (nothing to save) or failed."""

    agent: str
    task_id: str
    seed: int
    status: str
    """"saved", "skipped" or "failed"."""
    path: Path | None
    detail: str
    steps_used: int = 0
    wall_s: float = 0.0


def checkpoint_dir(root: str | Path, task_id: str, agent: str, seed: int) -> Path:
    """Where the checkpoint of `agent` pre-trained on `task_id`'s train tasks with `seed` lives under `root`."""
    return Path(root) / task_id.split("/")[-1] / agent / f"seed{int(seed)}"


def pretrain_and_save(agent_refs: Sequence[str], task_ids: Sequence[str], tier: str, seeds: Sequence[int],
                      out: str | Path, *, on_progress: Callable[[str, int, int], None] | None = None,
                      on_start: Callable[[str, str, int], None] | None = None,
                      overwrite: bool = False) -> list[PretrainResult]:
    """Pre-train every (agent, variant, seed) as `uavbench run` does and save it under `out`.

    An existing checkpoint folder is kept (status "skipped") unless `overwrite`. A failing agent
    gives a "failed" result with its reason; the others go on.
    """
    tier_obj = get_tier(tier)
    context = {"versions": package_versions(), "git_commit": git_commit(), "manifest_hash": manifest_hash()}
    results: list[PretrainResult] = []
    for ref in dict.fromkeys(agent_refs):
        factory = load_agent(ref)
        for task_id in task_ids:
            for seed in seeds:
                job = Job(ref, factory.load_ref, factory.name, bool(factory.privileged), task_id, int(seed),
                          tier_obj.name, (), context, preload_modules(factory))
                results.append(_one(job, Path(out), on_progress, on_start, overwrite))
    return results


def _one(job: Job, out: Path, on_progress, on_start, overwrite: bool) -> PretrainResult:
    path = checkpoint_dir(out, job.task_id, job.agent_name, job.seed)
    head = (job.agent_name, job.task_id, job.seed)
    if (path / "provenance.json").is_file() and not overwrite:
        return PretrainResult(*head, "skipped", path, "exists (use --overwrite to train it again)")
    t0 = time.perf_counter()
    host = LocalHost()
    try:
        host.build(job, threads=1)
    except Exception as exc:
        return PretrainResult(*head, "failed", None, f"build: {type(exc).__name__}: {exc}")
    host.fork(last=True)
    agent = host.agent
    if not callable(getattr(agent, "save", None)):
        return PretrainResult(*head, "skipped", None, "the agent has no save(): nothing is learnt to ship")
    if on_start is not None:
        on_start(*head)
    progress = (lambda used, limit: on_progress("pretrain", used, limit)) if on_progress is not None else None
    failure = host.pretrain(job.task_id, get_tier(job.tier).pretrain_steps, progress)
    used, wall = host.pretrain_used, time.perf_counter() - t0
    if failure is not None:
        return PretrainResult(*head, failure[0], None, failure[1], used, wall)
    if path.exists():
        shutil.rmtree(path)
    path.mkdir(parents=True)
    try:
        agent.save(path)
    except Exception as exc:
        return PretrainResult(*head, "failed", None, f"save: {type(exc).__name__}: {exc}", used, wall)
    provenance: dict[str, Any] = {
        "protocol": protocol_of(job.task_id), "agent": job.agent_name, "agent_ref": job.agent_ref, "task_id": job.task_id,
        "tier": job.tier, "seed": job.seed, "pretrain_steps_budget": get_tier(job.tier).pretrain_steps,
        "pretrain_steps_used": int(used), "wall_s": round(wall, 1), "created_at": utc_now(), **job.context,
    }
    (path / "provenance.json").write_text(json.dumps(provenance, indent=2, sort_keys=True) + "\n")
    return PretrainResult(*head, "saved", path, f"{used:,} steps in {wall:.0f} s", int(used), wall)
