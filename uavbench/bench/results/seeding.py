"""Seed a results store with committed records, so that a run on a fresh machine never redoes finished work.

A family's leaderboard is computed over several sittings, perhaps on several machines; what is
committed is its records (`leaderboards/<family>/<run_id>.json`). `seed_store(store, folders)`
copies into the store every finished (ok or violation) record of those folders that the store
lacks. The harness then skips their cells: a run id is the hash of the cell's whole
configuration, the agent's code included (docs/protocol.md), so only records of exactly the cell
to be run are reused, and a changed agent is recomputed. Failed records are not copied: another
machine should try them again.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable

from .records import RunRecord
from .store import Store

__all__ = ["seed_store", "committed_records"]


def committed_records(folders: Iterable[str | Path]) -> list[RunRecord]:
    """The finished records (`<run_id>.json`) directly in each of `folders` or in their sub-folders of one level."""
    out: list[RunRecord] = []
    for folder in folders:
        root = Path(folder)
        if not root.is_dir():
            raise FileNotFoundError(f"--resume-from {root}: no such folder (give leaderboard folders, e.g. "
                                    "leaderboards or leaderboards/density)")
        for path in sorted([*root.glob("*.json"), *root.glob("*/*.json")]):
            if path.parent.name == "submissions" or path.parent.parent.name == "submissions":
                continue
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError, UnicodeDecodeError):
                continue  # not a record (a plot's data, a broken file): nothing to reuse
            if not isinstance(data, dict) or "run_id" not in data or path.stem != data.get("run_id"):
                continue
            if data.get("status") not in ("ok", "violation", "not_applicable"):
                continue
            try:
                out.append(RunRecord.from_dict(data))
            except (TypeError, ValueError, KeyError):
                continue
    return out


def seed_store(store: str | Path | Store, folders: Iterable[str | Path]) -> int:
    """Copy the committed finished records of `folders` that `store` lacks into it; returns how many."""
    records = committed_records(folders)
    db = store if isinstance(store, Store) else Store(store)
    try:
        have = db.finished([r.run_id for r in records], include_failed=False)
        added = 0
        for rec in records:
            if rec.run_id not in have:
                db.add(rec)
                have.add(rec.run_id)
                added += 1
        return added
    finally:
        if not isinstance(store, Store):
            db.close()
