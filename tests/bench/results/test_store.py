"""The results store: round trip, replace rules, WAL mode (results/store.py)."""

from __future__ import annotations

import json
import sqlite3

from uavbench.bench import Store
from uavbench.bench.protocol.job import cell_record


def test_store_round_trip_replace_rules_and_wal(tmp_path, make_job, make_ok_record):
    path = tmp_path / "sub" / "results.sqlite"
    rec = make_ok_record()
    with Store(path) as store:
        assert store.add(rec)
        assert store.get(rec.run_id).to_json() == rec.to_json()
        # a failure seen from outside never replaces the run's own ok record
        failed = cell_record(make_job(), make_job().cells[0], "failed", "timeout: x")
        assert not store.add(failed, replace="failed")
        assert store.get(rec.run_id).status == "ok"
        assert store.count() == 1
        assert store.finished([rec.run_id, "nope"]) == {rec.run_id}
        assert [r.run_id for r in store.records(task_id="uavbench/paper-v0")] == [rec.run_id]
        store.put_baseline("k", task_id="t", index=0, eval_seed=1, episodes=2, value=3.5, detail={"J": [3.5]})
        assert store.baseline("k") == 3.5 and store.baseline("other") is None
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    row = db.execute("SELECT agent_ref, status, metrics, curve, episodes FROM runs").fetchone()
    assert row[0] == "random" and row[1] == "ok" and json.loads(row[3])[2] == [1500, 1.0]
    assert json.loads(row[2])["J"] == 1.0 and json.loads(row[4])[0]["moves"] == 3


def test_failed_record_is_replaced_by_a_later_failure_or_success(tmp_path, make_job, make_ok_record):
    job = make_job()
    with Store(tmp_path / "r.sqlite") as store:
        store.add(cell_record(job, job.cells[0], "failed", "first"), replace="failed")
        store.add(cell_record(job, job.cells[0], "failed", "second"), replace="failed")
        assert store.get("abc123").reason == "second"
        store.add(make_ok_record())
        assert store.get("abc123").status == "ok" and store.count() == 1
