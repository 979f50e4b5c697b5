"""What `submit` and `verify` share: the sandbox limits of a tier, and one sandboxed run of the protocol."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from ..protocol.tiers import get_tier
from .sandbox import Limits, SandboxResult
from .split import run_split

__all__ = ["tier_limits", "limits_for", "run_sandboxed"]


def tier_limits(tier: str) -> Limits:
    """The sandbox limits of a tier: what `submit` uses by default and `verify` always re-runs under."""
    t = get_tier(tier)
    return Limits(memory_mb=t.memory_mb, timeout_s=t.timeout_s)


def limits_for(tier: str, *, memory_mb: int | None = None, timeout_s: float | None = None, cpu_s: int | None = None,
               disk_mb: int | None = None) -> Limits:
    """The sandbox limits of a submission: the ones given, the tier's (or the defaults) where one is None."""
    base = tier_limits(tier)
    return Limits(memory_mb=memory_mb if memory_mb is not None else base.memory_mb,
                  timeout_s=timeout_s if timeout_s is not None else base.timeout_s, cpu_s=cpu_s,
                  disk_mb=disk_mb if disk_mb is not None else Limits.disk_mb)


def run_sandboxed(agent_ref: str, tasks: Sequence[str], tier: str, seeds: Sequence[int] | None, run_dir: Path,
         limits: Limits, run_timeout_s: float, executor: str, watch: Sequence[Path], extra_paths: Sequence[str],
         indices: Sequence[int] | None, sandbox: str = "auto"
         ) -> tuple[SandboxResult, list[dict[str, Any]], dict[str, Any] | None]:
    """Run the protocol on the agent, the agent in the sandbox and the scoring here (split.py):
    (sandbox result, records, load error or None). `executor` is recorded only: every job's
    agent runs in a sandboxed process of its own, with the per-phase timeout kept here."""
    run = run_split(agent_ref, tasks, tier, run_dir=run_dir, limits=limits, run_timeout_s=run_timeout_s,
                    seeds=seeds, indices=indices, extra_paths=extra_paths, watch=watch, sandbox=sandbox)
    return run.sandbox, run.records, run.load_error
