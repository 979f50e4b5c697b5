"""`uavbench recheck`: a committed record re-run by the harness reproduces, an edited one does not, and
selection and bad input are handled plainly."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uavbench.bench.execution.run import run_protocol
from uavbench.bench.execution.recheck import RecheckResult, recheck_records, select_records, summarize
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
    assert "argument paths: " in capsys.readouterr().err  # refused by the command's checks, before any work
    assert cli_main(["recheck", str(record_dir), "--agents", "tour"]) == 2
    assert "no finished records" in capsys.readouterr().err


def _learned_result(index: int, recorded_j: float, rerun_j: float, *, rtol: float = 0.05) -> RecheckResult:
    def record(j: float) -> dict:
        return {"agent": "tlppo", "task_id": TASK, "tier": "quick", "index": index, "seed": 0, "status": "ok",
                "metrics": {"J": j, "time_avg_aoi": j / 20, "time_max_aoi": 900.0}}

    rec, rerun = record(recorded_j), record(rerun_j)
    beyond = ["J moved"] if abs(rerun_j - recorded_j) > rtol * max(recorded_j, rerun_j) else []
    return RecheckResult(rec, rerun, True, True, rtol, [], beyond)


def test_a_learned_agent_is_judged_by_its_mean_not_by_one_chaotic_run():
    # one run moved by +20 %, the other by -18 %: each is beyond 5 %, their mean is within it
    results = [_learned_result(0, 10_000.0, 12_000.0), _learned_result(1, 10_000.0, 8_200.0)]
    assert all(r.ok and r.beyond for r in results)
    assert all("beyond tolerance" in r.row()[-1] for r in results)
    (verdict,) = summarize(results)
    assert verdict.learned and verdict.n == 2 and verdict.ok
    assert verdict.recorded["J"] == 10_000.0 and verdict.rerun["J"] == pytest.approx(10_100.0)


def test_a_learned_agent_whose_mean_moved_beyond_the_tolerance_fails():
    results = [_learned_result(0, 10_000.0, 10_800.0), _learned_result(1, 10_000.0, 10_400.0)]
    (verdict,) = summarize(results)
    assert not verdict.ok and verdict.row()[-1] == "DIFFERS"
    assert "mean of 2 run(s)" in verdict.problems[0] and "6.000 % > 5 %" in verdict.problems[0]


def test_a_non_learning_agent_fails_on_any_record_that_differs(record_dir):
    records = select_records([record_dir], per_agent=None)
    edited = json.loads(json.dumps(records[1]))
    edited["metrics"]["J"] += 1.0
    results = recheck_records([records[0], edited])
    (verdict,) = summarize(results)
    assert not verdict.learned and not verdict.ok and verdict.n == 2
    assert results[0].ok and not results[1].ok


def test_per_agent_below_one_is_refused(record_dir, capsys):
    assert cli_main(["recheck", str(record_dir), "--per-agent", "0"]) == 2
    assert "argument --per-agent: must be an integer >= 1" in capsys.readouterr().err
