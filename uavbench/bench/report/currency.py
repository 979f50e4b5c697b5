"""Which records the current code would make: a record is current when its config hash is the one `uavbench run`
plans for its cell now (the agent's code fingerprint, its configuration, task, seed, tier and test manifest), and
it was made from a clean, named commit. A leaderboard says how many of its rows' runs are, so that rows the
current code cannot be held to are told apart (docs/protocol.md, "Recomputing every leaderboard")."""

from __future__ import annotations

from functools import lru_cache
from typing import Any, Mapping, Sequence

__all__ = ["is_current", "stale_by_agent"]


@lru_cache(maxsize=4096)
def _current_hash(agent_ref: str, task_id: str, tier: str, seed: int, index: int) -> str | None:
    """The config hash the current code gives this cell; None when it cannot tell (an agent or task not registered
    here, a file or module reference, a tier it does not know)."""
    if not agent_ref or ":" in agent_ref:
        return None  # a file or module agent: its source hash is the submission's, not known here
    try:
        from ..protocol.loading import load_agent
        from ..protocol.planning import plan_cells
        from ..protocol.tiers import get_tier

        ((_seed, _index, _run_id, sha),) = plan_cells(load_agent(agent_ref), task_id, get_tier(tier), [seed], [index])
    except (ValueError, KeyError, ImportError, TypeError):
        return None
    return sha


def is_current(record: Mapping[str, Any]) -> bool | None:
    """True when the current code makes `record` (module doc), False when it does not, None when it cannot tell."""
    try:
        sha = _current_hash(str(record.get("agent_ref") or record.get("agent") or ""), str(record.get("task_id")),
                            str(record.get("tier")), int(record.get("seed", 0)), int(record.get("index", 0)))
    except (TypeError, ValueError):
        return None
    if sha is None:
        return None
    commit = str(record.get("git_commit") or "")
    return sha == record.get("config_hash") and bool(commit) and not commit.endswith("+dirty")


def stale_by_agent(records: Sequence[Mapping[str, Any]]) -> dict[str, tuple[int, int]]:
    """agent -> (runs the current code does not make, the agent's runs), for the agents with any such run
    (submissions and agents it cannot tell about are left out)."""
    counts: dict[str, list[int]] = {}
    for rec in records:
        if rec.get("_submission"):
            continue
        current = is_current(rec)
        if current is None:
            continue
        c = counts.setdefault(str(rec.get("agent")), [0, 0])
        c[0] += not current
        c[1] += 1
    return {agent: (stale, total) for agent, (stale, total) in sorted(counts.items()) if stale}
