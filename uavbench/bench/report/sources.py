"""Where the leaderboard's records come from: a results store, JSON files, a leaderboard folder, and the
submission folders (ranked only when the harness's ledger or a maintainer's signature vouches for them)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from ..results.integrity import DEFAULT_LEDGER, Ledger, Standing, load_key, standing
from ..results.store import Store

__all__ = ["default_source", "vouched_submission_records", "SUBMISSIONS_DIR", "as_record_dict", "load_records", "submission_standings", "load_submission_records", "newest_per_cell", "memory_cap"]

SUBMISSIONS_DIR = "submissions"


def as_record_dict(record: Any) -> dict[str, Any]:
    """A run record as its JSON dict: a dict, a `RunRecord` (via `to_json`), or a JSON string."""
    if isinstance(record, Mapping):
        return dict(record)
    if isinstance(record, (str, bytes)):
        return dict(json.loads(record))
    to_json = getattr(record, "to_json", None)
    if callable(to_json):
        return as_record_dict(to_json())
    raise TypeError(f"a run record must be a dict, a RunRecord or a JSON string, got {type(record).__name__}")


def _read_json_records(path: Path) -> list[dict[str, Any]]:
    data = json.loads(path.read_text(encoding="utf-8"))
    if isinstance(data, list):
        return [as_record_dict(r) for r in data]
    if isinstance(data, dict) and isinstance(data.get("results"), list):  # a submission's metadata.json
        return [as_record_dict(r) for r in data["results"]]
    return [as_record_dict(data)]


def _store_records(store: Any) -> list[dict[str, Any]]:
    for name in ("records",):
        method = getattr(store, name, None)
        if callable(method):
            return [as_record_dict(r) for r in method()]
    raise TypeError(f"cannot read records from {type(store).__name__}: it has no records() method")


def _read_store_file(path: Path) -> list[dict[str, Any]]:
    with Store(path) as store:
        return _store_records(store)


def load_records(source: Any) -> list[dict[str, Any]]:
    """The run records (as dicts) of `source`, without the submissions.

    `source`: a results store object, a path to a SQLite store, a JSON file (one record or a
    list), a leaderboard folder (its `<family>/<run_id>.json`) or one family's folder (its
    `<run_id>.json`), or an iterable of records.
    """
    if isinstance(source, (str, Path)):
        path = Path(source)
        if path.is_dir():  # one family's folder (<run_id>.json), else the leaderboards folder (<family>/...)
            def runs_in(files: Iterable[Path]) -> list[dict[str, Any]]:
                return [r for f in sorted(files) for r in _read_json_records(f) if "run_id" in r and "metrics" in r]

            return runs_in(path.glob("*.json")) or runs_in(f for f in path.glob("*/*.json")
                                                           if f.parent.name != SUBMISSIONS_DIR)
        if path.suffix == ".json":
            return _read_json_records(path)
        if not path.exists():
            raise ValueError(f"no results store, JSON file or leaderboard folder at {path}")
        return _read_store_file(path)
    if isinstance(source, Mapping) or hasattr(source, "to_json"):
        return [as_record_dict(source)]
    if callable(getattr(source, "records", None)):
        return _store_records(source)
    if isinstance(source, Iterable):
        return [as_record_dict(r) for r in source]
    raise TypeError(f"cannot read run records from {type(source).__name__}")


def submission_standings(submissions_dir: str | Path, *, ledger: Any = None,
                         key: bytes | None = None) -> list[Any]:
    """The `integrity.Standing` of every accepted submission under `submissions_dir`: verified (by the
    harness's ledger, or a maintainer's signature under `key`) with the records to rank, or not, and why.

    `ledger`: an `integrity.Ledger`, its path, or None (no ledger: only signatures vouch)."""
    root = Path(submissions_dir)
    out: list[Any] = []
    if not root.is_dir():
        return out
    book = Ledger(ledger) if isinstance(ledger, (str, Path)) else ledger
    try:
        for meta_path in sorted(root.glob("*/metadata.json")):
            try:
                meta = json.loads(meta_path.read_text(encoding="utf-8"))
            except (OSError, ValueError, RecursionError):
                out.append(Standing(meta_path.parent.name, False, "its metadata.json cannot be read"))
                continue
            if not isinstance(meta, dict) or meta.get("status") != "accepted":
                continue
            meta.setdefault("name", meta_path.parent.name)
            out.append(standing(meta, ledger=book, key=key))
            out[-1].meta = meta  # type: ignore[attr-defined]
    finally:
        if isinstance(ledger, (str, Path)) and book is not None:
            book.close()
    return out


def memory_cap(sandbox: Mapping[str, Any]) -> str:
    """"" when a submission's sandbox capped the memory of all its processes together (a cgroup), else why not,
    from its record (a record made before the cap existed says so)."""
    enforcement = sandbox.get("enforcement") if isinstance(sandbox.get("enforcement"), Mapping) else {}
    memory = str(enforcement.get("memory") or "not capped: recorded before whole-sandbox caps")
    return "" if memory.startswith("cgroup") else memory.rpartition("no cgroup: ")[2].removeprefix("not capped: ")


def load_submission_records(submissions_dir: str | Path, *, ledger: Any = None, key: bytes | None = None,
                            standings: list[Any] | None = None) -> list[dict[str, Any]]:
    """The records of every verified submission under `submissions_dir` (`submission_standings`), each
    tagged with `_submission` = its name, `_sandbox`, the sandbox that ran it, and `_memory_cap` ("" where a
    cgroup capped the whole sandbox's memory, else why not: `memory_cap`). The records are the
    ledger's (what the harness computed), never metadata.json's unless a valid signature covers them.
    Unverified submissions add nothing; their standings are appended to `standings` when given."""
    out: list[dict[str, Any]] = []
    for st in submission_standings(submissions_dir, ledger=ledger, key=key):
        if standings is not None:
            standings.append(st)
        if not st.verified:
            continue
        meta = getattr(st, "meta", {})
        sandbox = meta.get("sandbox") if isinstance(meta.get("sandbox"), dict) else {}
        for rec in st.records:
            rec = as_record_dict(rec)
            rec["_submission"] = st.name
            rec["_sandbox"] = str(sandbox.get("kind") or "landlock")
            rec["_memory_cap"] = memory_cap(sandbox)
            out.append(rec)
    return out


def newest_per_cell(records: Sequence[dict[str, Any]]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(kept, superseded): of several records of one cell (agent, task, index, seed, tier, protocol)
    with different run ids, only the newest is kept; a changed agent's code gives a new run id
    (its `agent_source`), so its new runs replace the old ones instead of being averaged with them."""
    newest: dict[tuple, dict[str, Any]] = {}
    for rec in records:
        key = (rec.get("protocol"), rec.get("agent_ref"), rec.get("task_id"), rec.get("split"), rec.get("index"),
               rec.get("seed"), rec.get("tier"))
        best = newest.get(key)
        if best is None or str(rec.get("created_at", "")) > str(best.get("created_at", "")):
            newest[key] = rec
    kept_ids = {id(r) for r in newest.values()}
    return [r for r in records if id(r) in kept_ids], [r for r in records if id(r) not in kept_ids]


def default_source(store: str | None, out: str | Path) -> str | Path:
    """The records to render: `store` if given, else runs/results.sqlite if it exists, else `out`'s own records."""
    if store:
        return store
    default = Path("runs") / "results.sqlite"
    return str(default) if default.exists() else out


def vouched_submission_records(submissions_dir: str | Path) -> list[dict[str, Any]]:
    """The records of the submissions under `submissions_dir` that the harness's ledger (where it exists) or
    the maintainer's key vouches for."""
    return load_submission_records(submissions_dir, key=load_key(),
                                   ledger=DEFAULT_LEDGER if DEFAULT_LEDGER.exists() else None)
