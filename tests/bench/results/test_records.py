"""The run record: canonical JSON, exact round trip, and what from_json refuses (results/records.py)."""

from __future__ import annotations

import json

import pytest

from uavbench.bench import RunRecord


def test_record_json_round_trip_is_exact_and_canonical(make_ok_record):
    rec = make_ok_record(gap=float("nan"))
    text = rec.to_json()
    assert "NaN" not in text and json.loads(text)["metrics"]["gap"] is None
    back = RunRecord.from_json(text)
    assert back.to_json() == text
    assert back.metrics["J"] == 1.0 and back.curve[1] == [750, 1.5] and back.protocol == "uavbench-protocol-v0"


def test_record_from_json_names_missing_and_unknown_fields(make_ok_record):
    data = json.loads(make_ok_record().to_json())
    del data["seed"]
    data["colour"] = "red"
    with pytest.raises(ValueError, match=r"missing field\(s\) \['seed'\].*unknown field\(s\) \['colour'\]"):
        RunRecord.from_dict(data)
    with pytest.raises(ValueError, match="status"):
        RunRecord.from_dict({**json.loads(make_ok_record().to_json()), "status": "great"})
