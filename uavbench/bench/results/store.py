"""The results store: an embedded SQLite database (WAL mode) of run records and baselines.

    >>> with Store("runs/results.sqlite") as store:
    ...     store.add(record)                   # one transaction; replaces a failed run's record
    ...     store.finished({record.run_id})     # {run_id}: resume skips it
    ...     store.records(task_id="uavbench/paper-v0")

Every write is one transaction (`BEGIN IMMEDIATE ... COMMIT`, `synchronous=FULL`), so a
harness killed at any point (SIGKILL included) leaves every run it had finished, and none
half-written. Several processes may write at once (the local executor's workers do).
Table `runs` holds the record's main fields as columns (for queries) and the whole record as
JSON (`record`, the source of truth); table `baselines` caches the random agent's J per
(task, index, evaluation seed, episodes).
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Any, Iterable

from .provenance import utc_now
from .records import RunRecord

__all__ = ["Store", "DEFAULT_STORE", "StoreError", "open_sqlite"]

#: Where `uavbench run` keeps its results unless told otherwise.
DEFAULT_STORE = Path("runs") / "results.sqlite"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY,
    config_hash TEXT NOT NULL,
    protocol TEXT NOT NULL,
    uavbench_version TEXT,
    git_commit TEXT,
    agent TEXT NOT NULL,
    agent_ref TEXT NOT NULL,
    privileged INTEGER NOT NULL,
    task_id TEXT NOT NULL,
    family TEXT NOT NULL,
    variant TEXT NOT NULL,
    split TEXT NOT NULL,
    idx INTEGER NOT NULL,
    seed INTEGER NOT NULL,
    tier TEXT NOT NULL,
    status TEXT NOT NULL,
    reason TEXT NOT NULL,
    metrics TEXT NOT NULL,
    curve TEXT NOT NULL,
    episodes TEXT NOT NULL,
    wall_s REAL,
    pretrain_steps_used INTEGER,
    adapt_steps_used INTEGER,
    created_at TEXT NOT NULL,
    record TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS runs_by_cell ON runs (tier, task_id, agent_ref);
CREATE TABLE IF NOT EXISTS baselines (
    key TEXT PRIMARY KEY,
    task_id TEXT NOT NULL,
    idx INTEGER NOT NULL,
    eval_seed INTEGER NOT NULL,
    episodes INTEGER NOT NULL,
    value REAL NOT NULL,
    detail TEXT NOT NULL,
    created_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""

_COLUMNS = ("run_id", "config_hash", "protocol", "uavbench_version", "git_commit", "agent", "agent_ref",
            "privileged", "task_id", "family", "variant", "split", "idx", "seed", "tier", "status", "reason",
            "metrics", "curve", "episodes", "wall_s", "pretrain_steps_used", "adapt_steps_used", "created_at",
            "record")


class StoreError(ValueError):
    """A results store (or ledger) that cannot be opened: not an SQLite database, unreadable, locked."""


def open_sqlite(path: str | Path, what: str = "results store", *, timeout_s: float = 60.0) -> sqlite3.Connection:
    """A connection to the SQLite file `path` (made with its folder when missing), checked to be a database:
    anything else is a one-line `StoreError` naming the file."""
    path = Path(path)
    try:
        if str(path) != ":memory:":
            path.parent.mkdir(parents=True, exist_ok=True)
        db = sqlite3.connect(str(path), timeout=timeout_s, isolation_level=None)
        db.execute("PRAGMA schema_version").fetchone()
    except (sqlite3.Error, OSError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise StoreError(f"{path} cannot be used as a {what}: {reason}") from None
    return db


def _row(rec: RunRecord) -> tuple[Any, ...]:
    d = rec.to_dict()
    return (rec.run_id, rec.config_hash, rec.protocol, rec.versions.get("uavbench"), rec.git_commit, rec.agent,
            rec.agent_ref, int(rec.privileged), rec.task_id, rec.family, rec.variant, rec.split, rec.index, rec.seed,
            rec.tier, rec.status, rec.reason, json.dumps(d["metrics"], sort_keys=True),
            json.dumps(d["curve"]), json.dumps(d["episodes"], sort_keys=True), rec.wall_s, rec.pretrain_steps_used,
            rec.adapt_steps_used, rec.created_at, rec.to_json())


class Store:
    """The SQLite results store at `path` (created with its folder when missing)."""

    SCHEMA_VERSION = "1"

    def __init__(self, path: str | Path = DEFAULT_STORE, *, timeout_s: float = 60.0) -> None:
        self.path = Path(path)
        self._db = open_sqlite(self.path, timeout_s=timeout_s)
        try:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute(f"PRAGMA busy_timeout={int(timeout_s * 1000)}")
            with self._transaction():
                for statement in _SCHEMA.strip().split(";"):
                    if statement.strip():
                        self._db.execute(statement)
                self._db.execute("INSERT OR IGNORE INTO meta (key, value) VALUES ('schema', ?)",
                                 (self.SCHEMA_VERSION,))
        except sqlite3.Error as exc:
            self._db.close()
            raise StoreError(f"{self.path} cannot be used as a results store: {exc}") from None

    # ------------------------------------------------------------------ plumbing
    class _Tx:
        def __init__(self, db: sqlite3.Connection) -> None:
            self.db = db

        def __enter__(self) -> sqlite3.Connection:
            self.db.execute("BEGIN IMMEDIATE")
            return self.db

        def __exit__(self, exc_type, exc, tb) -> None:
            self.db.execute("COMMIT" if exc_type is None else "ROLLBACK")

    def _transaction(self) -> "Store._Tx":
        return Store._Tx(self._db)

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------ runs
    def add(self, record: RunRecord, *, replace: str = "always") -> bool:
        """Write one record in one transaction; returns whether it was written.

        `replace`: "always" (the run's own result: it replaces any earlier record of the run)
        or "failed" (a failure the harness saw from outside: it only replaces a failed record,
        never an ok or violation one that the run itself wrote first).
        """
        if replace not in ("always", "failed"):
            raise ValueError(f"replace must be 'always' or 'failed', got {replace!r}")
        placeholders = ", ".join("?" for _ in _COLUMNS)
        updates = ", ".join(f"{c} = excluded.{c}" for c in _COLUMNS if c != "run_id")
        where = "" if replace == "always" else " WHERE runs.status = 'failed'"
        sql = (f"INSERT INTO runs ({', '.join(_COLUMNS)}) VALUES ({placeholders}) "
               f"ON CONFLICT(run_id) DO UPDATE SET {updates}{where}")
        with self._transaction() as db:
            cur = db.execute(sql, _row(record))
            return cur.rowcount > 0

    def get(self, run_id: str) -> RunRecord | None:
        row = self._db.execute("SELECT record FROM runs WHERE run_id = ?", (run_id,)).fetchone()
        return None if row is None else RunRecord.from_json(row[0])

    def finished(self, run_ids: Iterable[str], *, include_failed: bool = True) -> set[str]:
        """The run ids among `run_ids` that have a record (ok, violation, not applicable; failed too by default)."""
        ids = list(run_ids)
        out: set[str] = set()
        statuses = ("ok", "violation", "not_applicable") + (("failed",) if include_failed else ())
        for start in range(0, len(ids), 500):
            chunk = ids[start:start + 500]
            marks = ", ".join("?" for _ in chunk)
            smarks = ", ".join("?" for _ in statuses)
            rows = self._db.execute(f"SELECT run_id FROM runs WHERE run_id IN ({marks}) AND status IN ({smarks})",
                                    (*chunk, *statuses)).fetchall()
            out.update(r[0] for r in rows)
        return out

    def records(self, *, run_ids: Iterable[str] | None = None, agent_ref: str | None = None,
                task_id: str | None = None, family: str | None = None, tier: str | None = None,
                status: str | None = None) -> list[RunRecord]:
        """The stored records matching every given filter, in a stable order."""
        clauses, args = [], []
        for column, value in (("agent_ref", agent_ref), ("task_id", task_id), ("family", family), ("tier", tier),
                              ("status", status)):
            if value is not None:
                clauses.append(f"{column} = ?")
                args.append(value)
        sql = "SELECT run_id, record FROM runs"
        if clauses:
            sql += " WHERE " + " AND ".join(clauses)
        sql += " ORDER BY family, task_id, agent_ref, idx, seed, run_id"
        wanted = None if run_ids is None else set(run_ids)
        return [RunRecord.from_json(rec) for rid, rec in self._db.execute(sql, args) if wanted is None or rid in wanted]

    def count(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    # ------------------------------------------------------------------ baselines
    def baseline(self, key: str) -> float | None:
        row = self._db.execute("SELECT value FROM baselines WHERE key = ?", (key,)).fetchone()
        return None if row is None else float(row[0])

    def put_baseline(self, key: str, *, task_id: str, index: int, eval_seed: int, episodes: int, value: float,
                     detail: dict[str, Any]) -> None:
        with self._transaction() as db:
            db.execute("INSERT OR REPLACE INTO baselines (key, task_id, idx, eval_seed, episodes, value, detail, "
                       "created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                       (key, task_id, int(index), int(eval_seed), int(episodes), float(value),
                        json.dumps(detail, sort_keys=True), utc_now()))
