"""Evaluate a saved agent (a checkpoint folder) on one task without training: what `uavbench evaluate` does.

The seed defaults to the harness's evaluation seed of the checkpoint's training seed (its
provenance.json), so a zero-shot record is reproduced.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ...agents.checkpoint import CheckpointError
from ...agents.evaluate import evaluate
from ...agents.saved import load_saved_agent
from ..results.records import eval_seed

__all__ = ["evaluate_checkpoint"]


def evaluate_checkpoint(checkpoint: str | Path, task: str | None = None, split: str = "test", index: int = 0, *,
                        episodes: int = 8, seed: int | None = None, phase: str = "after") -> dict[str, Any]:
    """The mean J and AoI (and J per episode) of the agent saved in `checkpoint` on one task, as a JSON-ready
    dict; `task` defaults to the one its provenance.json names. A ValueError says what is missing."""
    checkpoint = Path(checkpoint)
    try:
        agent = load_saved_agent(checkpoint)
    except CheckpointError as exc:
        raise ValueError(str(exc)) from None
    provenance = checkpoint / "provenance.json"
    meta = json.loads(provenance.read_text()) if provenance.is_file() else {}
    task = task or meta.get("task_id")
    if not task:
        raise ValueError(f"{checkpoint} has no provenance.json naming its task: give --task ID")
    seed = seed if seed is not None else eval_seed(int(meta.get("seed", 0)))
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    res = evaluate(agent, task, split, index, episodes=episodes, seed=seed, phase=phase, bound=False)
    name = meta.get("agent") or getattr(agent, "name", "") or type(agent).__name__
    return {"checkpoint": str(checkpoint), "agent": name, "task": task, "split": split, "index": index,
            "phase": phase, "episodes": episodes, "seed": seed,
            **{metric: res.mean(metric) for metric in ("J", "time_avg_aoi", "time_max_aoi")},
            "J_per_episode": [float(x) for x in res.J]}
