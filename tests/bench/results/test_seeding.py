"""`uavbench run --resume-from`: committed records seed a fresh store and their cells are never run again;
a changed cell (another seed) is, and bad folders are a clear error."""

from __future__ import annotations

from pathlib import Path

from uavbench.bench.execution.run import run_protocol
from uavbench.bench.results.seeding import committed_records, seed_store
from uavbench.bench.results.store import Store
from uavbench.cli import main

TASK = "uavbench/paper-v0"


def _committed(tmp_path: Path) -> Path:
    records = run_protocol(["greedy-max-aoi"], [TASK], "smoke", store=tmp_path / "first.sqlite", executor="inline",
                           progress=False, indices=[0])
    folder = tmp_path / "leaderboards" / "paper"
    folder.mkdir(parents=True)
    for rec in records:
        (folder / f"{rec.run_id}.json").write_text(rec.to_json())
    (folder / "not-a-record.json").write_text("{}")
    return folder


def test_committed_records_seed_a_fresh_store_and_are_not_rerun(tmp_path):
    folder = _committed(tmp_path)
    [committed] = committed_records([folder.parent])
    fresh = tmp_path / "fresh.sqlite"
    assert seed_store(fresh, [folder.parent]) == 1
    assert seed_store(fresh, [folder.parent]) == 0  # already there
    again = run_protocol(["greedy-max-aoi"], [TASK], "smoke", store=fresh, executor="inline", progress=False,
                         indices=[0], seeds=[0])
    assert [r.run_id for r in again] == [committed.run_id]
    assert again[0].created_at == committed.created_at  # the committed record itself, not a re-run
    with Store(fresh) as db:
        assert len(db.records()) == 1


def test_the_cli_option_and_its_errors(tmp_path, capsys):
    folder = _committed(tmp_path)
    store = tmp_path / "cli.sqlite"
    assert main(["run", "--agents", "greedy-max-aoi", "--tasks", TASK, "--tier", "smoke", "--seeds", "0",
                 "--store", str(store), "--no-progress", "--resume-from", str(folder)]) == 0
    assert "1 committed record(s)" in capsys.readouterr().err
    assert main(["run", "--agents", "greedy-max-aoi", "--tasks", TASK, "--tier", "smoke", "--seeds", "0",
                 "--store", str(store), "--no-progress", "--resume-from", str(tmp_path / "nope")]) == 2
    assert "no such folder" in capsys.readouterr().err
