"""`uavbench recheck`: a committed record re-run by the harness reproduces, an edited one does not, and
selection and bad input are handled plainly."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uavbench.bench.execution.run import run_protocol
from uavbench.bench.execution.recheck import recheck_records, select_records
from uavbench.cli import main as cli_main

TASK = "uavbench/paper-v0"


@pytest.fixture(scope="module")
def record_dir(tmp_path_factory) -> Path:
    """Two greedy records of the smoke tier (test tasks 0 and 1), written as a leaderboard folder holds them."""
    root = tmp_path_factory.mktemp("records")
    records = run_protocol(["greedy-max-aoi"], [TASK], "smoke", store=root / "r.sqlite", executor="inline",
                           progress=False, indices=[0, 1])
    folder = root / "paper"
    folder.mkdir()
    for rec in records:
        (folder / f"{rec.run_id}.json").write_text(rec.to_json())
    return folder


def test_a_record_re_run_by_the_harness_reproduces_exactly(record_dir):
    records = select_records([record_dir], per_agent=None)
    assert [r["index"] for r in records] == [0, 1]
    results = recheck_records(records[:1])
    assert results[0].ok and results[0].same_code and not results[0].learned and results[0].rtol == 0.0
    assert results[0].rerun["metrics"]["J"] == records[0]["metrics"]["J"]


def test_an_edited_score_is_reported_and_the_command_fails(record_dir, tmp_path, capsys):
    record = json.loads(sorted(record_dir.glob("*.json"))[0].read_text())
    record["metrics"]["J"] *= 0.9
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(record))
    assert cli_main(["recheck", str(edited), "--no-progress"]) == 1
    out = capsys.readouterr().out
    assert "DIFFERS" in out and "J " in out


def test_selection_per_agent_and_clear_errors(record_dir, tmp_path, capsys):
    assert len(select_records([record_dir], per_agent=1)) == 1
    assert select_records([record_dir], agents=["tour"]) == []
    assert cli_main(["recheck", str(tmp_path / "missing")]) == 2
    assert "no records at" in capsys.readouterr().err
    assert cli_main(["recheck", str(record_dir), "--agents", "tour"]) == 2
    assert "no finished records" in capsys.readouterr().err
