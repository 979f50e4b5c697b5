"""A cell's config: everything that can change its scores, and the hash that names the cell (its run id).

Re-running a cell with the same config is a no-op (resume); docs/protocol.md, "The run record".
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import Any

from ..results.records import eval_seed, protocol_of
from .tiers import Tier

__all__ = ["cell_config", "config_hash", "run_id_of"]


def cell_config(*, agent_ref: str, agent_source: str, task_id: str, index: int, seed: int, tier: Tier,
                manifest: str, split: str = "test") -> dict[str, Any]:
    """Everything that can change the scores of one cell (what `config_hash` hashes).

    `agent_source` pins the agent's code where the package version does not (the sha256 of a
    submission file, an entry point's distribution and version; empty for registered names).
    The package version and git commit are *not* part of it: re-running after an unrelated
    commit resumes instead of recomputing (they are recorded in every record).
    """
    return {
        "protocol": protocol_of(task_id),
        "agent_ref": agent_ref,
        "agent_source": agent_source,
        "task_id": task_id,
        "split": split,
        "index": int(index),
        "seed": int(seed),
        "eval_seed": eval_seed(seed),
        "tier": {f.name: getattr(tier, f.name) for f in dataclasses.fields(tier) if f.name != "description"},
        "manifest_hash": manifest,
    }


def config_hash(config: dict[str, Any]) -> str:
    """sha256 hex of the canonical JSON (sorted keys, no spaces) of `config`."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def run_id_of(config_sha: str) -> str:
    return config_sha[:16]
