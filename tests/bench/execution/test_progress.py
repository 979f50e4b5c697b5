"""The adaptation curves a run writes: curves.csv and TensorBoard event files with the same points."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from uavbench.bench.execution.progress import write_curves
from uavbench.bench.results.records import RunRecord

REPO = Path(__file__).resolve().parents[3]


def _records() -> list[RunRecord]:
    """Reference records the harness computed (the committed leaderboard), with their curves."""
    paths = sorted((REPO / "leaderboards" / "paper").glob("*.json"))
    records = [RunRecord.from_json(p.read_text()) for p in paths]
    learned = [r for r in records if len(r.curve) > 1]
    assert learned, "the committed paper leaderboard has runs with adaptation curves"
    return learned[:3]


def test_curves_csv_holds_every_point(tmp_path):
    records = _records()
    out = write_curves(records, tmp_path)
    rows = list(csv.DictReader(out["csv"].open()))
    assert len(rows) == sum(len(r.curve) for r in records)
    first = [row for row in rows if row["run_id"] == records[0].run_id]
    assert [float(row["J"]) for row in first] == pytest.approx([j for _, j in records[0].curve])


def test_tensorboard_events_hold_the_same_curve(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    records = _records()
    out = write_curves(records, tmp_path)
    assert out["tensorboard"] is not None
    run_dirs = sorted(p.parent for p in Path(out["tensorboard"]).rglob("events.out.tfevents.*"))
    assert len(run_dirs) == len(records)
    rec = records[0]
    match = [d for d in run_dirs if d.parent.name == rec.agent and f"_s{rec.seed}_" in d.name
             and f"_i{rec.index}_" in d.name]
    acc = EventAccumulator(str(match[0]))
    acc.Reload()
    scalars = acc.Scalars("adapt/J")
    assert [s.step for s in scalars] == [int(s) for s, _ in rec.curve]
    assert [s.value for s in scalars] == pytest.approx([j for _, j in rec.curve], rel=1e-6)
